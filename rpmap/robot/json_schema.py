"""The JSON Schema (draft 2020-12) of the robot file, assembled from what the loader checks.

``rpmap robot schema`` prints it; an editor with the YAML language server completes and checks
robot files with it, and the robot file reference's key tables are generated from it. Nothing in
it is copied by hand from the loader:

- the keys are the loader's own sets: :data:`~rpmap.robot.loader.TOP_KEYS` and the platform and
  link keys of :mod:`rpmap.robot.loader`, :data:`~rpmap.robot.legs.DRIVE_KEYS` and
  :data:`~rpmap.robot.legs.COMMON_LEG_KEYS`, each leg kind's ``yaml_keys`` and ``yaml_required``
  (:data:`~rpmap.robot.legs.LEG_KINDS`), the platform kinds' coordinates and dimensions
  (:data:`~rpmap.robot.PLATFORM_KINDS`);
- the values are the schemas of the checks (:mod:`rpmap.robot.schema`: ``number_schema`` states
  what ``Node.number`` accepts, ...), each leg kind's from :meth:`rpmap.robot.legs.Leg.yaml_schema`;
- per platform kind (``if platform.kind is ...``) it states the vector lengths, the ``workspace``
  keys, which leg kinds the platform takes, that a point platform's anchors are 0 and that there
  are more legs than coordinates.

Every file the loader accepts is valid (``tests/test_schema.py`` checks it on the shipped files and
on fuzzed ones), so a file the schema flags is refused by the loader too. The converse does not
hold: the loader also refuses what JSON Schema cannot state — NaN and infinity (JSON has neither),
an integer written ``1.0``, T_max ≤ T_min, a stroke or grid axis with max < min, a zero vector, an
inertia that is not symmetric positive semi-definite, a cable with ``sign: -1``.
"""

from __future__ import annotations

from typing import Any

from rpmap._version import __version__
from rpmap.robot.legs import COMMON_LEG_KEYS, DRIVE_KEYS, LEG_KINDS
from rpmap.robot.legs.base import any_leg_keys, branch_schema, leg_kinds_in
from rpmap.robot.loader import (
    LEG_REQUIRED,
    LINK_KEYS,
    LINK_REQUIRED,
    MAX_AXIS_POINTS,
    PLATFORM_KEYS,
    PLATFORM_REQUIRED,
    TOP_KEYS,
    TOP_REQUIRED,
)
from rpmap.robot.model import MAX_LEGS
from rpmap.robot.platform import PLATFORM_KINDS, PlatformKind
from rpmap.robot.schema import (
    describe_key,
    integer_schema,
    mapping_schema,
    number_definitions,
    number_schema,
    string_schema,
    vector_schema,
)

DRAFT = "https://json-schema.org/draft/2020-12/schema"
ROBOT_SCHEMA_ID = f"urn:rpmap:{__version__}:robot-file.schema.json"

#: What each key the loader reads itself means (units and bounds come from the checks' schemas).
NOTES = {
    "name": "robot name (default: the file's stem)",
    "description": "free text",
    "platform": "the platform kind and its inertia",
    "drives": "defaults of the drive keys for every leg",
    "legs": "the legs, one drive each, in drive order; more legs than platform coordinates",
    "workspace": "the default grid, one [min, max, number] per coordinate (file units)",
    "platform.kind": "the platform kind",
    "platform.mass": "dynamics",
    "platform.com": "platform frame: the centre of mass",
    "platform.inertia": "about the centre of mass: a number (planar), a 3 × 3 list (spatial)",
    "T_min": "the anti-backlash reserve (default 1e-6)",
    "T_max": "N or N m, > T_min; null or omitted: no limit",
    "k_phi": "drive stiffness (default 0)",
    "gear_ratio": "motor angle / drive angle (default 1)",
    "leg.kind": "the leg kind",
    "leg.base": "base frame: the drive's base point",
    "leg.anchor": "platform frame: where the leg joins the platform (omit for point platforms)",
    "leg.links": "{link: {mass: kg, inertia: kg m²}} for the kind's links (dynamics)",
    "leg.sign": "the drive force's fixed sign, +1 or −1 (optional; a cable's is +1)",
    "link.inertia": "about the centre of mass",
}


