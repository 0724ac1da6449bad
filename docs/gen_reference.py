"""MkDocs hook: the key tables of the robot and cycle file references, generated from the schemas.

A page holding the line ``<!-- rpmap:robot-keys -->`` or ``<!-- rpmap:cycle-keys -->`` gets it
replaced by tables of every key the validation code accepts there, whether it is required, and
what it means, read from the JSON Schemas ``rpmap robot schema`` prints
(:mod:`rpmap.robot.json_schema`, :mod:`rpmap.forces.cycle_schema`). Those take their keys from the
loaders' own sets and the leg registry (:data:`rpmap.robot.legs.LEG_KINDS`, each kind declares its
``yaml_keys`` and their schemas), so a leg kind added to the registry appears here with its keys.
``tests/test_docs.py`` checks the tables against the loaders themselves.
"""

from __future__ import annotations

from typing import Any

from rpmap.forces.cycle_schema import SEGMENT_DEFS, cycle_schema
from rpmap.robot import LEG_KINDS, PLATFORM_KINDS
from rpmap.robot.json_schema import common_leg_schemas, leg_kinds_on, leg_schema, robot_schema
from rpmap.robot.loader import LEG_REQUIRED

ROBOT_MARKER = "<!-- rpmap:robot-keys -->"
CYCLE_MARKER = "<!-- rpmap:cycle-keys -->"


def _first_platform(kind: str):
    """A platform kind that takes legs of ``kind`` (their keys are the same on every one)."""
    return next(p for p in PLATFORM_KINDS.values() if kind in leg_kinds_on(p))


def robot_keys() -> dict[str, list[str]]:
    """Every key of the robot file, by place: ``top``, ``platform``, ``drive``, ``leg`` (every
    kind), one entry per leg kind (its own keys) and ``workspace.<platform kind>``."""
    schema = robot_schema()
    top = schema["properties"]
    drives = list(top["drives"]["properties"])
    keys = {
        "top": list(top),
        "platform": list(top["platform"]["properties"]),
        "drive": drives,
        "leg": [k for k in common_leg_schemas(None) if k not in drives],
    }
    for name, cls in sorted(LEG_KINDS.items()):
        keys[name] = sorted(cls.yaml_schema(_first_platform(name)))
    for name, kind in PLATFORM_KINDS.items():
        keys[f"workspace.{name}"] = list(kind.file_coordinates)
    return keys


def _meaning(schema: dict[str, Any]) -> str:
    text = schema.get("description", "")
    choices = schema.get("enum")
    if choices and all(isinstance(c, str) for c in choices):
        text += f" ({', '.join(f'`{c}`' for c in choices)})"
    return text.replace("|", "\\|")


def _table(mapping: dict[str, Any], keys: list[str] | None = None, mark: str = "yes") -> str:
    """A markdown table of the properties of the object schema ``mapping`` (only ``keys``)."""
    required = set(mapping.get("required", ()))
    rows = ["| key | required | meaning |", "|---|---|---|"]
    for key in keys if keys is not None else list(mapping["properties"]):
        note = _meaning(mapping["properties"][key])
        rows.append(f"| `{key}` | {mark if key in required else ''} | {note} |")
    return "\n".join(rows) + "\n"


def _first_paragraph(doc: str | None) -> str:
    return " ".join((doc or "").strip().split("\n\n")[0].split())


def robot_keys_markdown() -> str:
    """The key tables of the robot file reference."""
    schema = robot_schema()
    top = schema["properties"]
    keys = robot_keys()
    out = ["### Top level\n", _table(schema)]
    out += [
        "\n### `platform`\n",
        _table(top["platform"]),
        "\nPlatform kinds, their coordinates (the `workspace` keys, each `[min, max, number of "
        "points]`) and the leg kinds they take:\n",
        "| kind | coordinates | `workspace` keys | leg kinds |",
        "|---|---|---|---|",
    ]
    for name, kind in PLATFORM_KINDS.items():
        names = ", ".join(f"`{k}`" for k in keys[f"workspace.{name}"])
        legs = ", ".join(f"`{k}`" for k in leg_kinds_on(kind))
        out.append(f"| `{name}` | {', '.join(kind.coordinates)} | {names} | {legs} |")
    out += [
        "\n### `drives` (and the same keys in any leg)\n",
        _table(top["drives"]),
        "\n### Every leg\n",
        _table({"properties": common_leg_schemas(None), "required": LEG_REQUIRED}, keys["leg"]),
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
            out.append(_table(leg_schema(name, _first_platform(name)), keys[name]))
        else:
            out.append("No keys besides those of every leg.\n")
    return "\n".join(out)


def cycle_keys() -> dict[str, list[str]]:
    """Every key of the cycle file, by place: ``cycle`` (top level), each segment kind, ``load``
    and ``circle``."""
    schema = cycle_schema()
    keys = {"cycle": list(schema["properties"])}
    for kind, ref in SEGMENT_DEFS.items():
        keys[kind] = list(schema["$defs"][ref]["properties"])
    keys["load"] = list(schema["$defs"]["load"]["properties"])
    keys["circle"] = list(schema["properties"]["circle"]["properties"])
    return keys


def cycle_keys_markdown() -> str:
    """The key tables of the cycle file reference."""
    schema = cycle_schema()
    timed = {**schema, "required": schema["else"]["required"]}
    out = ["### Top level\n", _table(timed, mark="without `circle`")]
    for kind, ref in SEGMENT_DEFS.items():
        out += [f"\n### Segment `{kind}`\n", _table(schema["$defs"][ref])]
    out += ["\n### `load` (summed)\n", _table(schema["$defs"]["load"])]
    out += ["\n### `circle`\n", _table(schema["properties"]["circle"])]
    return "\n".join(out)


def on_page_markdown(markdown: str, **kwargs) -> str:
    """MkDocs hook: fill in the generated tables."""
    if ROBOT_MARKER in markdown:
        markdown = markdown.replace(ROBOT_MARKER, robot_keys_markdown())
    if CYCLE_MARKER in markdown:
        markdown = markdown.replace(CYCLE_MARKER, cycle_keys_markdown())
    return markdown
