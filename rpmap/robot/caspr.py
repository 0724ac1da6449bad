"""Import a CASPR model (darwinlau/CASPR: a bodies XML file and a cables XML file) as rpmap YAML.

Supported: one rigid link (``link_rigid``, joint ``SPATIAL_EULER_XYZ``) held by ideal cables
(``cable_ideal``) of the default cable set, each from one point on the base (link 0) to one point on
the platform (link 1) given in the joint frame (``attachment_reference="joint"``), with
``force_min`` / ``force_max``; the link's mass, centre of mass and inertia about it. Anything else
(several links, cables routed over more than two points, other cable models, attachment
references, joint types or elements) is refused with one line naming the element.

Conventions: the rpmap base frame is the CASPR base frame moved to the link's ``parent``
location, so rpmap's x, y, z are CASPR's joint coordinates q1..q3 (exit points are shifted by
that location). rpmap's angles are its own (``R = Rz(yaw) Ry(pitch) Rx(roll)``), not CASPR's
Euler XYZ angles; both are the identity at zero. A ``force_min`` of 0 (cables that may go
slack) becomes rpmap's smallest reserve, :data:`ZERO_FORCE_MIN` N, since rpmap needs T_min > 0.
The workspace grid: the joint's ``q_min`` / ``q_max`` when given, else the bounding box of the
exit points and the initial position; angles at 0 (one point; ``--grid`` to change).

XML safety: files declaring entities are refused (no expansion of internal or external
entities); DTDs named by a ``DOCTYPE`` are never read.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

import numpy as np

from rpmap.errors import RobotFileError

#: T_min given to cables whose CASPR force_min is 0 (N).
ZERO_FORCE_MIN = 1e-6

#: Grid points per translational axis of the imported workspace.
GRID_POINTS = 11

_BODY_CHILDREN = {"links"}
_LINK_CHILDREN = {"joint", "physical", "parent"}
_PHYSICAL_CHILDREN = {"mass", "com_location", "end_location", "inertia"}
_INERTIA_KEYS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")


def _refuse_entity(*args) -> None:
    raise ValueError("entity declarations are not accepted")


def read_xml(path: str | Path) -> ET.Element:
    """Parse an XML file with entity declarations refused; RobotFileError (one line) otherwise."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise RobotFileError(str(path), "", f"cannot read ({e.strerror or e})") from e
    # a first pass with expat refuses entity declarations (internal and external) before
    # ElementTree builds the tree; expat never reads external DTDs (parameter entities off)
    scan = expat.ParserCreate()
    scan.EntityDeclHandler = _refuse_entity
    scan.UnparsedEntityDeclHandler = _refuse_entity
    try:
        scan.Parse(data, True)
        return ET.fromstring(data)
    except ValueError as e:
        raise RobotFileError(str(path), "", f"refused: {e}") from e
    except (expat.ExpatError, ET.ParseError) as e:
        raise RobotFileError(str(path), "", f"invalid XML ({e})") from e


def _fail(path: Path, element: ET.Element, message: str) -> RobotFileError:
    """The one-line error about ``element`` of the file ``path``."""
    name = element.get("name") or element.get("id") or element.get("num")
    return RobotFileError(str(path), f"<{element.tag}{f' {name!r}' if name else ''}>", message)


def _text(path: Path, parent: ET.Element, tag: str) -> str:
    child = parent.find(tag)
    if child is None or child.text is None or not child.text.strip():
        raise _fail(path, parent, f"missing <{tag}>")
    return child.text.strip()


def _floats(path: Path, parent: ET.Element, tag: str, count: int) -> list[float]:
    text = _text(path, parent, tag)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise _fail(path, parent, f"<{tag}> must be {count} finite numbers, got {text!r}")
    return values


def _only(path: Path, parent: ET.Element, allowed: set[str]) -> None:
    for child in parent:
        if child.tag not in allowed:
            raise _fail(path, child, "not supported by the import")


def _body(path: Path) -> dict:
    root = read_xml(path)
    if root.tag != "bodies_system":
        raise _fail(path, root, "expected <bodies_system>")
    _only(path, root, _BODY_CHILDREN)
    links = root.find("links")
    if links is None:
        raise _fail(path, root, "missing <links>")
    _only(path, links, {"link_rigid"})
    rigid = links.findall("link_rigid")
    if len(rigid) != 1:
        raise _fail(path, links, f"{len(rigid)} links; only single-rigid-body models import")
    link = rigid[0]
    _only(path, link, _LINK_CHILDREN)
    joint = link.find("joint")
    if joint is None or joint.get("type") != "SPATIAL_EULER_XYZ":
        kind = None if joint is None else joint.get("type")
        raise _fail(path, link, f"joint type {kind!r} is not supported (SPATIAL_EULER_XYZ)")
    physical = link.find("physical")
    if physical is None:
        raise _fail(path, link, "missing <physical>")
    _only(path, physical, _PHYSICAL_CHILDREN)
    inertia = physical.find("inertia")
    if inertia is None:
        raise _fail(path, physical, "missing <inertia>")
    if inertia.get("ref") != "com":
        raise _fail(path, inertia, f"ref={inertia.get('ref')!r} is not supported (com)")
    _only(path, inertia, set(_INERTIA_KEYS))
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = (_floats(path, inertia, key, 1)[0] for key in _INERTIA_KEYS)
    parent = link.find("parent")
    if parent is None:
        raise _fail(path, link, "missing <parent>")
    if _text(path, parent, "num") != "0":
        raise _fail(path, parent, "the parent must be the base (0)")

    def joint_vector(key: str) -> list[float] | None:
        text = joint.get(key)
        if text is None:
            return None
        try:
            values = [float(v) for v in text.split()]
        except ValueError:
            values = []
        if len(values) != 6:
            raise _fail(path, joint, f"{key} must be 6 numbers, got {text!r}")
        return values

    return {
        "name": link.get("name", ""),
        "mass": _floats(path, physical, "mass", 1)[0],
        "com": _floats(path, physical, "com_location", 3),
        "inertia": [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]],
        "parent": np.array(_floats(path, parent, "location", 3)),
        "q_initial": joint_vector("q_initial"),
        "q_min": joint_vector("q_min"),
        "q_max": joint_vector("q_max"),
    }