def _described(
    keys: frozenset[str], schemas: dict[str, dict[str, Any]]
) -> dict[str, dict[str, Any]]:
    """The schema of each of ``keys``, sorted; a key without one takes any value."""
    return {key: schemas.get(key, {}) for key in sorted(keys)}


def top_schemas() -> dict[str, dict[str, Any]]:
    """The schema of each top-level key, those of ``platform``, ``legs`` and ``workspace``
    loose: :func:`robot_schema` states them per platform kind."""
    schemas: dict[str, dict[str, Any]] = {
        "name": string_schema(NOTES["name"]),
        "description": string_schema(NOTES["description"]),
        "platform": platform_schema(None),
        "drives": mapping_schema(drive_schemas(), note=NOTES["drives"]),
        "legs": {
            "type": "array",
            "minItems": 1,
            "maxItems": MAX_LEGS,
            "items": generic_leg_schema(),
            "description": NOTES["legs"],
        },
        "workspace": {"type": "object", "description": NOTES["workspace"]},
    }
    return _described(TOP_KEYS, schemas)


def drive_schemas() -> dict[str, dict[str, Any]]:
    """The schema of each drive key (of ``drives`` and of every leg)."""
    schemas = {
        "T_min": number_schema("N or N m", NOTES["T_min"], positive=True),
        "T_max": {
            "anyOf": [{"type": "null"}, number_schema(positive=True, allow_inf=True)],
            "description": NOTES["T_max"],
        },
        "k_phi": number_schema("N/m or N m/rad", NOTES["k_phi"], nonnegative=True),
        "gear_ratio": number_schema("", NOTES["gear_ratio"], positive=True),
    }
    return _described(DRIVE_KEYS, schemas)


def platform_schema(kind: PlatformKind | None) -> dict[str, Any]:
    """The ``platform`` mapping; with ``kind``, the lengths and shapes that kind gives."""
    dim = None if kind is None else kind.dim
    inertia: dict[str, Any] = {"anyOf": [number_schema(nonnegative=True), {"type": "array"}]}
    if dim == 2:
        inertia = number_schema(nonnegative=True)
    elif dim == 3:
        inertia = {"type": "array", "items": vector_schema(3), "minItems": 3, "maxItems": 3}
    schemas = {
        "kind": string_schema(NOTES["platform.kind"], tuple(PLATFORM_KINDS)),
        "mass": number_schema("kg", NOTES["platform.mass"], nonnegative=True),
        "com": vector_schema(dim, "m", NOTES["platform.com"]),
        "inertia": {**inertia, "description": describe_key("kg m²", "", NOTES["platform.inertia"])},
    }
    return mapping_schema(_described(PLATFORM_KEYS, schemas), PLATFORM_REQUIRED, NOTES["platform"])


def links_schema(names: tuple[str, ...]) -> dict[str, Any]:
    """The ``links`` mapping of a leg kind whose links are ``names``."""
    link = {
        "mass": number_schema("kg", nonnegative=True),
        "inertia": number_schema("kg m²", NOTES["link.inertia"], nonnegative=True),
    }
    body = mapping_schema(_described(LINK_KEYS, link), LINK_REQUIRED)
    return mapping_schema({name: body for name in names}, note=NOTES["leg.links"])


def common_leg_schemas(platform: PlatformKind | None) -> dict[str, dict[str, Any]]:
    """The schema of each key every leg kind has, on a ``platform`` robot (None: any)."""
    dim = None if platform is None else platform.dim
    anchor = vector_schema(dim, "m", NOTES["leg.anchor"])
    if platform is not None and not platform.has_orientation:
        # the loader refuses a point platform's anchor but the origin
        anchor["items"] = {"anyOf": [{"const": 0}, {"$ref": "#/$defs/exponent_number"}]}
    schemas = {
        "kind": string_schema(NOTES["leg.kind"], tuple(sorted(LEG_KINDS))),
        "base": vector_schema(dim, "m", NOTES["leg.base"]),
        "anchor": anchor,
        "links": {"type": "object", "description": NOTES["leg.links"]},
        "sign": branch_schema(NOTES["leg.sign"]),
    }
    return {**_described(COMMON_LEG_KEYS - DRIVE_KEYS, schemas), **drive_schemas()}


