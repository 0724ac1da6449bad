"""A stiffness control study over a set of poses: targets, the task at every pose, its summary.

What ``rpmap stiffness control`` computes, as a library call: :func:`run_control_study` takes a
robot, a :class:`PoseSet` (a workspace grid, a circle or listed poses) and the task's targets,
builds the required load F_e and the task parameters at every pose, solves the task
(:func:`rpmap.stiffness.tasks.solve_stiffness_task`) and optionally K_S along sampled directions
(:func:`rpmap.stiffness.matrices.directional_stiffness`) or the max-directional sweep.
:func:`rpmap.io.stiffness.write_stiffness_study` stores the result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, TypedDict

import numpy as np
from numpy.typing import NDArray

from rpmap._typing import FloatArray
from rpmap.errors import PoseError, RpmapError
from rpmap.grid import MapAxis, build_axes
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import Robot
from rpmap.stiffness.matrices import (
    check_directions,
    directional_stiffness,
    evaluate_stiffness,
    sample_directions,
)
from rpmap.stiffness.tasks import (
    DEFAULT_SINGULAR_THRESHOLD,
    STATUS_NAMES,
    StiffnessTaskResult,
    check_drive_count,
    solve_stiffness_task,
    status_counts,
    sweep_max_directional,
)


@dataclass(frozen=True)
class PoseSet:
    """The poses of a study.

    Attributes
    ----------
    poses
        (P, m) in m / rad.
    axes
        The grid (C-order flattening gives ``poses``), or None.
    circle
        (4,) cx, cy, R (m), N of a circle of a point2d robot, or None.
    angle
        (P,) rad: polar angle of each circle pose (counter-clockwise from +x), or None.
    """

    poses: FloatArray
    axes: tuple[MapAxis, ...] | None = None
    circle: FloatArray | None = None
    angle: FloatArray | None = None


def listed_poses(poses: FloatArray) -> PoseSet:
    """Poses given one by one, (P, m) m/rad."""
    return PoseSet(poses=np.atleast_2d(np.asarray(poses, dtype=float)))


def grid_poses(robot: Robot, grids: Sequence[str] = ()) -> PoseSet:
    """The robot's workspace grid, with ``NAME=LO:HI:NUM`` overrides (:func:`build_axes`)."""
    axes = tuple(build_axes(robot.coordinates, robot.angular, robot.workspace, grids))
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    return PoseSet(poses=np.stack([g.reshape(-1) for g in mesh], axis=1), axes=axes)


def circle_poses(robot: Robot, circle: FloatArray, text: str = "") -> PoseSet:
    """N poses on the circle (cx, cy, R, N) (m) of a point2d robot, counter-clockwise from +x;
    ``text`` is the circle as given, for messages."""
    if robot.coordinates[:2] != ("x", "y") or robot.m != 2:
        raise PoseError("--circle needs a point2d robot (coordinates x, y)")
    cx, cy, radius, count = (float(v) for v in circle)
    if radius <= 0 or count < 1 or count != int(count):
        raise PoseError(f"--circle {text!r}: need R > 0 and an integer N >= 1")
    angle = 2 * np.pi * np.arange(int(count)) / int(count)
    poses = np.column_stack([cx + radius * np.cos(angle), cy + radius * np.sin(angle)])
    return PoseSet(poses=poses, circle=np.array([cx, cy, radius, count]), angle=angle)


