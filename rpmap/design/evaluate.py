"""One design's objectives and constraints on the required grid, with the exact nullspace engine.

In memory and in this process: the robot of the design (:meth:`DesignSpec.robot`), then the map
job's own chunk evaluation (:func:`rpmap.jobs.areas.evaluate_chunks`: compiled kinematics,
masks, the engine) over the required poses as one chunk, so the numbers are those a
``rpmap areas`` (and ``rpmap capacity``) run on the design's robot file gives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap.capacity import CapacityOptions
from rpmap.design.spec import DesignSpec
from rpmap.errors import RobotFileError
from rpmap.feasibility import DriveBounds, NullspaceEngine
from rpmap.grid import MapAxis, grid_shape, poses_of_chunk
from rpmap.jobs.areas import evaluate_chunks

#: The value of every objective of a design that makes no valid robot (all are maximised).
INVALID = -1.0


@dataclass(frozen=True)
class Evaluation:
    """A design's figures on one grid.

    Attributes
    ----------
    objectives
        Shape (K,): in the spec's order — coverage (share of the grid's poses, 1), payload (the
        capacity margin's unit: N, N m or weighted), conditioning (1); :data:`INVALID` for an
        invalid robot (payload -inf where no sign vector holds every pose).
    constraints
        Shape (2,): reachable share, nonsingular share (reachable and not singular).
    feasible
        Every constraint of the spec holds (and the robot is valid).
    best_sign
        The sign vector index of the coverage (-1: none good anywhere).
    """

    objectives: np.ndarray
    constraints: np.ndarray
    feasible: bool
    best_sign: int


def evaluate_design(spec: DesignSpec, x: np.ndarray, coarse: bool = False) -> Evaluation:
    """The objectives and constraints of design ``x`` (V,) on the required grid (every
    ``spec.coarse``-th point per axis when ``coarse``)."""
    axes = spec.coarse_axes if coarse else spec.axes
    try:
        robot = spec.robot(x)
    except RobotFileError:
        K = len(spec.objectives)
        return Evaluation(np.full(K, INVALID), np.zeros(2), False, -1)
    return evaluate_robot(spec, robot, axes)


def evaluate_robot(spec: DesignSpec, robot, axes: tuple[MapAxis, ...]) -> Evaluation:
    """The spec's objectives and constraints for ``robot`` over the required poses of the grid
    ``axes`` (all of them, or those in the spec's disc)."""
    P = int(np.prod(grid_shape(axes)))
    capacity = None if spec.load is None else CapacityOptions(load=spec.load)
    (chunk,) = evaluate_chunks(
        robot, axes, P, [0], NullspaceEngine(), DriveBounds(robot.T_min, robot.T_max),
        spec.singular_threshold, capacity=capacity,
    )
    S = 2 ** int(robot.n)
    required = spec.required(poses_of_chunk(axes, P, 0))
    good = np.unpackbits(chunk.good[required], axis=1, bitorder="little", count=S).astype(bool)
    good_count = good.sum(axis=0)
    best_sign = int(np.argmax(good_count)) if good_count.max() > 0 else -1
    reachable = chunk.reachable[required]
    tested = reachable & ~chunk.singular[required]
    values = []
    for name in spec.objectives:
        if name == "coverage":
            values.append(good_count.max() / required.sum())
        elif name == "conditioning":
            values.append(float(np.min(chunk.conditioning[required])))
        else:  # payload: the best single sign vector's least margin over the poses
            assert chunk.capacity is not None  # the payload objective asks for the margins
            margin = chunk.capacity["margin"][required]
            margin = np.where(np.isnan(margin), -np.inf, margin)
            values.append(float(np.max(np.min(margin, axis=0))))
    shares = np.array([reachable.mean(), tested.mean()])
    limits = np.array([spec.constraints.get(c, 0.0) for c in ("reachable", "nonsingular")])
    return Evaluation(
        np.array(values, dtype=float), shares, bool(np.all(shares >= limits)), best_sign
    )
