"""MkDocs hook: the key tables of the robot and cycle file references, generated from the loaders.

A page holding the line ``<!-- rpmap:robot-keys -->`` or ``<!-- rpmap:cycle-keys -->`` gets it
replaced by tables of every key the validation code accepts there. The keys are not copied from
anywhere by hand: leg keys come from the leg registry (:data:`rpmap.robot.legs.LEG_KINDS`, each
kind declares its ``yaml_keys``), platform coordinates from :data:`rpmap.robot.PLATFORM_KINDS`,
cycle segment keys from :mod:`rpmap.forces.cycle`, and the keys the loaders spell inline (top
level, ``platform``, cycle loads and circles) by asking the loader itself: a file with one unknown
key is refused with the list of keys allowed at that place, and a key whose removal is refused
as missing is required. ``tests/test_docs.py`` checks the tables against the loaders.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable

import yaml

from rpmap.errors import RobotFileError
from rpmap.forces.cycle import SEGMENT_KEYS, TOP_KEYS, parse_cycle
from rpmap.robot import LEG_KINDS, PLATFORM_KINDS, load_robot_text
from rpmap.robot.legs import COMMON_LEG_KEYS, DRIVE_KEYS

ROBOT_MARKER = "<!-- rpmap:robot-keys -->"
CYCLE_MARKER = "<!-- rpmap:cycle-keys -->"
_PROBE = "zz_not_a_key"

#: The smallest valid robot file: a point platform on three telescopic legs.
MINIMAL_ROBOT = {
    "platform": {"kind": "point2d"},
    "legs": [
        {"kind": "telescopic", "base": [0.0, 0.0]},
        {"kind": "telescopic", "base": [1.0, 0.0]},
        {"kind": "telescopic", "base": [0.0, 1.0]},
    ],
    "workspace": {"x": [0.2, 0.4, 3], "y": [0.2, 0.4, 3]},
}

#: What each key means, by ``place.key``; keys without a note are still listed.
NOTES = {
    "top.name": "robot name (default: the file's stem)",
    "top.description": "free text",
    "top.platform": "the platform kind and its inertia (below)",
    "top.drives": "defaults of the drive keys for every leg (below)",
    "top.legs": "the legs, one drive each, in drive order; more legs than platform coordinates",
    "top.workspace": "the default grid, one `[min, max, number]` per coordinate (file units)",
    "platform.kind": "one of the platform kinds below",
    "platform.mass": "kg, ≥ 0 (dynamics)",
    "platform.com": "m, platform frame: the centre of mass",
    "platform.inertia": "kg m² about the centre of mass: a number (planar), a 3 × 3 list (spatial)",
    "drive.T_min": "N or N m, > 0: the anti-backlash reserve (default 10⁻⁶)",
    "drive.T_max": "N or N m, > T_min; `null` or omitted: no limit",
    "drive.k_phi": "N/m or N m/rad, ≥ 0: drive stiffness (default 0)",
    "drive.gear_ratio": "motor angle / drive angle, > 0 (default 1)",
    "leg.kind": "the leg kind (below)",
    "leg.base": "m, base frame: the drive's base point",
    "leg.anchor": "m, platform frame: where the leg joins the platform (omit for point platforms)",
    "leg.links": "`{link: {mass: kg, inertia: kg m²}}` for the kind's links (dynamics)",
    "rotary.l1": "m, > 0: crank",
    "rotary.l2": "m, > 0: rod",
    "rotary.branch": "+1 (default): crank counter-clockwise of the drive → platform line; −1",
    "slider.direction": "guide direction (normalised)",
    "slider.length": "m, > 0: rod",
    "slider.branch": "+1: slider ahead of the platform point's projection on the guide; −1 (default)",
    "slider.stroke": "m, `[min, max]` along the guide (optional)",
    "telescopic.stroke": "m, `[min, max]` leg length (optional)",
    "cycle.time_step": "s: sampling step of the whole cycle",
    "cycle.start": "the start pose, every coordinate (`psi_deg` for angles)",
    "cycle.load": "default load of every segment (below)",
    "cycle.segments": "the list of segments, each `{line: …}`, `{arc: …}` or `{dwell: …}`",
    "cycle.circle": "a quasi-static circle instead of timed segments (thesis Fig. 5.5)",
    "cycle.pose": "with `circle`: the other coordinates (default 0), robots with m > 2",
    "segment.to": "line: the end pose (omitted coordinates keep their value)",
    "segment.from": "the start pose, checked to continue the previous segment",
    "segment.profile": "`constant`, `accelerate` or `decelerate` (uniform acceleration)",
    "segment.duration": "s",
    "segment.speed": "m/s: the constant speed",
    "segment.v0": "m/s: start speed (default: the previous segment's end speed)",
    "segment.v1": "m/s: end speed (`decelerate`: default 0)",
    "segment.load": "the segment's load, instead of the default",
    "segment.center": "arc: `{x, y}` of the centre, m",
    "segment.angle_deg": "arc: signed sweep, + counter-clockwise about +z; a full circle is 360",
    "load.constant": "one value per coordinate: N, N m",
    "load.normal": "N along the path's unit normal in the xy plane (toward an arc's centre)",
    "load.tangential": "N along the direction of motion",
    "circle.center": "`{x, y}`, m",
    "circle.radius": "m",
    "circle.points": "number of points, counter-clockwise",
    "circle.start_angle_deg": "angle of the first point",
}


def _allowed_from_error(error: RobotFileError) -> list[str]:
    match = re.search(r"(?:allowed here|valid keys): ([^)]*)\)?$", error.message)
    if match is None:
        raise RuntimeError(f"the loader's unknown-key message changed: {error.message!r}")
    return [key.strip() for key in match.group(1).split(",")]


def _probe_robot(edit: Callable[[dict], dict]) -> list[str]:
    """The keys the robot loader allows where ``edit`` puts an unknown key."""
    data = edit(copy.deepcopy(MINIMAL_ROBOT))
    try:
        load_robot_text(yaml.safe_dump(data), "probe")
    except RobotFileError as error:
        return _allowed_from_error(error)
    raise RuntimeError("the robot loader accepted an unknown key")


def _required_robot(place: Callable[[dict], dict], keys: list[str]) -> set[str]:
    """The keys of the minimal robot at ``place`` whose removal the loader refuses as missing."""
    required = set()
    for key in keys:
        data = copy.deepcopy(MINIMAL_ROBOT)
        mapping = place(data)
        if key not in mapping:
            continue
        del mapping[key]
        try:
            load_robot_text(yaml.safe_dump(data), "probe")
        except RobotFileError as error:
            if error.message == "missing required key":
                required.add(key)
    return required


def _probe_cycle(data: dict) -> list[str]:
    try:
        parse_cycle(data, ("x", "y"), path="probe")
    except RobotFileError as error:
        return _allowed_from_error(error)
    raise RuntimeError("the cycle loader accepted an unknown key")


def robot_keys() -> dict[str, list[str]]:
    """Every key the robot loader accepts, by place: ``top``, ``platform``, ``drive``, ``leg``
    (every kind), one entry per leg kind (its own keys) and ``workspace.<platform kind>``."""
    top = _probe_robot(lambda d: {**d, _PROBE: 1})
    platform = _probe_robot(lambda d: {**d, "platform": {**d["platform"], _PROBE: 1}})
    keys = {"top": top, "platform": platform, "drive": sorted(DRIVE_KEYS)}
    keys["leg"] = sorted(COMMON_LEG_KEYS - DRIVE_KEYS)
    for name, cls in sorted(LEG_KINDS.items()):
        keys[name] = sorted(cls.yaml_keys)
    for name, kind in PLATFORM_KINDS.items():
        keys[f"workspace.{name}"] = [
            f"{c}_deg" if angular else c for c, angular in zip(kind.coordinates, kind.angular)
        ]
    return keys


def cycle_keys() -> dict[str, list[str]]:
    """Every key the cycle loader accepts, by place: ``cycle`` (top level), each segment kind,
    ``load`` and ``circle``."""
    keys = {"cycle": list(TOP_KEYS)}
    for kind, allowed in SEGMENT_KEYS.items():
        keys[kind] = list(allowed)
    keys["load"] = _probe_cycle({"circle": {}, "load": {_PROBE: 1}})
    keys["circle"] = _probe_cycle({"circle": {_PROBE: 1}})
    return keys


def _table(
    place: str, keys: list[str], required: set[str] | None = None, fallback: str = ""
) -> str:
    """A markdown table of ``keys`` with their notes (and a required column if given)."""
    if required is None:
        rows = ["| key | meaning |", "|---|---|"]
        rows += [f"| `{key}` | {NOTES.get(f'{place}.{key}', fallback)} |" for key in keys]
    else:
        rows = ["| key | required | meaning |", "|---|---|---|"]
        for key in keys:
            note = NOTES.get(f"{place}.{key}", fallback)
            rows.append(f"| `{key}` | {'yes' if key in required else ''} | {note} |")
    return "\n".join(rows) + "\n"


def _first_paragraph(doc: str | None) -> str:
    return " ".join((doc or "").strip().split("\n\n")[0].split())


def robot_keys_markdown() -> str:
    """The key tables of the robot file reference."""
    keys = robot_keys()
    out = ["### Top level\n", _table("top", keys["top"], _required_robot(lambda d: d, keys["top"]))]
    out += [
        "\n### `platform`\n",
        _table(
            "platform", keys["platform"], _required_robot(lambda d: d["platform"], keys["platform"])
        ),
        "\nPlatform kinds and their coordinates (the `workspace` keys):\n",
        "| kind | coordinates | `workspace` keys |",
        "|---|---|---|",
    ]
    for name, kind in PLATFORM_KINDS.items():
        names = ", ".join(f"`{k}`" for k in keys[f"workspace.{name}"])
        out.append(f"| `{name}` | {', '.join(kind.coordinates)} | {names} |")
    out += [
        "\n### `drives` (and the same keys in any leg)\n",
        _table("drive", keys["drive"]),
        "\n### Every leg\n",
        _table("leg", keys["leg"], _required_robot(lambda d: d["legs"][0], keys["leg"])),
    ]
    for name, cls in sorted(LEG_KINDS.items()):
        out += [
            f"\n### Leg kind `{name}`\n",
            f"{_first_paragraph(cls.__doc__)} Drive coordinate in {cls.drive_unit}, "
            f"drive force in {cls.force_unit}"
            + (
                f"; links: {', '.join(f'`{n}`' for n in cls.link_names)}."
                if cls.link_names
                else "."
            )
            + "\n",
        ]
        if keys[name]:
            out.append(_table(name, keys[name], fallback=f"see `{cls.__module__}.{cls.__name__}`"))
        else:
            out.append("No keys besides those of every leg.\n")
    return "\n".join(out)


def cycle_keys_markdown() -> str:
    """The key tables of the cycle file reference."""
    keys = cycle_keys()
    out = ["### Top level\n", _table("cycle", keys["cycle"])]
    for kind in SEGMENT_KEYS:
        out += [f"\n### Segment `{kind}`\n", _table("segment", keys[kind])]
    out += ["\n### `load` (summed)\n", _table("load", keys["load"])]
    out += ["\n### `circle`\n", _table("circle", keys["circle"])]
    return "\n".join(out)


def on_page_markdown(markdown: str, **kwargs) -> str:
    """MkDocs hook: fill in the generated tables."""
    if ROBOT_MARKER in markdown:
        markdown = markdown.replace(ROBOT_MARKER, robot_keys_markdown())
    if CYCLE_MARKER in markdown:
        markdown = markdown.replace(CYCLE_MARKER, cycle_keys_markdown())
    return markdown