@dataclass(frozen=True)
class ControlStudy:
    """A stiffness control task solved at every pose of a :class:`PoseSet`.

    Attributes
    ----------
    F_e
        (P, m) required load on the platform (N, N·m).
    T_max, k_phi
        (n,) the drive bounds and stiffnesses used (motor side with gears).
    gear_ratio
        (n,) or None (no gears).
    k, K_target
        The task parameters of isotropic-k (N/m) and assign ((m, m)), or None.
    directions
        (D, m) unit directions of ``K_S`` or ``sweep``, or None.
    K_S
        (P, D): K_S of the resulting K_X along each direction, or None.
    sweep
        (P, D): K_S maximised along each direction (max-directional), or None.
    """

    task: str
    condition_on: str
    pose_set: PoseSet
    F_e: FloatArray
    T_max: FloatArray
    k_phi: FloatArray
    gear_ratio: FloatArray | None
    singular_threshold: float
    k: float | None
    K_target: FloatArray | None
    result: StiffnessTaskResult
    directions: FloatArray | None = None
    K_S: FloatArray | None = None
    sweep: FloatArray | None = None

    @property
    def status_names(self) -> tuple[str, ...]:
        """Names of the codes in ``result.status``."""
        return tuple(STATUS_NAMES)

    def summary(self) -> StudySummary:
        """What :meth:`summary_lines` and :meth:`summary_record` report."""
        return StudySummary.of(self.result, int(np.size(self.k_phi)))

    def summary_lines(self, robot: Robot, report_gear_scale: float | None = None) -> list[str]:
        """The printed summary (:meth:`StudySummary.lines`)."""
        return StudySummary.of(self.result, robot.n).lines(report_gear_scale)

    def summary_record(self) -> dict[str, Any]:
        """The summary as a JSON-able dict (``--json``, :meth:`StudySummary.record`)."""
        return self.summary().record()


@dataclass(frozen=True)
class StudySummary:
    """What the summary of a study reports, from its per-pose results (the file writer of
    :mod:`rpmap.io.stiffness` builds it chunk by chunk, without the whole study in memory).

    Attributes
    ----------
    n
        Drives of the robot.
    status
        (P,) int8 status codes (``STATUS_NAMES``).
    k_a11, k_p11, objective
        (S,) k_11 of K_Xa and K_Xp (N/m) and the objective at the S solved poses, in pose order.
    n_positive_definite
        Poses where K_X is positive definite.
    """

    task: str
    condition_on: str
    n_equations: int
    criterion: str
    n: int
    status: NDArray[np.int8]
    k_a11: FloatArray
    k_p11: FloatArray
    objective: FloatArray
    n_positive_definite: int

    @classmethod
    def of(
        cls, result: StiffnessTaskResult, n: int, positive_definite: NDArray[np.bool_] | None = None
    ) -> StudySummary:
        """The summary of ``result`` (all its poses) on a robot with ``n`` drives
        (``positive_definite``: ``result.positive_definite()`` if already computed)."""
        ok = result.solved
        if positive_definite is None:
            positive_definite = result.positive_definite()
        return cls(
            task=result.task,
            condition_on=result.condition_on,
            n_equations=int(result.n_equations),
            criterion=result.criterion,
            n=int(n),
            status=np.asarray(result.status, dtype=np.int8),
            k_a11=result.K_Xa[ok, 0, 0],
            k_p11=result.K_Xp[ok, 0, 0],
            objective=result.objective[ok],
            n_positive_definite=int(np.sum(positive_definite)),
        )

    @classmethod
    def join(cls, parts: Sequence[StudySummary]) -> StudySummary:
        """The summary of consecutive parts of the poses (in order) from theirs."""
        first = parts[0]
        return replace(
            first,
            status=np.concatenate([p.status for p in parts]),
            k_a11=np.concatenate([p.k_a11 for p in parts]),
            k_p11=np.concatenate([p.k_p11 for p in parts]),
            objective=np.concatenate([p.objective for p in parts]),
            n_positive_definite=sum(p.n_positive_definite for p in parts),
        )

    def status_counts(self) -> dict[str, int]:
        """Number of poses per status name."""
        return status_counts(self.status)

    def lines(self, report_gear_scale: float | None = None) -> list[str]:
        """The printed summary: status counts, criterion, k_a11/k_p11/objective statistics,
        positive definite poses, and (with ``report_gear_scale`` I) the means scaled for I:1
        gears as the thesis does (same T: k_a ×I, k_p ×I², 5.1.6)."""
        counts = ", ".join(f"{k} {v}" for k, v in self.status_counts().items() if v)
        lines = [
            f"task {self.task} (conditions on {self.condition_on} stiffness), "
            f"{self.n_equations} equality rows, n = {self.n}: {counts}",
            f"  T chosen by: {self.criterion}",
        ]
        if self.k_a11.size == 0:
            return lines
        ka, kp = self.k_a11, self.k_p11

        def stats(name: str, v: FloatArray) -> str:
            return (
                f"  {name}: mean {np.mean(v):.4g}, mean |.| {np.mean(np.abs(v)):.4g}, median "
                f"{np.median(v):.4g}, min {np.min(v):.4g}, max {np.max(v):.4g}"
            )

        lines += [
            stats("k_a11 [N/m]", ka),
            stats("k_p11 [N/m]", kp),
            stats("objective", self.objective),
            f"  K_X positive definite at {self.n_positive_definite} of {ka.size} solved poses",
        ]
        if report_gear_scale:
            i = report_gear_scale
            lines.append(
                f"  with {i:g}:1 gears and the same T (5.1.6): mean k_a11 {i * np.mean(ka):.4g}, "
                f"mean k_p11 {i * i * np.mean(kp):.4g}"
            )
        return lines

    def record(self) -> dict[str, Any]:
        """The summary as a JSON-able dict (``--json``)."""
        ka, kp = self.k_a11, self.k_p11
        any_ok = bool(ka.size)
        return {
            "task": self.task,
            "condition_on": self.condition_on,
            "n_equations": self.n_equations,
            "criterion": self.criterion,
            "status_counts": self.status_counts(),
            "mean_k_a11": float(np.mean(ka)) if any_ok else None,
            "mean_abs_k_a11": float(np.mean(np.abs(ka))) if any_ok else None,
            "mean_k_p11": float(np.mean(kp)) if any_ok else None,
            "positive_definite": self.n_positive_definite,
        }


