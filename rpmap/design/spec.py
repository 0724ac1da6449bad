"""Design files (YAML): a robot file with variables, the required workspace, objectives and
constraints — read and validated like robot files (one-line errors naming file, key and value).

Format::

    robot:                  # a robot file's content (or robot_file: PATH, relative to this file)
      platform: {kind: point2d}
      legs:
        - {kind: rotary, base: [0, 0], l1: "${l}", l2: "${l}", branch: 1}
        - {kind: rotary, base: ["${a}", 0], l1: "${l}", l2: "${l}", branch: 1}
        ...
      workspace: {x: [0, 1, 2], y: [0, 1, 2]}   # replaced by the required workspace below
    variables:              # name: [lower, upper], the search box
      a: [0.3, 0.8]
      l: [0.4, 0.8]
    workspace:              # the required workspace: per coordinate [min, max, num] (deg for angles)
      x: [0.1, 0.4, 31]
      y: [0.1, 0.4, 31]
    disc: {centre: [0.25, 0.25], radius: 0.15}   # optional: only the grid poses whose first
                            # len(centre) coordinates (lengths, m) lie within the disc (or ball)
    objectives:             # all maximised; one: differential evolution, several: a Pareto front
      - coverage            # share of the required poses where the best single sign vector is good
      - payload: {ball: 1.0}   # max over s of the min capacity margin over the poses (a LoadSet:
                               # F, ball, box)
      - conditioning        # worst σ_min/σ_max of J⁺ over the required poses
    constraints:            # shares of the required poses, each >= the value (default none)
      reachable: 1.0
      nonsingular: 1.0      # reachable with σ_min/σ_max >= singular_threshold
    singular_threshold: 1.0e-3   # optional
    coarse: 2               # optional: rank on every 2nd grid point per axis (1: no coarse grid)

A value written ``"${EXPR}"`` anywhere in the robot is an expression over the variables
(:mod:`rpmap.design.expressions`): ``"${r * cos(twist + 2*pi*3/8)}"`` lets eight legs share
one radius and one twist. Stroke limits are the legs' ``stroke`` entries (fixed or variable): a
pose outside them is unreachable, so the ``reachable`` constraint enforces them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rpmap.capacity import LoadSet
from rpmap.design.expressions import ExpressionError, compile_template, substitute
from rpmap.errors import RobotFileError
from rpmap.grid import MapAxis, build_axes, poses_of_chunk
from rpmap.inputfile import describe_value
from rpmap.jobs.areas import DEFAULT_SINGULAR_THRESHOLD
from rpmap.robot import Robot
from rpmap.robot.loader import grid_axis, parse_robot
from rpmap.robot.schema import Node, read_yaml

OBJECTIVES = ("coverage", "payload", "conditioning")
CONSTRAINTS = ("reachable", "nonsingular")
TOP_KEYS = {
    "robot", "robot_file", "variables", "workspace", "disc", "objectives", "constraints",
    "singular_threshold", "coarse",
}


@dataclass(frozen=True, eq=False)
class DesignSpec:
    """A validated design file.

    Attributes
    ----------
    path, text
        The design file and its text.
    names, lower, upper
        The variables in file order and their bounds, shape (V,) each.
    template
        The robot's YAML tree with every ``${EXPR}`` parsed (:func:`compile_template`).
    workspace_yaml
        The required workspace as written (file units), for the robot YAML of a design.
    axes
        The required grid (SI), in the order of the robot's coordinates.
    objectives
        Objective names (of :data:`OBJECTIVES`), all maximised.
    load
        The payload objective's load set, or None.
    constraints
        Constraint name → least share of the required poses.
    """

    path: str
    text: str
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    template: Any
    workspace_yaml: dict[str, Any]
    axes: tuple[MapAxis, ...]
    objectives: tuple[str, ...]
    load: LoadSet | None
    constraints: dict[str, float]
    singular_threshold: float = DEFAULT_SINGULAR_THRESHOLD
    coarse: int = 2
    coarse_axes: tuple[MapAxis, ...] = field(default=())
    disc_centre: np.ndarray | None = None
    disc_radius: float = 0.0

    def required(self, poses: np.ndarray) -> np.ndarray:
        """(P,) bool: which grid poses (P, m) are required (all, or those within the disc)."""
        if self.disc_centre is None:
            return np.ones(poses.shape[0], dtype=bool)
        k = self.disc_centre.size
        return np.linalg.norm(poses[:, :k] - self.disc_centre, axis=1) <= self.disc_radius

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Variable name → value for a parameter vector ``x`` (V,)."""
        return {n: float(v) for n, v in zip(self.names, np.asarray(x, dtype=float), strict=True)}

    def robot_yaml(self, x: np.ndarray) -> str:
        """The robot file of design ``x``: the template with the values, the required workspace."""
        data = substitute(self.template, self.values(x))
        data["workspace"] = self.workspace_yaml
        return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)

    def robot(self, x: np.ndarray) -> Robot:
        """The robot of design ``x``; :class:`RobotFileError` (naming the design file) when the
        values make an invalid robot (e.g. a negative length)."""
        try:
            text = self.robot_yaml(x)
        except ExpressionError as e:
            raise RobotFileError(self.path, "robot", f"{e} (design {self.values(x)})") from None
        data = yaml.safe_load(text)
        try:
            return parse_robot(data, text, self.path)
        except RobotFileError as e:
            where = f"robot.{e.key_path}" if e.key_path else "robot"
            raise RobotFileError(self.path, where, f"{e.message} (design {self.values(x)})") from e


