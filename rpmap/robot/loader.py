"""Loading and validating robot description files (YAML).

Format (SI units; angles in degrees, in keys ending in ``_deg``)::

    name: planar_4rr                 # optional, default: the file's stem
    description: free text           # optional
    platform:
      kind: point2d                  # point2d | planar | point3d | spatial
      mass: 0.5                      # kg, optional (dynamics)
      com: [0, 0]                    # m, platform frame, optional
      inertia: 0.001                 # kg m^2 about the com: scalar (planar), 3x3 list (spatial)
    drives:                          # defaults for every leg, each overridable in a leg
      T_min: 1.0e-6                  # N or N m (> 0): the anti-backlash reserve
      T_max: 10                      # N or N m, or null for no limit
      k_phi: 1000                    # N/m or N m/rad, drive stiffness
      gear_ratio: 1                  # motor angle / drive angle
    legs:
      - kind: rotary                 # rotary | rotary3d | slider | telescopic | cable
                                     # (rpmap.robot.legs)
        base: [0, 0]                 # m, base frame
        anchor: [0, 0]               # m, platform frame (omit for point platforms)
        l1: 0.6                      # m, crank
        l2: 0.6                      # m, rod
        branch: 1                    # +1 / -1, assembly branch
        links: {crank: {mass: 0.2, inertia: 0.002}, rod: {mass: 0.2, inertia: 0.006}}
        sign: 1                      # optional: the drive force's fixed sign (+1 / -1);
                                     # cables are fixed to +1 (pulling)
    workspace:                       # the default grid: [min, max, number of points]
      x: [-0.2, 0.7, 46]
      y: [-0.2, 0.7, 46]
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rpmap.robot.legs import COMMON_LEG_KEYS, DRIVE_KEYS, LEG_KINDS, LinkBody
from rpmap.robot.legs.base import any_leg_keys, branch_value, leg_kinds_in
from rpmap.robot.model import MAX_LEGS, GridAxis, PlatformBody, Robot
from rpmap.robot.platform import PLATFORM_KINDS, PlatformKind
from rpmap.robot.schema import Node, read_yaml

#: Grids larger than this many poses per axis are almost certainly a typo.
MAX_AXIS_POINTS = 100_000

DRIVE_DEFAULTS = {"T_min": 1e-6, "T_max": math.inf, "k_phi": 0.0, "gear_ratio": 1.0}

#: The keys of the mappings the loader reads itself (the legs' are in :mod:`rpmap.robot.legs`),
#: and those a file must give.
TOP_KEYS = frozenset({"name", "description", "platform", "drives", "legs", "workspace"})
TOP_REQUIRED = frozenset({"platform", "legs", "workspace"})
PLATFORM_KEYS = frozenset({"kind", "mass", "com", "inertia"})
PLATFORM_REQUIRED = frozenset({"kind"})
LEG_REQUIRED = frozenset({"kind", "base"})
LINK_KEYS = frozenset({"mass", "inertia"})
LINK_REQUIRED = frozenset({"mass"})


def load_robot(path: str | Path) -> Robot:
    """Read and validate a robot file; raises :class:`RobotFileError` naming file, key and value."""
    data, text = read_yaml(path)
    return parse_robot(data, text, str(path))


def load_robot_text(text: str, source: str = "<robot text>") -> Robot:
    """Rebuild a robot from YAML text (as stored in result files)."""
    data, text = read_yaml(source, text)
    return parse_robot(data, text, source)


def parse_robot(data: object, text: str, source: str) -> Robot:
    root = Node(data, source)
    top = root.mapping(TOP_KEYS, required=TOP_REQUIRED)
    name = top["name"].string() if "name" in top else Path(source).stem
    if "description" in top:
        top["description"].string()
    kind, body = _platform(top["platform"])
    defaults = dict(DRIVE_DEFAULTS)
    if "drives" in top:
        defaults.update(_drive_values(top["drives"].mapping(DRIVE_KEYS), DRIVE_DEFAULTS))
    legs = tuple(_leg(node, kind, defaults) for node in top["legs"].items(maximum=MAX_LEGS))
    if len(legs) <= kind.m:
        raise top["legs"].error(
            f"a redundantly actuated robot needs more drives than platform coordinates: "
            f"got n = {len(legs)} legs for m = {kind.m} ({', '.join(kind.coordinates)})"
        )
    workspace = _workspace(top["workspace"], kind)
    return Robot(
        name=name,
        platform=kind,
        legs=legs,
        workspace=workspace,
        platform_body=body,
        source=source,
        text=text,
    )


def _platform(node: Node) -> tuple[PlatformKind, PlatformBody]:
    fields = node.mapping(PLATFORM_KEYS, required=PLATFORM_REQUIRED)
    kind = PLATFORM_KINDS[fields["kind"].string(tuple(PLATFORM_KINDS))]
    mass = fields["mass"].number("kg", nonnegative=True) if "mass" in fields else 0.0
    com = fields["com"].vector(kind.dim, "m") if "com" in fields else np.zeros(kind.dim)
    inertia: np.ndarray | float = 0.0 if kind.dim == 2 else np.zeros((3, 3))
    if "inertia" in fields:
        inode = fields["inertia"]
        if kind.dim == 2:
            inertia = inode.number("kg m^2", nonnegative=True)
        else:
            rows = inode.value if isinstance(inode.value, list) else None
            if rows is None or len(rows) != 3:
                raise inode.error(f"must be a 3x3 list (kg m^2), got {inode.value!r}")
            inertia = np.array(
                [
                    Node(r, inode.path, inode.child_path(i)).vector(3, "kg m^2")
                    for i, r in enumerate(rows)
                ]
            )
            if not np.allclose(inertia, inertia.T) or np.linalg.eigvalsh(inertia).min() < -1e-12:
                raise inode.error("must be symmetric positive semi-definite (kg m^2)")
    return kind, PlatformBody(mass=mass, com=com, inertia=inertia)


def _drive_values(fields: dict[str, Node], defaults: dict[str, float]) -> dict[str, float]:
    out = {}
    for key, node in fields.items():
        if key not in DRIVE_KEYS:
            continue
        if key == "T_max" and node.value is None:
            out[key] = math.inf
        elif key == "T_min":
            out[key] = node.number("N or N m", positive=True)
        elif key == "T_max":
            out[key] = node.number("N or N m", positive=True, allow_inf=True)
        elif key == "k_phi":
            out[key] = node.number("N/m or N m/rad", nonnegative=True)
        else:
            out[key] = node.number(positive=True)
    return out


def _leg(node: Node, kind: PlatformKind, defaults: dict[str, float]):
    """One leg: the keys every leg has here, the kind's own keys by the kind's ``from_yaml``."""
    raw = node.mapping(any_leg_keys(), required=LEG_REQUIRED)
    cls = LEG_KINDS[raw["kind"].string(tuple(LEG_KINDS))]
    if kind.dim not in cls.platform_dims:
        works = "planar" if cls.platform_dims == {2} else "spatial"
        raise raw["kind"].error(
            f"{cls.kind} legs are {works}; a {kind.name} platform takes "
            f"{', '.join(leg_kinds_in(kind.dim))} legs"
        )
    fields = node.mapping(set(COMMON_LEG_KEYS | cls.yaml_keys), required=LEG_REQUIRED)
    drives = dict(defaults)
    drives.update(_drive_values(fields, defaults))
    if drives["T_max"] <= drives["T_min"]:
        raise node.error(f"T_max ({drives['T_max']:g}) must exceed T_min ({drives['T_min']:g})")
    base = fields["base"].vector(kind.dim, "m")
    if "anchor" in fields:
        anchor = fields["anchor"].vector(kind.dim, "m")
        if not kind.has_orientation and np.any(anchor != 0):
            raise fields["anchor"].error(
                f"a {kind.name} platform is a point: every anchor must be at the origin, got {anchor.tolist()}"
            )
    else:
        anchor = np.zeros(kind.dim)
    links = _links(fields["links"], cls.link_names) if "links" in fields else {}
    fixed_sign = branch_value(fields["sign"]) if "sign" in fields else 0
    common = dict(base=base, anchor=anchor, links=links, fixed_sign=fixed_sign, **drives)
    return cls.from_yaml(fields, node, kind, common)


def _links(node: Node, names: tuple[str, ...]) -> dict[str, LinkBody]:
    out = {}
    for name, sub in node.mapping(set(names)).items():
        f = sub.mapping(LINK_KEYS, required=LINK_REQUIRED)
        out[name] = LinkBody(
            mass=f["mass"].number("kg", nonnegative=True),
            inertia=f["inertia"].number("kg m^2", nonnegative=True) if "inertia" in f else 0.0,
        )
    return out


def _workspace(node: Node, kind: PlatformKind) -> tuple[GridAxis, ...]:
    names = kind.file_coordinates
    fields = node.mapping(set(names), required=set(names))
    axes = []
    for name, coord, angular in zip(names, kind.coordinates, kind.angular):
        axes.append(grid_axis(fields[name], coord, angular))
    return tuple(axes)


def grid_axis(node: Node, coordinate: str, angular: bool) -> GridAxis:
    """``[min, max, num]`` (file units) → a GridAxis in m / rad."""
    unit = "deg" if angular else "m"
    value = node.value
    if not isinstance(value, list) or len(value) != 3:
        raise node.error(
            f"must be [min, max, number of points] (min, max in {unit}), got {value!r}"
        )
    lo = Node(value[0], node.path, node.child_path(0)).number(unit)
    hi = Node(value[1], node.path, node.child_path(1)).number(unit)
    num = Node(value[2], node.path, node.child_path(2)).integer(minimum=1, maximum=MAX_AXIS_POINTS)
    if hi < lo:
        raise node.error(f"max must be >= min, got [{lo:g}, {hi:g}] {unit}")
    if num > 1 and hi == lo:
        raise node.error(f"a zero-length axis must have 1 point, got {num}")
    values = np.linspace(lo, hi, num) if num > 1 else np.array([lo])
    if angular:
        values = np.radians(values)
    return GridAxis(coordinate, values, angular)