class ControlOptions(TypedDict, total=False):
    """The keyword arguments of :func:`run_control_study` (the task's targets and options), as
    the parallel jobs of :mod:`rpmap.jobs.stiffness` take them and pass them on."""

    load: FloatArray | None
    circle_load: float | None
    direction: FloatArray | None
    normal_to_circle: bool
    k: float | None
    target_upper: FloatArray | None
    condition_on: str
    T_max: FloatArray | None
    no_T_max: bool
    k_phi: FloatArray | None
    gear_ratio: FloatArray | None
    n_directions: int | None
    n_sweep: int | None
    singular_threshold: float | None


def _per_pose(values: FloatArray, count: int) -> FloatArray:
    return np.broadcast_to(np.asarray(values, dtype=float), (count, values.shape[-1])).copy()


def _per_drive(values: FloatArray | None, default: FloatArray, n: int) -> FloatArray:
    if values is None:
        return np.asarray(default, dtype=float)
    return np.broadcast_to(np.asarray(values, dtype=float), (n,)).copy()


def check_study_directions(n_poses: int, n_directions: int | None, n_sweep: int | None) -> None:
    """The K_S table of a study of ``n_poses`` poses within the limits, for ``--directions`` or
    ``--sweep`` (:func:`rpmap.stiffness.matrices.check_directions`; 0 or None: none)."""
    for count, option in ((n_directions, "--directions"), (n_sweep, "--sweep")):
        if count:
            check_directions(n_poses, int(count), option)