def leg_kinds_on(platform: PlatformKind) -> list[str]:
    """The leg kinds a ``platform`` robot takes (their
    :attr:`~rpmap.robot.legs.Leg.platform_dims`)."""
    return leg_kinds_in(platform.dim)


def leg_schema(kind: str, platform: PlatformKind) -> dict[str, Any]:
    """A leg of ``kind`` on a ``platform`` robot: every key it may have, and those it must."""
    cls = LEG_KINDS[kind]
    if platform.dim not in cls.platform_dims:
        raise ValueError(f"a {platform.name} robot takes no {kind} legs")
    own = cls.yaml_schema(platform)
    properties = common_leg_schemas(platform)
    properties["kind"] = {"const": kind, "description": NOTES["leg.kind"]}
    properties["links"] = links_schema(cls.link_names)
    properties.update(own)
    return mapping_schema(properties, LEG_REQUIRED | cls.yaml_required)


def generic_leg_schema() -> dict[str, Any]:
    """A leg of any kind on any platform: what the loader checks before it knows either (the
    values are checked per platform and leg kind, :func:`leg_schema`)."""
    every = any_leg_keys()
    return {
        "type": "object",
        "properties": {"kind": common_leg_schemas(None)["kind"]},
        "required": sorted(LEG_REQUIRED),
        "propertyNames": {"enum": sorted(every)},
    }


def grid_axis_schema(unit: str) -> dict[str, Any]:
    """One ``workspace`` axis: ``[min, max, number of points]``."""
    bound = number_schema()
    return {
        "type": "array",
        "prefixItems": [bound, bound, integer_schema(minimum=1, maximum=MAX_AXIS_POINTS)],
        "minItems": 3,
        "maxItems": 3,
        "description": f"[min, max, number of points], min and max in {unit}",
    }


def workspace_schema(kind: PlatformKind) -> dict[str, Any]:
    """The ``workspace`` of a ``kind`` robot: one axis per coordinate."""
    axes = {
        name: grid_axis_schema("deg" if angular else "m")
        for name, angular in zip(kind.file_coordinates, kind.angular)
    }
    return mapping_schema(axes, frozenset(axes), NOTES["workspace"])


def _platform_rules(kind: PlatformKind) -> dict[str, Any]:
    """``if platform.kind is kind then ...``: what that platform kind fixes."""
    kinds = leg_kinds_on(kind)
    legs = {
        "minItems": kind.m + 1,
        "items": {
            "properties": {"kind": {"enum": kinds}},
            "allOf": [_if_kind(name, leg_schema(name, kind)) for name in kinds],
        },
    }
    return {
        "if": {
            "properties": {
                "platform": {
                    "type": "object",
                    "properties": {"kind": {"const": kind.name}},
                    "required": ["kind"],
                }
            },
            "required": ["platform"],
        },
        "then": {
            "properties": {
                "platform": platform_schema(kind),
                "legs": legs,
                "workspace": workspace_schema(kind),
            }
        },
    }


def _if_kind(name: str, then: dict[str, Any]) -> dict[str, Any]:
    return {
        "if": {"properties": {"kind": {"const": name}}, "required": ["kind"]},
        "then": then,
    }


def robot_schema() -> dict[str, Any]:
    """The JSON Schema of the robot file (see the module docstring for what it states)."""
    return {
        "$schema": DRAFT,
        "$id": ROBOT_SCHEMA_ID,
        "title": "rpmap robot file",
        "description": "A redundantly actuated parallel robot: platform kind, legs (one drive "
        "each) and the default grid. SI units; angles in degrees in keys ending in _deg. "
        f"Generated by rpmap {__version__} (rpmap robot schema).",
        "type": "object",
        "properties": top_schemas(),
        "required": sorted(TOP_REQUIRED),
        "additionalProperties": False,
        "allOf": [_platform_rules(kind) for kind in PLATFORM_KINDS.values()],
        "$defs": number_definitions(),
    }
