"""Chunked, parallel computation of anti-backlash maps: the only joblib user.

The grid is cut into chunks of ``chunk_size`` consecutive poses (C order). A worker evaluates the
kinematics of its chunk, masks unreachable and singular poses, runs the feasibility engine on the
rest and returns the bit-packed results. Chunks run through ``joblib.Parallel(return_as=
"generator")``, which yields them **in submission order**, so the parent writes them in order and
the file is the same for any ``n_jobs``. Every chunk is flushed to the work file as it arrives;
an interrupted run is continued with ``resume=True``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rpmap.errors import SolverError
from rpmap.grid import DEFAULT_CHUNK_SIZE, MapAxis, grid_shape, poses_of_chunk
from rpmap.storage import (
    ChunkResult,
    MapFile,
    MapHeader,
    create_map,
    peek_work_file,
    read_map,
    resume_map,
)

# Default number of worker processes.
DEFAULT_N_JOBS = 2
# A reachable pose is singular when σ_min/σ_max of J⁺ is below this (the engines are not run there).
DEFAULT_SINGULAR_THRESHOLD = 1e-3


def _default_evaluate(robot: Any, poses: np.ndarray) -> Any:
    from rpmap.kinematics import evaluate_kinematics

    return evaluate_kinematics(robot, poses)


def _max_force_ratio(engine: Any) -> float:
    ratio = getattr(engine, "max_force_ratio", None)
    if ratio is None:
        from rpmap.feasibility import MAX_FORCE_RATIO

        ratio = MAX_FORCE_RATIO
    return float(ratio)


# Engine attributes that change answers and are stored with the map (see engine_tolerances).
_ENGINE_SETTINGS = (
    "options",
    "settings",
    "fallback",
    "fallback_settings",
    "retry_method",
    "retry_options",
)


def engine_solver(engine: Any) -> str:
    """Name of the solver an engine uses ("" for none): its ``solver`` or ``method`` attribute."""
    for attr in ("solver", "method"):
        value = getattr(engine, attr, None)
        if isinstance(value, str) and value:
            return value
    return ""


def engine_tolerances(engine: Any) -> dict[str, Any]:
    """Tolerances and settings that define an engine's answers, stored with the map (JSON).

    The engine's own ``tolerances`` mapping if it has one; else the float-valued upper-case
    constants of its module (the named tolerances of rpmap's engines) plus its solver settings
    (attributes ``options``, ``settings``, ``fallback``, ``retry_method``, ... when present).
    """
    import sys

    own = getattr(engine, "tolerances", None)
    if isinstance(own, dict):
        return {str(k): v for k, v in own.items()}
    out: dict[str, Any] = {}
    module = sys.modules.get(type(engine).__module__)
    for name, value in sorted(vars(module).items()) if module is not None else ():
        if name.isupper() and isinstance(value, float):
            out[name] = value
    for attr in _ENGINE_SETTINGS:
        value = getattr(engine, attr, None)
        if isinstance(value, dict) and value:
            out[attr] = {str(k): v for k, v in sorted(value.items())}
        elif isinstance(value, str | int | float) and not isinstance(value, bool):
            out[attr] = value
    return out


def evaluate_chunk(
    robot: Any,
    axes: Sequence[MapAxis],
    chunk_size: int,
    chunk_index: int,
    engine: Any,
    bounds: Any,
    singular_threshold: float,
    evaluate: Callable[[Any, np.ndarray], Any] | None = None,
    capacity: dict[str, Any] | None = None,
) -> ChunkResult:
    """Compute one chunk of a map (runs in a worker process).

    Parameters
    ----------
    robot
        The robot (``robot.n`` drives).
    axes
        Grid axes; the chunk's poses are :func:`rpmap.grid.poses_of_chunk`.
    engine
        Feasibility engine: ``engine.test(jacobians (P, n, m), bounds)`` returning ``good`` and
        ``undecided`` (P, 2**n) bool.
    bounds
        :class:`rpmap.feasibility.DriveBounds`.
    singular_threshold
        Reachable poses with conditioning σ_min/σ_max < this are singular and not tested.
    evaluate
        Kinematics, ``evaluate(robot, poses (P, m)) -> result`` with ``reachable`` (P,),
        ``jacobian`` (P, n, m), ``conditioning`` (P,); default
        :func:`rpmap.kinematics.evaluate_kinematics`.
    capacity
        ``{"load": LoadSet | None, "weights": (m,) | None}`` to compute capacity margins too
        (:func:`rpmap.capacity.capacity_for_chunk`), or None.

    Returns
    -------
    ChunkResult
        Masked poses (unreachable or singular) have all good and undecided bits 0.

    Raises
    ------
    SolverError
        If the engine returns arrays of the wrong shape.
    """
    evaluate = evaluate or _default_evaluate
    poses = poses_of_chunk(axes, chunk_size, chunk_index)
    count = poses.shape[0]
    n = int(robot.n)
    S = 2**n
    kin = evaluate(robot, poses)
    reachable = np.asarray(kin.reachable, dtype=bool).reshape(count)
    conditioning = np.asarray(kin.conditioning, dtype=float).reshape(count)
    conditioning = np.where(reachable & np.isfinite(conditioning), conditioning, 0.0)
    singular = reachable & (conditioning < singular_threshold)
    tested = reachable & ~singular
    good = np.zeros((count, S), dtype=bool)
    undecided = np.zeros((count, S), dtype=bool)
    if tested.any():
        jacobians = np.asarray(kin.jacobian, dtype=float)[tested]
        result = engine.test(jacobians, bounds)
        g = np.asarray(result.good, dtype=bool)
        u = np.asarray(result.undecided, dtype=bool)
        want = (int(tested.sum()), S)
        if g.shape != want or u.shape != want:
            raise SolverError(
                f"engine {getattr(engine, 'name', engine)!r} returned good {g.shape}, "
                f"undecided {u.shape}; expected {want}"
            )
        good[tested] = g & ~u  # an undecided test is never "good"
        undecided[tested] = u
    margins = None
    if capacity is not None:
        from rpmap.capacity import capacity_for_chunk
        from rpmap.signs import sign_matrix

        margins = capacity_for_chunk(
            robot, kin.jacobian, sign_matrix(n), capacity["load"], capacity["weights"],
            tested=tested, T_min=bounds.T_min, T_max=bounds.T_max,
        )
    return ChunkResult(
        index=int(chunk_index),
        reachable=reachable,
        conditioning=conditioning,
        singular=singular,
        good=np.packbits(good, axis=-1, bitorder="little"),
        undecided=np.packbits(undecided, axis=-1, bitorder="little"),
        capacity=margins,
    )


def _capacity_header(robot: Any, capacity: dict[str, Any]) -> dict[str, Any]:
    """The /capacity/margin attributes as plain JSON values (stored and compared on --resume)."""
    import json

    from rpmap.capacity import capacity_attrs

    attrs = capacity_attrs(tuple(robot.angular), capacity["load"], capacity["weights"])
    return json.loads(json.dumps(attrs, default=lambda o: np.asarray(o).tolist()))


def map_areas(
    robot: Any,
    axes: Sequence[MapAxis],
    engine: Any,
    bounds: Any,
    chunk_size: int | None = None,
    n_jobs: int = DEFAULT_N_JOBS,
    singular_threshold: float = DEFAULT_SINGULAR_THRESHOLD,
    out_path: str | os.PathLike = "map.areas.h5",
    resume: bool = False,
    progress: bool = False,
    command: str = "",
    evaluate: Callable[[Any, np.ndarray], Any] | None = None,
    capacity: dict[str, Any] | None = None,
) -> MapFile:
    """Compute the anti-backlash map of ``robot`` over a grid and write it to ``out_path``.

    Parameters
    ----------
    robot
        :class:`rpmap.robot.Robot` (name, source, text, n, m are stored with the map).
    axes
        Grid axes (:func:`rpmap.grid.build_axes`), in the order of ``robot.coordinates``.
    engine
        Feasibility engine (``name``, ``test``; optional ``solver`` and ``tolerances``).
    bounds
        :class:`rpmap.feasibility.DriveBounds`.
    chunk_size
        Poses per chunk; None: :data:`rpmap.grid.DEFAULT_CHUNK_SIZE`, or the work file's when
        resuming.
    n_jobs
        Worker processes (joblib); results do not depend on it.
    singular_threshold
        Conditioning below which a reachable pose is singular (not tested).
    out_path
        Final map file; the work file is ``out_path + ".partial"`` until the end.
    resume
        Continue the work file of an interrupted run (same robot text, grid, engine, solver,
        tolerances, bounds, threshold and chunk size, else :class:`rpmap.errors.ResultFileError`).
    progress
        Show a tqdm bar on stderr (only when stderr is a terminal).
    command
        Full command line, stored as an attribute.
    evaluate
        Kinematics override (tests); default :func:`rpmap.kinematics.evaluate_kinematics`.
    capacity
        ``{"load": LoadSet | None, "weights": (m,) | None}``: also map the capacity margins of
        every sign vector into /capacity (issue 8), or None.

    Returns
    -------
    MapFile
        The finished map, read back from ``out_path``.
    """
    from joblib import Parallel, delayed

    out_path = Path(out_path)
    if chunk_size is None:
        stored = peek_work_file(out_path) if resume else None
        chunk_size = stored.chunk_size if stored is not None else DEFAULT_CHUNK_SIZE
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    shape = grid_shape(axes)
    if len(shape) != int(robot.m):
        raise ValueError(f"{len(shape)} grid axes for a robot with m = {robot.m}")
    header = MapHeader(
        robot_name=str(robot.name),
        robot_path=str(getattr(robot, "source", "")),
        robot_yaml=str(getattr(robot, "text", "")),
        engine=str(getattr(engine, "name", type(engine).__name__)),
        solver=engine_solver(engine),
        tolerances=engine_tolerances(engine),
        T_min=np.asarray(bounds.T_min, dtype=float),
        T_max=np.asarray(bounds.T_max, dtype=float),
        max_force_ratio=_max_force_ratio(engine),
        singular_threshold=float(singular_threshold),
        n=int(robot.n),
        m=int(robot.m),
        chunk_size=int(chunk_size),
        axes=tuple(axes),
        command=command,
        capacity=None if capacity is None else _capacity_header(robot, capacity),
    )
    writer = resume_map(out_path, header) if resume else create_map(out_path, header)
    try:
        pending = writer.pending_chunks
        bar = None
        if progress:
            import sys

            from tqdm import tqdm

            bar = tqdm(
                total=header.n_chunks,
                initial=header.n_chunks - len(pending),
                unit="chunk",
                file=sys.stderr,
                disable=not sys.stderr.isatty(),
                desc=f"{header.robot_name} ({header.engine})",
            )
        try:
            if pending:
                tasks = (
                    delayed(evaluate_chunk)(
                        robot, axes, chunk_size, k, engine, bounds, singular_threshold, evaluate,
                        capacity,
                    )
                    for k in pending
                )
                runner = Parallel(n_jobs=n_jobs, return_as="generator", pre_dispatch="2*n_jobs")
                for chunk in runner(tasks):
                    writer.write_chunk(chunk)
                    if bar is not None:
                        bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        writer.finalize()
    finally:
        writer.close()
    return read_map(out_path)