def run_control_study(
    robot: Robot,
    task: str,
    pose_set: PoseSet,
    *,
    load: FloatArray | None = None,
    circle_load: float | None = None,
    direction: FloatArray | None = None,
    normal_to_circle: bool = False,
    k: float | None = None,
    target_upper: FloatArray | None = None,
    condition_on: str = "total",
    T_max: FloatArray | None = None,
    no_T_max: bool = False,
    k_phi: FloatArray | None = None,
    gear_ratio: FloatArray | None = None,
    n_directions: int | None = None,
    n_sweep: int | None = None,
    singular_threshold: float | None = None,
) -> ControlStudy:
    """Solve the stiffness control ``task`` at every pose of ``pose_set``.

    Parameters
    ----------
    load
        (m,) the required load F_e (N, N·m), the same at every pose; or
    circle_load
        with a circle: F_e = circle_load × the outward normal at each pose (N).
    direction
        max-directional: (m,) the direction of K_S at every pose; or ``normal_to_circle``.
    k
        isotropic-k: the prescribed k_11 (N/m).
    target_upper
        assign: the upper triangle of K_X row by row (m(m+1)/2 values).
    T_max, k_phi
        (1,) or (n,) overrides of the robot's; ``no_T_max``: equality tasks without a bound.
    gear_ratio
        (n,) or None (no gears).
    n_directions
        Also K_S of each resulting K_X along this many sampled directions; or
    n_sweep
        max-directional: also maximise K_S along each of this many sampled directions.

    Raises
    ------
    PoseError, RpmapError
        Missing or contradictory targets, a task needing more drives than the robot has.
    """
    m, n = robot.m, robot.n
    check_drive_count(task, n, m)
    P = len(pose_set.poses)
    angle = pose_set.angle
    if (load is None) == (circle_load is None):
        raise PoseError("give exactly one of --load and --circle-load")
    if circle_load is not None:
        if angle is None:
            raise PoseError("--circle-load needs --circle")
        F_e = circle_load * np.column_stack([np.cos(angle), np.sin(angle)])
    else:
        assert load is not None  # exactly one of load, circle_load (checked above)
        F_e = _per_pose(load, P)
    directions_per_pose = None
    if task == "max-directional":
        if normal_to_circle == (direction is not None):
            raise PoseError(
                "max-directional: give exactly one of --direction and --normal-to-circle"
            )
        if normal_to_circle:
            if angle is None:
                raise PoseError("--normal-to-circle needs --circle")
            directions_per_pose = np.column_stack([np.cos(angle), np.sin(angle)])
        else:
            assert direction is not None  # exactly one of the two (checked above)
            directions_per_pose = _per_pose(direction, P)
    elif direction is not None or normal_to_circle:
        raise PoseError(f"--direction/--normal-to-circle belong to max-directional, not {task}")
    K_target = None
    if task == "assign":
        if target_upper is None:
            raise PoseError("assign needs --target K11,K12,…,Kmm (upper triangle, row by row)")
        K_target = np.zeros((m, m))
        K_target[np.triu_indices(m)] = target_upper
        K_target = K_target + np.triu(K_target, 1).T
    if task == "isotropic-k" and k is None:
        raise PoseError("isotropic-k needs --k")
    T_max = _per_drive(T_max, robot.T_max, n)
    if no_T_max:
        if task.startswith("max-"):
            raise RpmapError(f"--no-T-max: task {task} is an LP over the T_max box; it needs T_max")
        T_max = np.full(n, np.inf)
    given_k_phi = k_phi is not None
    k_phi = _per_drive(k_phi, robot.k_phi, n)
    if n_directions and n_sweep:
        raise PoseError("give --directions or --sweep, not both (they share /directional)")
    if n_sweep and task != "max-directional":
        raise PoseError("--sweep belongs to max-directional")
    check_study_directions(len(pose_set.poses), n_directions, n_sweep)
    threshold = DEFAULT_SINGULAR_THRESHOLD if singular_threshold is None else singular_threshold

    kin = evaluate_kinematics(robot, pose_set.poses)
    # the robot's own drive stiffnesses may depend on the pose (cables with EA: EA / L)
    k_pose = k_phi if given_k_phi else robot.drive_stiffness(np.nan_to_num(kin.phi, nan=1.0))
    result = solve_stiffness_task(
        task,
        kin.jacobian,
        kin.hessians,
        F_e,
        k_phi=k_pose,
        T_max=T_max,
        k=k,
        K_target=K_target,
        direction=directions_per_pose,
        gear_ratio=gear_ratio,
        singular_threshold=threshold,
        condition_on=condition_on,
        fixed_signs=robot.fixed_signs,
    )
    directions = K_S = sweep = None
    if n_directions:
        directions = sample_directions(m, n_directions)
        K_S = directional_stiffness(result.K_X, directions)
    if n_sweep:
        directions = sample_directions(m, n_sweep)
        sweep = sweep_max_directional(
            kin.jacobian,
            kin.hessians,
            F_e,
            directions,
            T_max=T_max,
            k_phi=k_pose,
            gear_ratio=gear_ratio,
            singular_threshold=threshold,
            condition_on=condition_on,
            fixed_signs=robot.fixed_signs,
        )
    return ControlStudy(
        task=task,
        condition_on=condition_on,
        pose_set=pose_set,
        F_e=F_e,
        T_max=T_max,
        k_phi=k_phi,
        gear_ratio=gear_ratio,
        singular_threshold=float(threshold),
        k=k,
        K_target=K_target,
        result=result,
        directions=directions,
        K_S=K_S,
        sweep=sweep,
    )