def _error(path: str):
    def make(key_path: str, message: str) -> RobotFileError:
        return RobotFileError(path, f"robot.{key_path}" if key_path else "robot", message)

    return make


def load_design(path: str | Path) -> DesignSpec:
    """Read and validate a design file (see the module docstring).

    Raises
    ------
    RobotFileError
        One line naming the file, the key path and the value: unknown or missing keys, bad
        bounds, an expression with a name or construct not allowed, an unknown objective, or a
        robot that is invalid with every variable at the middle of its bounds.
    """
    source = str(path)
    data, text = read_yaml(path)
    top = Node(data, source).mapping(TOP_KEYS, required={"variables", "workspace", "objectives"})
    if ("robot" in top) == ("robot_file" in top):
        raise Node(data, source).error("give exactly one of robot (a mapping) and robot_file")
    if "robot" in top:
        robot_node = top["robot"]
        robot_node.mapping(
            {"name", "description", "platform", "drives", "legs", "workspace"},
            required={"platform", "legs"},
        )
        robot_data = dict(robot_node.value)
    else:
        robot_path = Path(source).parent / top["robot_file"].string()
        robot_data, _ = read_yaml(robot_path)
        if not isinstance(robot_data, dict):
            raise top["robot_file"].error(f"{robot_path} must hold a mapping")
    names, lower, upper = _variables(top["variables"])
    make_error = _error(source)
    template, used = compile_template(robot_data, set(names), make_error)
    unused = [n for n in names if n not in used]
    if unused:
        raise top["variables"].error(f"variable {unused[0]!r} is used by no expression in the robot")
    objectives, load = _objectives(top["objectives"])
    constraints = _constraints(top["constraints"]) if "constraints" in top else {}
    threshold = (
        top["singular_threshold"].number(positive=True)
        if "singular_threshold" in top
        else DEFAULT_SINGULAR_THRESHOLD
    )
    coarse = top["coarse"].integer(minimum=1, maximum=100) if "coarse" in top else 2
    # the robot at the middle of the box must be valid: it gives the platform kind for the grid
    middle = (lower + upper) / 2
    try:
        probe_data = substitute(template, dict(zip(names, middle, strict=True)))
    except ExpressionError as e:
        raise make_error("", f"{e} with every variable at its midpoint") from None
    kind_robot = _robot_at(probe_data, source, top)
    axes = _required_axes(top["workspace"], kind_robot)
    for key in ("F", "box"):
        value = None if load is None else getattr(load, key)
        if value is not None and value.shape != (kind_robot.m,):
            raise Node(value.tolist(), source, f"objectives.payload.{key}").error(
                f"must be a list of m = {kind_robot.m} loads, got {value.tolist()}"
            )
    spec = DesignSpec(
        path=source,
        text=text,
        names=names,
        lower=lower,
        upper=upper,
        template=template,
        workspace_yaml=dict(top["workspace"].value),
        axes=axes,
        objectives=objectives,
        load=load,
        constraints=constraints,
        singular_threshold=threshold,
        coarse=coarse,
        coarse_axes=tuple(_every(a, coarse) for a in axes),
        **(_disc(top["disc"], kind_robot) if "disc" in top else {}),
    )
    for axes_of_level in (spec.axes, spec.coarse_axes):
        P = int(np.prod([a.values.size for a in axes_of_level]))
        if not spec.required(poses_of_chunk(axes_of_level, P, 0)).any():
            raise top["disc"].error("holds no pose of the (coarse) required grid")
    spec.robot(middle)  # every expression evaluates and the robot is valid at the midpoint
    return spec


