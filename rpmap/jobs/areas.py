"""The anti-backlash map job: :func:`map_areas` runs :class:`AreaChunks` through the chunk runner.

A task evaluates the kinematics of its chunks, masks unreachable and singular poses, runs the
feasibility engine on the rest (:meth:`rpmap.feasibility.FeasibilityEngine.test_bits`) and
returns the bit-packed results, one :class:`rpmap.io.areas.ChunkResult` per chunk; the map's work
file (:class:`rpmap.io.areas.MapWriter`) stores them. Inside a task poses are evaluated in blocks
of ``BLOCK_POSES`` (cache-sized arrays).
"""

from __future__ import annotations

import json
import logging
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from rpmap.capacity import CapacityOptions, capacity_attrs, capacity_for_chunk
from rpmap.errors import SolverError
from rpmap.feasibility import DriveBounds, FeasibilityEngine, NullspaceEngine
from rpmap.grid import (
    DEFAULT_CHUNK_SIZE,
    MapAxis,
    build_axes,
    check_chunk_count,
    grid_shape,
    poses_of_chunk,
)
from rpmap.io.areas import (
    ChunkResult,
    MapFile,
    MapHeader,
    MapWriter,
    create_map,
    peek_work_file,
    read_map,
    resume_map,
)
from rpmap.jobs.cost import capacity_task_poses
from rpmap.jobs.runner import DEFAULT_N_JOBS, TASK_POSES, local_jobs, run_chunks
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import Robot
from rpmap.signs import admissible_mask, sign_matrix

log = logging.getLogger(__name__)

# Poses per vectorised block inside a task (kinematics and engine arrays stay cache-sized).
BLOCK_POSES = 4096
# A reachable pose is singular when σ_min/σ_max of J⁺ is below this (the engines are not run there).
DEFAULT_SINGULAR_THRESHOLD = 1e-3


class MapKinematics(Protocol):
    """What a map needs of the kinematics at P poses."""

    @property
    def reachable(self) -> np.ndarray:
        """(P,) bool."""
        ...

    @property
    def jacobian(self) -> np.ndarray:
        """(P, n, m) J⁺ = dΦ/dX; anything where unreachable."""
        ...

    @property
    def conditioning(self) -> np.ndarray:
        """(P,) σ_min/σ_max of J⁺ (0 where unreachable)."""
        ...


#: Kinematics of a map: ``evaluate(robot, poses (P, m)) -> MapKinematics``.
Evaluate = Callable[[Robot, np.ndarray], MapKinematics]


def numpy_kinematics(robot: Robot, poses: np.ndarray) -> MapKinematics:
    """J⁺, reachability and conditioning from the numpy reference code (no Hessians)."""

    return evaluate_kinematics(robot, poses, hessians=False)  # maps need J⁺ only


@dataclass(frozen=True)
class CompiledKinematics:
    """:class:`MapKinematics` of the compiled kernel."""

    reachable: np.ndarray
    jacobian: np.ndarray
    conditioning: np.ndarray


class CompiledEvaluate:
    """J⁺, reachability and conditioning from the compiled kernel (the maps' default);
    :func:`numpy_kinematics` is the numpy reference."""

    def __init__(self, robot: Robot) -> None:
        from rpmap.kinematics.compiled import CompiledRobot

        self.robot = CompiledRobot.of(robot)

    def __call__(self, robot: Robot, poses: np.ndarray) -> MapKinematics:
        from rpmap.kinematics.compiled import compiled_kinematics

        reachable, jacobian, conditioning = compiled_kinematics(self.robot, poses)
        return CompiledKinematics(reachable, jacobian, conditioning)


def fixed_signs_of(robot: Robot) -> np.ndarray:
    """(n,) int8: the robot's fixed drive signs (0 free); all free for robot-like objects
    without them."""
    return np.asarray(getattr(robot, "fixed_signs", np.zeros(int(robot.n))), dtype=np.int8)