def stiffness_at_poses(
    robot: Robot,
    poses: FloatArray,
    T: FloatArray,
    *,
    gear_ratio: FloatArray | None = None,
    directions: Sequence[FloatArray] = (),
    n_directions: int | None = None,
) -> list[dict]:
    """K_Xa (4.1.7a), K_Xp (4.1.8), K_X, eigenvalues and K_S at each pose for drive forces T.

    Parameters
    ----------
    poses
        (P, m) m/rad.
    T
        (n,) or (P, n) drive forces (N, N·m; motor side with gears).
    directions
        Directions (m,) of K_S = dᵀK_X d/dᵀd; ``n_directions``: also along that many sampled.

    Returns
    -------
    list of dict
        One record per pose: pose (file units), coordinates, reachable, F_e = J⁺ᵀT (with gears
        the motor-side J⁺), K_Xa, K_Xp, K_X, eigenvalues, positive_definite, and K_S /
        K_S_sampled {directions, K_S} when asked for.
    """
    if n_directions:
        check_directions(len(poses), n_directions, "--directions")
    kin = evaluate_kinematics(robot, poses)
    J = kin.jacobian if gear_ratio is None else kin.jacobian * gear_ratio[None, :, None]
    k_pose = robot.drive_stiffness(np.nan_to_num(kin.phi, nan=1.0))  # EA / L for cables
    res = evaluate_stiffness(kin.jacobian, kin.hessians, T, k_pose, gear_ratio=gear_ratio)
    F_e = np.einsum("pkm,pk->pm", J, np.broadcast_to(T, (len(poses), robot.n)))
    sampled = sample_directions(robot.m, n_directions) if n_directions else None
    eigenvalues, positive = res.eigenvalues(), res.positive_definite()
    records = []
    for p in range(len(poses)):
        rec = {
            "pose": robot.to_file_units(poses[p]),
            "coordinates": list(robot.file_coordinate_names()),
            "reachable": bool(kin.reachable[p]),
            "F_e": F_e[p],
            "K_Xa": res.K_Xa[p],
            "K_Xp": res.K_Xp[p],
            "K_X": res.K_X[p],
            "eigenvalues": eigenvalues[p],
            "positive_definite": bool(positive[p]),
        }
        if len(directions):
            rec["K_S"] = directional_stiffness(res.K_X[p], np.array(directions))[0]
        if sampled is not None:
            ks = directional_stiffness(res.K_X[p], sampled)[0]
            rec["K_S_sampled"] = {"directions": sampled, "K_S": ks}
        records.append(rec)
    return records


__all__ = [
    "ControlOptions",
    "ControlStudy",
    "PoseSet",
    "StudySummary",
    "circle_poses",
    "grid_poses",
    "listed_poses",
    "run_control_study",
    "stiffness_at_poses",
]