def _robot_at(probe_data: dict, source: str, top: dict[str, Node]) -> Robot:
    """The robot with the midpoint values and the required workspace (for the platform kind)."""
    probe_data = dict(probe_data)
    probe_data["workspace"] = top["workspace"].value
    try:
        return parse_robot(probe_data, "", source)
    except RobotFileError as e:
        if e.key_path.startswith("workspace"):
            raise RobotFileError(source, e.key_path, e.message) from e
        where = f"robot.{e.key_path}" if e.key_path else "robot"
        raise RobotFileError(
            source, where, f"{e.message} (with every variable at its midpoint)"
        ) from e


def _variables(node: Node) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    if not isinstance(node.value, dict) or not node.value:
        raise node.error(f"must be a mapping name: [lower, upper], got {describe_value(node.value)}")
    fields = node.mapping(set(node.value))
    names, lower, upper = [], [], []
    for name, sub in fields.items():
        if not name.isidentifier() or name in ("pi", "sin", "cos", "tan", "sqrt", "abs"):
            raise sub.error("a variable name must be an identifier other than a function or pi")
        lo, hi = sub.vector(2)
        if not lo < hi:
            raise sub.error(f"must be [lower, upper] with lower < upper, got {sub.value!r}")
        names.append(name)
        lower.append(lo)
        upper.append(hi)
    return tuple(names), np.array(lower), np.array(upper)


def _objectives(node: Node) -> tuple[tuple[str, ...], LoadSet | None]:
    names: list[str] = []
    load = None
    for item in node.items(maximum=len(OBJECTIVES)):
        if isinstance(item.value, dict):
            fields = item.mapping({"payload"}, required={"payload"})
            name, load = "payload", _load(fields["payload"])
        else:
            name = item.string(OBJECTIVES)
            if name == "payload":
                load = LoadSet()
        if name in names:
            raise item.error(f"objective {name!r} is given twice")
        names.append(name)
    return tuple(names), load


def _numbers(node: Node) -> np.ndarray:
    size = len(node.value) if isinstance(node.value, list) else -1
    return node.vector(size)


def _load(node: Node) -> LoadSet:
    """A load set ``{F: [...], ball: r, box: [...]}`` (N, N m; lengths m checked later)."""
    f = node.mapping({"F", "ball", "box"})
    F = _numbers(f["F"]) if "F" in f else None
    box = _numbers(f["box"]) if "box" in f else None
    if box is not None and np.any(box < 0):
        raise f["box"].error(f"half-widths must be >= 0, got {box.tolist()}")
    ball = f["ball"].number(nonnegative=True) if "ball" in f else 0.0
    return LoadSet(F=F, ball=ball, box=box)


def _disc(node: Node, robot: Robot) -> dict[str, Any]:
    f = node.mapping({"centre", "radius"}, required={"centre", "radius"})
    size = len(f["centre"].value) if isinstance(f["centre"].value, list) else -1
    if not 1 <= size <= robot.m or any(robot.angular[:size]):
        raise f["centre"].error(
            f"must list the first k coordinates ({', '.join(robot.coordinates)}; lengths only), "
            f"got {describe_value(f['centre'].value)}"
        )
    return {"disc_centre": f["centre"].vector(size, "m"), "disc_radius": f["radius"].number("m", positive=True)}


def _constraints(node: Node) -> dict[str, float]:
    out = {}
    for name, sub in node.mapping(set(CONSTRAINTS)).items():
        value = sub.number()
        if not 0 <= value <= 1:
            raise sub.error(f"must be a share in [0, 1], got {value:g}")
        out[name] = value
    return out


def _required_axes(node: Node, robot: Robot) -> tuple[MapAxis, ...]:
    names = [f"{c}_deg" if a else c for c, a in zip(robot.coordinates, robot.angular)]
    fields = node.mapping(set(names), required=set(names))
    axes = [
        grid_axis(fields[name], coord, angular)
        for name, coord, angular in zip(names, robot.coordinates, robot.angular)
    ]
    return build_axes(robot.coordinates, robot.angular, axes)


def _every(axis: MapAxis, step: int) -> MapAxis:
    """Every ``step``-th value of an axis (the last one kept): the coarse grid."""
    index = np.unique(np.r_[np.arange(0, axis.values.size, step), axis.values.size - 1])
    wraps = axis.wraps and index.size == axis.values.size
    return MapAxis(axis.name, axis.values[index], axis.angular, wraps)
