"""The capacity map job: :func:`map_capacity` runs :class:`CapacityChunks` through the chunk
runner into a capacity file (layout in :mod:`rpmap.io.capacity`)."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rpmap._malloc import keep_freed_memory
from rpmap.capacity import (
    LoadSet,
    capacity_attrs,
    capacity_for_chunk,
    check_load,
    check_weights,
    effective_upper_bounds,
)
from rpmap.feasibility import MAX_FORCE_RATIO
from rpmap.grid import (
    DEFAULT_CHUNK_SIZE,
    MapAxis,
    build_axes,
    check_chunk_count,
    count_chunks,
    grid_shape,
    poses_of_chunk,
)
from rpmap.io.capacity import (
    CapacityChunk,
    CapacityFile,
    CapacityWriter,
    create_capacity_work,
    read_capacity,
    resume_capacity_work,
)
from rpmap.io.workfile import stored_chunk_size
from rpmap.jobs.areas import DEFAULT_SINGULAR_THRESHOLD
from rpmap.jobs.cost import capacity_task_poses
from rpmap.jobs.runner import DEFAULT_N_JOBS, local_jobs, run_chunks
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import Robot
from rpmap.signs import sign_matrix, sign_string


@dataclass(frozen=True, eq=False)  # hashed by identity: joblib's dask backend hashes tasks
class CapacityChunks:
    """The capacity map's per-chunk function (a :class:`rpmap.jobs.runner.ChunkTask`).

    Attributes
    ----------
    signs
        Shape (S, n) int8: the sign matrix.
    load, weights
        As :func:`rpmap.capacity.capacity_margin` (weights (m,)).
    T_min, T_max
        Shape (n,): drive bounds (T_max may be inf).
    """

    robot: Robot
    axes: tuple[MapAxis, ...]
    chunk_size: int
    signs: np.ndarray
    load: LoadSet
    weights: np.ndarray
    T_min: np.ndarray
    T_max: np.ndarray
    singular_threshold: float

    def __call__(self, chunk_indices: Sequence[int]) -> list[CapacityChunk]:
        keep_freed_memory()  # the chunks' temporaries, reused without page faults (rpmap._malloc)
        out = []
        for k in chunk_indices:
            poses = poses_of_chunk(self.axes, self.chunk_size, int(k))
            kin = evaluate_kinematics(self.robot, poses, hessians=False)
            reachable = np.asarray(kin.reachable, dtype=bool)
            conditioning = np.where(reachable, np.nan_to_num(kin.conditioning), 0.0)
            singular = reachable & (conditioning < self.singular_threshold)
            capacity = capacity_for_chunk(
                self.robot, kin.jacobian, self.signs, self.load, self.weights,
                tested=reachable & ~singular, T_min=self.T_min, T_max=self.T_max,
            )
            out.append(CapacityChunk(int(k), reachable, singular, conditioning, capacity))
        return out


def map_capacity(
    robot: Robot,
    axes: Sequence[MapAxis] | None = None,
    out_path: str | os.PathLike[str] | None = None,
    load: LoadSet | npt.ArrayLike | None = None,
    weights: npt.ArrayLike | None = None,
    T_min: npt.ArrayLike | None = None,
    T_max: npt.ArrayLike | None = None,
    singular_threshold: float = DEFAULT_SINGULAR_THRESHOLD,
    chunk_size: int | None = None,
    command: str = "",
    progress: bool = False,
    *,
    n_jobs: int = DEFAULT_N_JOBS,
    resume: bool = False,
    backend: str = "loky",
    scheduler: str | None = None,
) -> CapacityFile:
    """Capacity margins of every sign vector over a grid, written to a capacity file.

    Chunks run in parallel through :func:`rpmap.jobs.runner.run_chunks` (the same file for any
    ``n_jobs``); memory is bounded by the chunks in flight. Unreachable and singular poses
    (conditioning σ_min/σ_max of J⁺ below ``singular_threshold``, as in the areas maps) are not
    evaluated.

    Parameters
    ----------
    robot
        The robot.
    axes
        Grid axes (:func:`rpmap.grid.build_axes`); None: the robot's workspace grid.
    out_path
        The capacity file (layout in :mod:`rpmap.io.capacity`); ``out_path + ".partial"``
        until it is complete. None: computed in a temporary directory and returned in memory;
        nothing is left on disk.
    load, weights
        As :func:`rpmap.capacity.capacity_margin`.
    T_min, T_max
        Drive bounds (n,) overriding the robot's.
    chunk_size
        Poses per chunk; None: :data:`rpmap.grid.DEFAULT_CHUNK_SIZE`, or the work file's when
        resuming.
    n_jobs, backend, scheduler
        Workers and where they run, as for :func:`rpmap.jobs.map_areas`.
    resume
        Continue the work file of an interrupted run (same robot text, grid, load, weights,
        bounds, threshold and chunk size, else :class:`rpmap.errors.ResultFileError`).

    Returns
    -------
    rpmap.io.capacity.CapacityFile
        The file read back (in memory without ``out_path``).
    """
    if out_path is None:
        if resume:
            raise ValueError("resume needs out_path, the file whose work file to continue")
        with tempfile.TemporaryDirectory(prefix="rpmap-") as tmp:
            done = map_capacity(
                robot, axes, Path(tmp) / "map.capacity.h5", load, weights, T_min, T_max,
                singular_threshold, chunk_size, command, progress, n_jobs=n_jobs,
                backend=backend, scheduler=scheduler,
            )  # fmt: skip
            return read_capacity(done.path, in_memory=True)
    if axes is None:
        axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    out_path = Path(out_path)
    n, m = int(robot.n), int(robot.m)
    T_min = np.asarray(robot.T_min if T_min is None else T_min, dtype=float)
    T_max = np.asarray(robot.T_max if T_max is None else T_max, dtype=float)
    T_max = np.broadcast_to(T_max, T_min.shape).copy()
    w = check_weights(weights, m)
    if load is not None and not isinstance(load, LoadSet):
        load = LoadSet(F=np.asarray(load, dtype=float))
    F, ball, box = check_load(load, 1, m)
    load = LoadSet(F=F[0], ball=ball, box=box)
    if chunk_size is None:
        stored = stored_chunk_size(out_path, "capacity") if resume else None
        chunk_size = stored if stored is not None else DEFAULT_CHUNK_SIZE
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    check_chunk_count(math.prod(grid_shape(axes)), int(chunk_size))
    signs = sign_matrix(n)
    root_attrs = {
        "command": command,
        "robot_name": str(robot.name),
        "robot_path": str(robot.source),
        "robot_yaml": str(robot.text),
        "n": n,
        "m": m,
        "n_signs": 2**n,
        "T_min": T_min,
        "T_max": T_max,
        "T_max_eff": effective_upper_bounds(T_min, T_max),
        "max_force_ratio": float(MAX_FORCE_RATIO),
        "singular_threshold": float(singular_threshold),
        "chunk_size": int(chunk_size),
        "fixed_signs": np.asarray(getattr(robot, "fixed_signs", np.zeros(n)), dtype=np.int8),
    }
    margin_attrs = capacity_attrs(tuple(robot.angular), load, w)
    task = CapacityChunks(
        robot, tuple(axes), int(chunk_size), signs, load, w, T_min, T_max,
        float(singular_threshold),
    )

    def open_writer() -> CapacityWriter:
        strings = [sign_string(k, n) for k in range(2**n)]
        start = resume_capacity_work if resume else create_capacity_work
        return start(out_path, root_attrs, axes, signs, strings, margin_attrs)

    run_chunks(
        task,
        open_writer,
        n_chunks=count_chunks(math.prod(grid_shape(axes)), int(chunk_size)),
        chunk_size=int(chunk_size),
        n_jobs=n_jobs,
        backend=backend,
        scheduler=scheduler,
        task_poses=capacity_task_poses(n, m),
        progress=f"{robot.name} capacity" if progress else None,
        finish=lambda writer: writer.finalize(
            n_threads=local_jobs(n_jobs)
        ),
    )
    return read_capacity(out_path)
