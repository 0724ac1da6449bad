"""Chunked, parallel computation of anti-backlash maps: the only joblib user.

The grid is cut into chunks of ``chunk_size`` consecutive poses (C order). A worker evaluates the
kinematics of its chunk, masks unreachable and singular poses, runs the feasibility engine on the
rest and returns the bit-packed results. Chunks run through ``joblib.Parallel(return_as=
"generator")``, which yields them **in submission order**, so the parent writes them in order and
the file is the same for any ``n_jobs`` and any backend. Every chunk is flushed to the work file
as it arrives; an interrupted run is continued with ``resume=True``.

A task (one call in a worker) covers several consecutive chunks, about ``TASK_POSES`` poses, so
the per-task costs (pickling the robot and engine, joblib dispatch) stay small next to the work;
inside a task poses are evaluated in blocks of ``BLOCK_POSES`` (cache-sized arrays).

Backends: ``"loky"`` (joblib's default, worker processes on this machine) or ``"dask"``: the same
tasks on a Dask distributed cluster through joblib's Dask backend (``pip install
"rpmap[dask]"``), given the scheduler address (``tcp://host:8786``). Results come back in
submission order for both, so the file is identical.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rpmap.errors import RpmapError, SolverError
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
# Poses per task (a task computes consecutive chunks; results are still written chunk by chunk).
TASK_POSES = 32768
# Poses per vectorised block inside a task (kinematics and engine arrays stay cache-sized).
BLOCK_POSES = 4096
# Execution backends of map_areas.
BACKENDS = ("loky", "dask")
# A reachable pose is singular when σ_min/σ_max of J⁺ is below this (the engines are not run there).
DEFAULT_SINGULAR_THRESHOLD = 1e-3


def _default_evaluate(robot: Any, poses: np.ndarray) -> Any:
    from rpmap.kinematics import evaluate_kinematics

    return evaluate_kinematics(robot, poses, hessians=False)  # maps need J⁺ only


class CompiledEvaluate:
    """J⁺, reachability and conditioning from the compiled kernel (the maps' default);
    :func:`_default_evaluate` is the numpy reference. Its results also tell
    :func:`_test_block` to use the engine's compiled ``test_packed``."""

    def __init__(self, robot: Any) -> None:
        from rpmap.kinematics.compiled import CompiledRobot

        self.robot = CompiledRobot.of(robot)

    def __call__(self, robot: Any, poses: np.ndarray) -> Any:
        from types import SimpleNamespace

        from rpmap.kinematics.compiled import compiled_kinematics

        reachable, jacobian, conditioning = compiled_kinematics(self.robot, poses)
        return SimpleNamespace(reachable=reachable, jacobian=jacobian, conditioning=conditioning)


def _use_threads(robot: Any, engine: Any, evaluate: Any, capacity: Any) -> bool:
    """Whether a task's work is (almost) all in compiled nogil kernels, so threads beat processes."""
    uses_kernel = getattr(engine, "uses_kernel", None)
    return (
        evaluate is None
        and capacity is None
        and uses_kernel is not None
        and uses_kernel(int(robot.n), int(robot.m))
    )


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
        :func:`rpmap.kinematics.evaluate_kinematics` without Hessians.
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
    return evaluate_chunks(
        robot, axes, chunk_size, [chunk_index], engine, bounds, singular_threshold, evaluate,
        capacity,
    )[0]


def _test_block(
    robot: Any,
    poses: np.ndarray,
    engine: Any,
    bounds: Any,
    singular_threshold: float,
    evaluate: Callable[[Any, np.ndarray], Any],
    capacity: dict[str, Any] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict | None]:
    """reachable, conditioning, singular (P,), packed good, undecided (P, ceil(S/8)), margins."""
    count = poses.shape[0]
    n = int(robot.n)
    S = 2**n
    kin = evaluate(robot, poses)
    packed = getattr(engine, "test_packed", None) if isinstance(evaluate, CompiledEvaluate) else None
    reachable = np.asarray(kin.reachable, dtype=bool).reshape(count)
    conditioning = np.asarray(kin.conditioning, dtype=float).reshape(count)
    conditioning = np.where(reachable & np.isfinite(conditioning), conditioning, 0.0)
    singular = reachable & (conditioning < singular_threshold)
    tested = reachable & ~singular
    n_bytes = -(-S // 8)
    good_bits = np.zeros((count, n_bytes), dtype=np.uint8)
    undecided_bits = np.zeros((count, n_bytes), dtype=np.uint8)
    if tested.any():
        jacobians = np.asarray(kin.jacobian, dtype=float)[tested]
        want = (int(tested.sum()), S)
        canonical = getattr(engine, "test_canonical", None)
        if packed is not None:  # the compiled kernels: bit-packed good table, exact
            bits = packed(jacobians, bounds)
            if bits.shape != (want[0], n_bytes):
                raise SolverError(
                    f"engine {getattr(engine, 'name', engine)!r} returned packed bits "
                    f"{bits.shape}; expected {(want[0], n_bytes)}"
                )
            good_bits[tested] = bits
        elif canonical is not None:  # exact engines: the half table, no undecided entries
            half, _ = canonical(jacobians, bounds)
            if half.shape != (want[0], S // 2):
                raise SolverError(
                    f"engine {getattr(engine, 'name', engine)!r} returned a half table "
                    f"{half.shape}; expected {(want[0], S // 2)}"
                )
            g = np.concatenate([half, half[:, ::-1]], axis=1)
            good_bits[tested] = np.packbits(g, axis=-1, bitorder="little")
        else:
            result = engine.test(jacobians, bounds)
            g = np.asarray(result.good, dtype=bool)
            u = np.asarray(result.undecided, dtype=bool)
            if g.shape != want or u.shape != want:
                raise SolverError(
                    f"engine {getattr(engine, 'name', engine)!r} returned good {g.shape}, "
                    f"undecided {u.shape}; expected {want}"
                )
            good_bits[tested] = np.packbits(g & ~u, axis=-1, bitorder="little")  # never both
            undecided_bits[tested] = np.packbits(u, axis=-1, bitorder="little")
    margins = None
    if capacity is not None:
        from rpmap.capacity import capacity_for_chunk
        from rpmap.signs import sign_matrix

        margins = capacity_for_chunk(
            robot, kin.jacobian, sign_matrix(n), capacity["load"], capacity["weights"],
            tested=tested, T_min=bounds.T_min, T_max=bounds.T_max,
        )
    return reachable, conditioning, singular, good_bits, undecided_bits, margins


def evaluate_chunks(
    robot: Any,
    axes: Sequence[MapAxis],
    chunk_size: int,
    chunk_indices: Sequence[int],
    engine: Any,
    bounds: Any,
    singular_threshold: float,
    evaluate: Callable[[Any, np.ndarray], Any] | None = None,
    capacity: dict[str, Any] | None = None,
    compiled: bool = True,
) -> list[ChunkResult]:
    """Compute several chunks of a map in one task (see :func:`evaluate_chunk` for the rest).

    The poses of consecutive chunks are evaluated together in blocks of ``BLOCK_POSES``; the
    results do not depend on how chunks are grouped into tasks or blocks.

    compiled
        Kinematics and (for engines with ``test_packed``) the engine from the compiled kernels;
        False: the numpy reference code. Same results either way. Ignored when ``evaluate`` is
        given.

    Returns
    -------
    list of ChunkResult
        One per index of ``chunk_indices``, in that order.
    """
    if evaluate is None:
        evaluate = CompiledEvaluate(robot) if compiled else _default_evaluate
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
                capacity,
            )
            for i in range(0, poses.shape[0], BLOCK_POSES)
        ]
        reachable, conditioning, singular, good, undecided = (
            np.concatenate([b[j] for b in blocks], axis=0) for j in range(5)
        )
        margins = None
        if capacity is not None:
            margins = {
                key: np.concatenate([b[5][key] for b in blocks], axis=0) for key in blocks[0][5]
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


def _task_groups(pending: Sequence[int], chunk_size: int, n_jobs: int) -> list[list[int]]:
    """Consecutive pending chunks grouped into tasks of about ``TASK_POSES`` poses.

    With few chunks, tasks are made smaller so every worker gets some (at least 2 per worker
    when there are enough chunks). With ``n_jobs == 1`` (in process, nothing to amortise) every
    task is one chunk, so an interrupted run keeps every chunk finished before the interrupt.
    """
    if n_jobs == 1:
        return [[int(k)] for k in pending]
    per_task = max(1, TASK_POSES // max(1, chunk_size))
    balanced = max(1, len(pending) // max(1, 2 * n_jobs))
    per_task = min(per_task, balanced)
    return [list(pending[i : i + per_task]) for i in range(0, len(pending), per_task)]


def _dask_client(scheduler: str | None):
    """A dask.distributed Client for ``scheduler`` (None: a new local cluster)."""
    try:
        from dask.distributed import Client
    except ImportError as e:
        raise RpmapError(
            'the dask backend needs dask.distributed: pip install "rpmap[dask]" '
            '(or pip install "dask[distributed]")'
        ) from e
    try:
        return Client(scheduler) if scheduler else Client(processes=True)
    except (OSError, TimeoutError, ValueError) as e:
        raise RpmapError(f"cannot connect to the Dask scheduler {scheduler!r}: {e}") from e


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
    backend: str = "loky",
    scheduler: str | None = None,
    compiled: bool = True,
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
        Worker processes (joblib, backend "loky"); results do not depend on it. With the dask
        backend, values > 1 limit the tasks run at once; 1 or -1 use every worker thread of
        the cluster.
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
    backend
        ``"loky"`` (local worker processes) or ``"dask"`` (a Dask distributed cluster, through
        joblib's Dask backend; needs ``pip install "rpmap[dask]"``). Same file either way.
    scheduler
        Dask scheduler address (``tcp://host:8786``) for the dask backend; None starts a local
        cluster. Must be None for loky.
    compiled
        Use the compiled kernels (numba) for the kinematics and the nullspace engine's fast
        method; False: the numpy reference code (same file, slower). With the loky backend, maps
        whose work is all in those kernels (nullspace engine, r <= 2, no capacity) run their
        tasks in ``n_jobs`` threads instead of processes: no worker start-up, no pickling.

    Returns
    -------
    MapFile
        The finished map, read back from ``out_path``.

    Raises
    ------
    RpmapError
        Unknown backend, a scheduler without the dask backend, dask not installed, or a
        scheduler that cannot be reached.
    """
    from joblib import delayed

    if backend not in BACKENDS:
        raise RpmapError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if scheduler is not None and backend != "dask":
        raise RpmapError("a scheduler address needs the dask backend (--backend dask)")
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
    client = _dask_client(scheduler) if backend == "dask" else None
    try:
        writer = resume_map(out_path, header) if resume else create_map(out_path, header)
    except BaseException:
        if client is not None:
            client.close()
        raise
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
                workers = _worker_count(n_jobs, backend, client)
                groups = _task_groups(pending, chunk_size, workers)
                tasks = (
                    delayed(evaluate_chunks)(
                        robot, axes, chunk_size, group, engine, bounds, singular_threshold,
                        evaluate, capacity, compiled,
                    )
                    for group in groups
                )
                local = backend
                if backend == "loky" and compiled and _use_threads(robot, engine, evaluate, capacity):
                    local = "threading"
                    _warm_up_kernels(robot, engine, bounds)
                for chunks in _run_tasks(tasks, n_jobs, local, client):
                    writer.write_chunks(chunks)
                    if bar is not None:
                        bar.update(len(chunks))
        finally:
            if bar is not None:
                bar.close()
        # areas are labelled in threads of this process (compiled kernels, no pickling)
        writer.finalize(n_threads=n_jobs if n_jobs > 0 else (os.cpu_count() or 1))
    finally:
        writer.close()
        if client is not None:
            client.close()
    return read_map(out_path)


def _worker_count(n_jobs: int, backend: str, client: Any) -> int:
    """How many tasks run at once: ``n_jobs``, or the cluster's threads (dask, n_jobs < 2)."""
    if backend == "dask":
        threads = sum(client.nthreads().values()) if client is not None else 0
        return n_jobs if n_jobs > 1 else max(2, threads)
    return n_jobs if n_jobs > 0 else max(1, os.cpu_count() or 1)


def _run_tasks(tasks: Any, n_jobs: int, backend: str, client: Any) -> Any:
    """Run joblib tasks, yielding their results in submission order."""
    from joblib import Parallel, parallel_config

    if backend == "dask":
        with parallel_config(backend="dask", n_jobs=n_jobs if n_jobs > 1 else -1):
            yield from Parallel(return_as="generator", pre_dispatch="2*n_jobs")(tasks)
        return
    if n_jobs == 1:  # in process: no pickling, no worker start-up
        yield from Parallel(n_jobs=1, return_as="generator")(tasks)
        return
    yield from Parallel(
        n_jobs=n_jobs, return_as="generator", pre_dispatch="2*n_jobs",
        backend="threading" if backend == "threading" else None,
    )(tasks)


def _warm_up_kernels(robot: Any, engine: Any, bounds: Any) -> None:
    """Compile (or load from numba's cache) the kernels once, before the threads need them."""
    from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics

    n, m = int(robot.n), int(robot.m)
    compiled_kinematics(CompiledRobot.of(robot), np.zeros((1, m)))
    J = np.eye(n, m)[None] + np.eye(n, m, -m)[None]  # full rank, finite
    engine.test_packed(J, bounds)
