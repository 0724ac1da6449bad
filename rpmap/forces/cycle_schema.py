"""The JSON Schema (draft 2020-12) of the YAML cycle file, assembled from what the cycle loader
checks (``rpmap robot schema --cycle``).

The keys are the loader's own: :data:`~rpmap.forces.cycle.TOP_KEYS` and
:data:`~rpmap.forces.cycle.TIMED_KEYS`, :data:`~rpmap.forces.cycle.SEGMENT_KEYS` and
:data:`~rpmap.forces.cycle.SEGMENT_REQUIRED`, the load, circle and centre keys, the profiles; the
values are the schemas of the robot file's checks (:mod:`rpmap.robot.schema`), bounded by
:data:`~rpmap.robot.schema.MAX_MAGNITUDE` and :data:`~rpmap.forces.cycle.MAX_SAMPLES`. Pose keys
are a robot's coordinates (``x, y, psi_deg``), or, for no robot in particular, those of every
platform kind. The loader's structural rules are stated too: a circle or timed segments, not
both; each segment one of ``line``, ``arc``, ``dwell``; ``speed`` only with profile
``constant``, ``v0``/``v1`` only with the others; ``speed``, ``v1`` not with ``duration``.

As for the robot file (:mod:`rpmap.robot.json_schema`): every cycle the loader accepts (for a
robot with those coordinates) is valid; the loader also refuses what the schema cannot state —
NaN and infinity, an integer written ``1.0``, a ``from`` pose that does not continue, a jump of the
velocity, a line ending where it starts or only rotating without ``duration``, a zero arc, a
profile whose speeds do not accelerate or decelerate, more than ``MAX_SAMPLES`` samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rpmap._version import __version__
from rpmap.forces.cycle import (
    CENTER_KEYS,
    CIRCLE_KEYS,
    CIRCLE_REQUIRED,
    LOAD_KEYS,
    MAX_SAMPLES,
    PROFILES,
    SEGMENT_KEYS,
    SEGMENT_REQUIRED,
    TIMED_KEYS,
    TOP_KEYS,
)
from rpmap.robot import PLATFORM_KINDS
from rpmap.robot.json_schema import DRAFT
from rpmap.robot.schema import (
    integer_schema,
    mapping_schema,
    number_definitions,
    number_schema,
    string_schema,
)

#: What each key means, by ``place.key`` (units and bounds come from the checks' schemas).
NOTES = {
    "time_step": "sampling step of the whole cycle",
    "start": "the start pose, every coordinate (angles as NAME_deg)",
    "load": "default load of every segment",
    "segments": "the list of segments, each {line: …}, {arc: …} or {dwell: …}",
    "circle": "a quasi-static circle instead of timed segments (thesis Fig. 5.5)",
    "pose": "with circle: the other coordinates (default 0), robots with m > 2",
    "segment.to": "line: the end pose (omitted coordinates keep their value)",
    "segment.from": "the start pose, checked to continue the previous segment",
    "segment.profile": "the speed profile (uniform acceleration; default constant)",
    "segment.duration": "",
    "segment.speed": "the constant speed",
    "segment.v0": "start speed (default: the previous segment's end speed)",
    "segment.v1": "end speed (decelerate: default 0)",
    "segment.load": "the segment's load, instead of the default",
    "segment.center": "arc: {x, y} of the centre",
    "segment.angle_deg": "arc: signed sweep, + counter-clockwise about +z; a full circle is 360",
    "load.constant": "one value per coordinate: N, N m",
    "load.normal": "along the path's unit normal in the xy plane (toward an arc's centre)",
    "load.tangential": "along the direction of motion",
    "circle.center": "{x, y} of the centre",
    "circle.radius": "",
    "circle.points": "number of points, counter-clockwise",
    "circle.start_angle_deg": "angle of the first point",
}
#: The sections of ``$defs`` (the key tables of the cycle file reference follow them).
SEGMENT_DEFS = {kind: f"segment_{kind}" for kind in SEGMENT_KEYS}


def every_pose_key() -> list[str]:
    """The pose keys of every platform kind, in order of first appearance."""
    keys: dict[str, None] = {}
    for kind in PLATFORM_KINDS.values():
        keys.update(dict.fromkeys(kind.file_coordinates))
    return list(keys)


def pose_schema(keys: Sequence[str], note: str, *, complete: bool) -> dict[str, Any]:
    """A pose: a mapping of coordinates (``complete``: every one of them)."""
    properties = {key: number_schema("deg" if key.endswith("_deg") else "m") for key in keys}
    return mapping_schema(properties, frozenset(keys) if complete else frozenset(), note)


def load_schema(m: tuple[int, int]) -> dict[str, Any]:
    """A load, for robots of ``m[0]`` to ``m[1]`` coordinates."""
    constant = {
        "type": "array",
        "items": number_schema(),
        "minItems": m[0],
        "maxItems": m[1],
        "description": NOTES["load.constant"],
    }
    properties = {
        "constant": constant,
        "normal": number_schema("N", NOTES["load.normal"]),
        "tangential": number_schema("N", NOTES["load.tangential"]),
    }
    return mapping_schema({k: properties.get(k, {}) for k in LOAD_KEYS}, note="summed")


def center_schema(note: str) -> dict[str, Any]:
    properties = {key: number_schema("m") for key in CENTER_KEYS}
    return mapping_schema(properties, frozenset(CENTER_KEYS), note)


def segment_schema(kind: str) -> dict[str, Any]:
    """The mapping of one segment of ``kind``."""
    available = {
        "to": {"$ref": "#/$defs/pose", "description": NOTES["segment.to"]},
        "from": {"$ref": "#/$defs/pose", "description": NOTES["segment.from"]},
        "profile": string_schema(NOTES["segment.profile"], PROFILES),
        "duration": number_schema("s", NOTES["segment.duration"], positive=True),
        "speed": number_schema("m/s", NOTES["segment.speed"], positive=True),
        "v0": number_schema("m/s", NOTES["segment.v0"], nonnegative=True),
        "v1": number_schema("m/s", NOTES["segment.v1"], nonnegative=True),
        "load": {"$ref": "#/$defs/load", "description": NOTES["segment.load"]},
        "center": center_schema(NOTES["segment.center"]),
        "angle_deg": number_schema("deg", NOTES["segment.angle_deg"]),
    }
    keys = SEGMENT_KEYS[kind]
    schema = mapping_schema(
        {key: available.get(key, {}) for key in keys}, frozenset(SEGMENT_REQUIRED[kind])
    )
    if "profile" in keys:
        schema["allOf"] = [_profile_rules()]
    return schema


def _profile_rules() -> dict[str, Any]:
    """Which speed keys a profile takes: ``speed`` or ``duration`` with ``constant`` (the
    default), ``v0`` and ``v1`` or ``duration`` with the others."""
    varying = [p for p in PROFILES if p != "constant"]
    return {
        "if": {"properties": {"profile": {"enum": varying}}, "required": ["profile"]},
        "then": {"properties": {"speed": False}, "not": {"required": ["v1", "duration"]}},
        "else": {
            "properties": {"v0": False, "v1": False},
            "not": {"required": ["speed", "duration"]},
        },
    }


def circle_schema() -> dict[str, Any]:
    properties = {
        "center": center_schema(NOTES["circle.center"]),
        "radius": number_schema("m", NOTES["circle.radius"], positive=True),
        "points": integer_schema(NOTES["circle.points"], minimum=1, maximum=MAX_SAMPLES),
        "start_angle_deg": number_schema("deg", NOTES["circle.start_angle_deg"]),
    }
    return mapping_schema(
        {k: properties.get(k, {}) for k in CIRCLE_KEYS}, frozenset(CIRCLE_REQUIRED), NOTES["circle"]
    )


def cycle_schema(pose_keys: Sequence[str] | None = None) -> dict[str, Any]:
    """The JSON Schema of the YAML cycle file of a robot whose coordinates are, as files name
    them, ``pose_keys`` (``x, y, psi_deg``; :meth:`rpmap.robot.Robot.file_coordinate_names`), or
    of any robot (None)."""
    if pose_keys is None:
        keys = every_pose_key()
        m = (min(k.m for k in PLATFORM_KINDS.values()), max(k.m for k in PLATFORM_KINDS.values()))
        which, suffix = "any robot", ""
    else:
        keys = list(pose_keys)
        m = (len(keys), len(keys))
        which, suffix = f"a robot with coordinates {', '.join(keys)}", ":" + ",".join(keys)
    available = {
        "time_step": number_schema("s", NOTES["time_step"], positive=True),
        "start": pose_schema(keys, NOTES["start"], complete=pose_keys is not None),
        "load": {"$ref": "#/$defs/load", "description": NOTES["load"]},
        "segments": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "properties": {
                    kind: {"$ref": f"#/$defs/{ref}"} for kind, ref in SEGMENT_DEFS.items()
                },
                "additionalProperties": False,
                "minProperties": 1,
                "maxProperties": 1,
            },
            "description": NOTES["segments"],
        },
        "circle": circle_schema(),
        "pose": {"$ref": "#/$defs/pose", "description": NOTES["pose"]},
    }
    defs: dict[str, Any] = {
        **number_definitions(),
        "pose": pose_schema(keys, "coordinates as the robot's, angles as NAME_deg", complete=False),
        "load": load_schema(m),
    }
    defs.update({ref: segment_schema(kind) for kind, ref in SEGMENT_DEFS.items()})
    circle_only = {"x": False, "y": False}  # the circle gives them
    return {
        "$schema": DRAFT,
        "$id": f"urn:rpmap:{__version__}:cycle-file{suffix}.schema.json",
        "title": "rpmap cycle file",
        "description": f"A work cycle of {which}: timed segments or a quasi-static circle. "
        "Lengths in m, angles in deg (keys ending in _deg), times in s, forces in N, moments in "
        f"N m. Generated by rpmap {__version__} (rpmap robot schema --cycle).",
        "type": "object",
        "properties": {key: available.get(key, {}) for key in TOP_KEYS},
        "additionalProperties": False,
        "if": {"required": ["circle"]},
        "then": {
            "properties": {
                **{key: False for key in TIMED_KEYS},
                "pose": {"properties": circle_only},
            }
        },
        "else": {"required": list(TIMED_KEYS), "properties": {"pose": False}},
        "$defs": defs,
    }