def _test_block(
    robot: Robot,
    poses: np.ndarray,
    engine: FeasibilityEngine,
    bounds: DriveBounds,
    singular_threshold: float,
    evaluate: Evaluate,
    compiled: bool,
    capacity: CapacityOptions | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict | None]:
    """reachable, conditioning, singular (P,), packed good, undecided (P, ceil(S/8)), margins."""
    count = poses.shape[0]
    n = int(robot.n)
    S = 2**n
    kin = evaluate(robot, poses)
    reachable = np.asarray(kin.reachable, dtype=bool).reshape(count)
    conditioning = np.asarray(kin.conditioning, dtype=float).reshape(count)
    conditioning = np.where(reachable & np.isfinite(conditioning), conditioning, 0.0)
    singular = reachable & (conditioning < singular_threshold)
    tested = reachable & ~singular
    n_bytes = -(-S // 8)
    good_bits = np.zeros((count, n_bytes), dtype=np.uint8)
    undecided_bits = np.zeros((count, n_bytes), dtype=np.uint8)
    fixed = fixed_signs_of(robot)
    # fixed-sign drives: the engine may skip the sign vectors that disagree (the solver engines
    # solve only the admissible ones' tests); their bits are cleared below either way
    admissible = admissible_mask(fixed) if fixed.any() else None
    if tested.any():
        jacobians = np.asarray(kin.jacobian, dtype=float)[tested]
        good, undecided = engine.test_bits(
            jacobians, bounds, compiled=compiled, admissible=admissible
        )
        want = (int(tested.sum()), n_bytes)
        if good.shape != want or undecided.shape != want:
            raise SolverError(
                f"engine {engine.name!r} returned packed good {good.shape}, undecided "
                f"{undecided.shape}; expected {want}"
            )
        good_bits[tested] = good & ~undecided  # never both
        undecided_bits[tested] = undecided
    if admissible is not None:  # fixed-sign drives: only the admissible sign vectors are good
        allowed = np.packbits(admissible, bitorder="little")
        good_bits &= allowed
        undecided_bits &= allowed
    margins = None
    if capacity is not None:
        margins = capacity_for_chunk(
            robot, kin.jacobian, sign_matrix(n), capacity.load, capacity.weights,
            tested=tested, T_min=bounds.T_min, T_max=bounds.T_max,
        )
    return reachable, conditioning, singular, good_bits, undecided_bits, margins


def evaluate_chunks(
    robot: Robot,
    axes: Sequence[MapAxis],
    chunk_size: int,
    chunk_indices: Sequence[int],
    engine: FeasibilityEngine,
    bounds: DriveBounds,
    singular_threshold: float,
    evaluate: Evaluate | None = None,
    capacity: CapacityOptions | None = None,
    compiled: bool = True,
) -> list[ChunkResult]:
    """Compute several chunks of a map in one task (runs in a worker).

    The poses of consecutive chunks are evaluated together in blocks of ``BLOCK_POSES``; the
    results do not depend on how chunks are grouped into tasks or blocks.

    Parameters
    ----------
    robot
        The robot (``robot.n`` drives).
    axes
        Grid axes; a chunk's poses are :func:`rpmap.grid.poses_of_chunk`.
    engine
        Feasibility engine (:class:`rpmap.feasibility.FeasibilityEngine`).
    bounds
        Drive bounds.
    singular_threshold
        Reachable poses with conditioning σ_min/σ_max < this are singular and not tested.
    evaluate
        Kinematics override (tests); None: the compiled kernel, or the numpy code when not
        ``compiled``.
    capacity
        Also compute the capacity margins (:func:`rpmap.capacity.capacity_for_chunk`), or None.
    compiled
        Kinematics and engine from the compiled kernels (with ``evaluate`` None); False: the
        numpy reference code. Same results either way.

    Returns
    -------
    list of ChunkResult
        One per index of ``chunk_indices``, in that order; masked poses (unreachable or
        singular) have all good and undecided bits 0.

    Raises
    ------
    SolverError
        If the engine returns arrays of the wrong shape.
    """
    kernels = compiled and evaluate is None
    if evaluate is None:
        evaluate = CompiledEvaluate(robot) if compiled else numpy_kinematics
    indices = [int(k) for k in chunk_indices]
    results: list[ChunkResult] = []
    # runs of consecutive chunk indices share one pose array
    runs: list[list[int]] = []
    for k in indices:
        if runs and runs[-1][-1] == k - 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    for run in runs:
        parts = [poses_of_chunk(axes, chunk_size, k) for k in run]
        poses = np.concatenate(parts, axis=0)
        blocks = [
            _test_block(
                robot, poses[i : i + BLOCK_POSES], engine, bounds, singular_threshold, evaluate,
                kernels, capacity,
            )
            for i in range(0, poses.shape[0], BLOCK_POSES)
        ]
        reachable, conditioning, singular, good, undecided = (
            np.concatenate([b[j] for b in blocks], axis=0) for j in range(5)
        )
        margins = None
        if capacity is not None:
            per_block = [b[5] for b in blocks if b[5] is not None]  # every block has margins
            margins = {
                key: np.concatenate([b[key] for b in per_block], axis=0) for key in per_block[0]
            }
        start = 0
        for k, part in zip(run, parts, strict=True):
            stop = start + part.shape[0]
            results.append(
                ChunkResult(
                    index=k,
                    reachable=reachable[start:stop],
                    conditioning=conditioning[start:stop],
                    singular=singular[start:stop],
                    good=good[start:stop],
                    undecided=undecided[start:stop],
                    capacity=None
                    if margins is None
                    else {key: value[start:stop] for key, value in margins.items()},
                )
            )
            start = stop
    return results


def evaluate_chunk(
    robot: Robot,
    axes: Sequence[MapAxis],
    chunk_size: int,
    chunk_index: int,
    engine: FeasibilityEngine,
    bounds: DriveBounds,
    singular_threshold: float,
    evaluate: Evaluate | None = None,
    capacity: CapacityOptions | None = None,
) -> ChunkResult:
    """One chunk of a map: :func:`evaluate_chunks` of ``[chunk_index]``."""
    return evaluate_chunks(
        robot, axes, chunk_size, [chunk_index], engine, bounds, singular_threshold, evaluate,
        capacity,
    )[0]


@dataclass(frozen=True, eq=False)  # hashed by identity: joblib's dask backend hashes tasks
class AreaChunks:
    """The map's per-chunk function (a :class:`rpmap.jobs.runner.ChunkTask`): picklable, it
    carries everything :func:`evaluate_chunks` needs."""

    robot: Robot
    axes: tuple[MapAxis, ...]
    chunk_size: int
    engine: FeasibilityEngine
    bounds: DriveBounds
    singular_threshold: float
    evaluate: Evaluate | None
    capacity: CapacityOptions | None
    compiled: bool

    def __call__(self, chunk_indices: Sequence[int]) -> list[ChunkResult]:
        return evaluate_chunks(
            self.robot, self.axes, self.chunk_size, chunk_indices, self.engine, self.bounds,
            self.singular_threshold, self.evaluate, self.capacity, self.compiled,
        )

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernels once, before threads need them or
        workers are forked (nothing for the numpy code or a kinematics override)."""
        if not self.compiled or self.evaluate is not None:
            return
        from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics

        n, m = int(self.robot.n), int(self.robot.m)
        compiled_kinematics(CompiledRobot.of(self.robot), np.zeros((1, m)))
        J = np.eye(n, m)[None] + np.eye(n, m, -m)[None]  # full rank, finite
        self.engine.test_bits(J, self.bounds, compiled=True)


def _capacity_header(robot: Robot, capacity: CapacityOptions) -> dict[str, object]:
    """The /capacity/margin attributes as plain JSON values (stored and compared on --resume)."""
    attrs = capacity_attrs(tuple(robot.angular), capacity.load, capacity.weights)
    return json.loads(json.dumps(attrs, default=lambda o: np.asarray(o).tolist()))


def map_areas(
    robot: Robot,
    axes: Sequence[MapAxis] | None = None,
    engine: FeasibilityEngine | None = None,
    bounds: DriveBounds | None = None,
    *,
    out_path: str | os.PathLike[str] | None = None,
    chunk_size: int | None = None,
    n_jobs: int = DEFAULT_N_JOBS,
    singular_threshold: float = DEFAULT_SINGULAR_THRESHOLD,
    resume: bool = False,
    progress: bool = False,
    command: str = "",
    evaluate: Evaluate | None = None,
    capacity: CapacityOptions | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    compiled: bool = True,
) -> MapFile:
    """Compute the anti-backlash map of ``robot`` over a grid, in memory or into ``out_path``.

    Parameters
    ----------
    robot
        The robot (name, source, text, n, m are stored with the map).
    axes
        Grid axes (:func:`rpmap.grid.build_axes`), in the order of ``robot.coordinates``; None:
        the robot's workspace grid.
    engine
        Feasibility engine; None: the exact nullspace engine.
    bounds
        Drive bounds; None: the robot's ``T_min``, ``T_max``.
    out_path
        Final map file; the work file is ``out_path + ".partial"`` until the end. None: the map
        is computed in a temporary directory and returned in memory; nothing is left on disk.
    chunk_size
        Poses per chunk; None: :data:`rpmap.grid.DEFAULT_CHUNK_SIZE`, or the work file's when
        resuming.
    n_jobs
        Workers (see :func:`rpmap.jobs.runner.run_chunks`); results do not depend on it.
    singular_threshold
        Conditioning below which a reachable pose is singular (not tested).
    resume
        Continue the work file of an interrupted run (same robot text, grid, engine, solver,
        settings, bounds, threshold and chunk size, else :class:`rpmap.errors.ResultFileError`).
    progress
        Show a tqdm bar on stderr (only when stderr is a terminal).
    command
        Full command line, stored as an attribute.
    evaluate
        Kinematics override (tests); default the compiled kernel (the numpy code when not
        ``compiled``).
    capacity
        Also map the capacity margins of every sign vector into /capacity, or None.
    backend, scheduler
        ``"loky"`` (local worker processes) or ``"dask"`` (a Dask distributed cluster at
        ``scheduler``, None: a local one; needs ``pip install "rpmap[dask]"``). Same file.
    compiled
        Use the compiled kernels (numba) for the kinematics and the engine; False: the numpy
        reference code (same file, slower). With loky, maps whose work is all in those kernels
        (:meth:`~rpmap.feasibility.FeasibilityEngine.runs_in_threads`, no capacity) run their
        tasks in ``n_jobs`` threads instead of processes: no worker start-up, no pickling.

    Returns
    -------
    MapFile
        The finished map, read back from ``out_path`` (in memory without one).

    Raises
    ------
    RpmapError
        Unknown backend, a scheduler without the dask backend, dask not installed, or a
        scheduler that cannot be reached.
    """
    if out_path is None:
        if resume:
            raise ValueError("resume needs out_path, the map whose work file to continue")
        with tempfile.TemporaryDirectory(prefix="rpmap-") as tmp:
            done = map_areas(
                robot, axes, engine, bounds, out_path=Path(tmp) / "map.areas.h5",
                chunk_size=chunk_size, n_jobs=n_jobs, singular_threshold=singular_threshold,
                progress=progress, command=command, evaluate=evaluate, capacity=capacity,
                backend=backend, scheduler=scheduler, compiled=compiled,
            )  # fmt: skip
            return read_map(done.path, in_memory=True)
    if axes is None:
        axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    engine = NullspaceEngine() if engine is None else engine
    bounds = DriveBounds(robot.T_min, robot.T_max) if bounds is None else bounds
    out_path = Path(out_path)
    if chunk_size is None:
        stored = peek_work_file(out_path) if resume else None
        chunk_size = stored.chunk_size if stored is not None else DEFAULT_CHUNK_SIZE
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    shape = grid_shape(axes)
    check_chunk_count(math.prod(shape), int(chunk_size))
    if len(shape) != int(robot.m):
        raise ValueError(f"{len(shape)} grid axes for a robot with m = {robot.m}")
    header = MapHeader(
        robot_name=str(robot.name),
        robot_path=str(robot.source),
        robot_yaml=str(robot.text),
        engine=engine.name,
        solver=engine.solver,
        tolerances=engine.settings(),
        T_min=np.asarray(bounds.T_min, dtype=float),
        T_max=np.asarray(bounds.T_max, dtype=float),
        max_force_ratio=float(engine.max_force_ratio),
        singular_threshold=float(singular_threshold),
        n=int(robot.n),
        m=int(robot.m),
        chunk_size=int(chunk_size),
        axes=tuple(axes),
        command=command,
        capacity=None if capacity is None else _capacity_header(robot, capacity),
        kernels="custom" if evaluate is not None else "compiled" if compiled else "numpy",
        fixed_signs=fixed_signs_of(robot),
    )
    task = AreaChunks(
        robot, tuple(axes), int(chunk_size), engine, bounds, float(singular_threshold), evaluate,
        capacity, compiled,
    )

    def open_writer() -> MapWriter:
        return resume_map(out_path, header) if resume else create_map(out_path, header)

    def finish(writer: MapWriter) -> None:
        # areas are labelled in threads of this process (compiled kernels, no pickling)
        writer.finalize(n_threads=local_jobs(n_jobs))

    threads = (
        compiled
        and evaluate is None
        and capacity is None
        and engine.runs_in_threads(int(robot.n), int(robot.m))
    )
    log.info(
        "map %s: engine %s, %d chunks of %d poses, %s, %s%s",
        header.robot_name, header.engine, header.n_chunks, int(chunk_size),
        "compiled kernels" if compiled else "numpy", "threads" if threads else "processes",
        ", resuming " + str(out_path) if resume else "",
    )
    run_chunks(
        task,
        open_writer,
        n_chunks=header.n_chunks,
        chunk_size=int(chunk_size),
        n_jobs=n_jobs,
        backend=backend,
        scheduler=scheduler,
        threads=threads,
        task_poses=TASK_POSES if capacity is None else capacity_task_poses(robot.n, robot.m),
        warm_up=task.warm_up,
        progress=f"{header.robot_name} ({header.engine})" if progress else None,
        finish=finish,
    )
    log.info("wrote %s", out_path)
    return read_map(out_path)