def _cables(path: Path) -> list[dict]:
    root = read_xml(path)
    if root.tag != "cables":
        raise _fail(path, root, "expected <cables>")
    _only(path, root, {"cable_set"})
    default = root.get("default_cable_set")
    sets = {s.get("id"): s for s in root.findall("cable_set")}
    if default not in sets:
        raise _fail(path, root, f"default_cable_set {default!r} not found")
    cable_set = sets[default]
    _only(path, cable_set, {"cable_ideal"})
    out = []
    for cable in cable_set:
        if cable.get("attachment_reference", "joint") != "joint":
            raise _fail(
                path,
                cable,
                f"attachment_reference={cable.get('attachment_reference')!r} is not "
                "supported (joint)",
            )
        _only(path, cable, {"properties", "attachments"})
        properties = cable.find("properties")
        if properties is None:
            raise _fail(path, cable, "missing <properties>")
        _only(path, properties, {"force_min", "force_max"})
        attachments = cable.find("attachments")
        if attachments is None:
            raise _fail(path, cable, "missing <attachments>")
        _only(path, attachments, {"attachment"})
        points = attachments.findall("attachment")
        links = [_text(path, a, "link") for a in points]
        if links != ["0", "1"]:
            raise _fail(
                path,
                cable,
                f"attachments on links {links}; only one base point (link 0) and one "
                "platform point (link 1) import (no pulleys, no routing over several links)",
            )
        force_min = _floats(path, properties, "force_min", 1)[0]
        force_max = _floats(path, properties, "force_max", 1)[0]
        if not 0 <= force_min < force_max:
            raise _fail(
                path, cable, f"needs 0 <= force_min < force_max, got {force_min:g}, {force_max:g}"
            )
        out.append(
            {
                "name": cable.get("name", ""),
                "base": np.array(_floats(path, points[0], "location", 3)),
                "anchor": _floats(path, points[1], "location", 3),
                "T_min": force_min if force_min > 0 else ZERO_FORCE_MIN,
                "T_max": force_max,
            }
        )
    if len(out) <= 6:
        raise _fail(
            path,
            cable_set,
            f"{len(out)} cables; a redundantly actuated spatial robot needs at least 7",
        )
    return out


def _num(x: float) -> str:
    return repr(float(x)) if x != int(x) or abs(x) >= 1e15 else f"{int(x)}.0"


def _vec(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def caspr_to_yaml(bodies: str | Path, cables: str | Path, name: str | None = None) -> str:
    """The rpmap robot YAML text of a CASPR model (see the module docstring).

    Raises
    ------
    RobotFileError
        One line naming the file and the element that cannot be imported.
    """
    bodies, cables = Path(bodies), Path(cables)
    body = _body(bodies)
    legs = _cables(cables)
    parent = body["parent"]
    name = name or bodies.stem.removesuffix("_bodies")
    lines = [
        f"# {name}: imported from the CASPR model {bodies.name} + {cables.name}",
        "# (rpmap robot import caspr). Base frame: CASPR's, moved to the link's parent location",
        f"# {_vec(parent)} m, so x, y, z are CASPR's q1..q3; angles are rpmap's roll/pitch/yaw.",
    ]
    if any(leg["T_min"] == ZERO_FORCE_MIN for leg in legs):
        lines.append(
            f"# force_min 0 in CASPR became T_min = {ZERO_FORCE_MIN:g} N (rpmap: T_min > 0)."
        )
    lines += [
        f"name: {name}",
        "platform:",
        "  kind: spatial",
        f"  mass: {_num(body['mass'])}",
        f"  com: {_vec(body['com'])}",
        "  inertia: [" + ", ".join(_vec(row) for row in body["inertia"]) + "]",
        "legs:",
    ]
    for leg in legs:
        lines.append(
            f"  - {{kind: cable, base: {_vec(leg['base'] - parent)}, anchor: {_vec(leg['anchor'])}, "
            f"T_min: {_num(leg['T_min'])}, T_max: {_num(leg['T_max'])}}}  # {leg['name']}"
        )
    if body["q_min"] is not None and body["q_max"] is not None:
        lo, hi = np.array(body["q_min"][:3]), np.array(body["q_max"][:3])
    else:
        points = np.array([leg["base"] - parent for leg in legs])
        if body["q_initial"] is not None:
            points = np.vstack([points, body["q_initial"][:3]])
        lo, hi = points.min(axis=0), points.max(axis=0)
    lines.append("workspace:")
    for axis, a, b in zip("xyz", lo, hi, strict=True):
        count = GRID_POINTS if b > a else 1
        lines.append(f"  {axis}: [{_num(a)}, {_num(b)}, {count}]")
    for axis in ("roll_deg", "pitch_deg", "yaw_deg"):
        lines.append(f"  {axis}: [0.0, 0.0, 1]")
    return "\n".join(lines) + "\n"
