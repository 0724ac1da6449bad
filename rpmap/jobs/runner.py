"""The one chunk runner: every map-like job (areas, capacity, stiffness studies) runs through
:func:`run_chunks`.

A job is a grid cut into chunks of consecutive poses (C order) and two things:

- a **task** (:class:`ChunkTask`): a picklable callable computing a list of consecutive chunk
  indices into one result per chunk (it runs in a worker);
- a **writer** (:class:`ChunkWriter`): the work file, which knows the chunks still pending and
  stores results as they arrive (in the parent).

Chunks run through ``joblib.Parallel(return_as="generator")`` (or the forked pool below), which
yields them **in submission order**, so the parent writes them in order and the file is the same
for any ``n_jobs`` and any backend. Every result is appended to the work file as it arrives (one
checksummed record per chunk, :mod:`rpmap.io.workfile`); an interrupted or failed run is continued
from the writer's pending chunks (``--resume``). At most ``2 * n_jobs`` tasks are in flight
(joblib's ``pre_dispatch``), so memory is bounded by the tasks, not by the grid.

A task call covers several consecutive chunks, about ``TASK_POSES`` poses, so the per-task costs
(pickling the robot and engine, joblib dispatch) stay small next to the work.

Backends: ``"loky"`` (worker processes on this machine), ``"threading"`` (for tasks whose work
is all in nogil compiled kernels: no worker start-up, no pickling) or ``"dask"``: the same tasks
on a Dask distributed cluster through joblib's Dask backend (``pip install "rpmap[dask]"``),
given the scheduler address (``tcp://host:8786``). Results come back in submission order for
all, so the file is identical.

Worker processes on Linux are **forked** from this process (a ``multiprocessing`` pool made
before any thread of the run starts; the workers ignore SIGINT): they start in milliseconds with
its modules imported and its kernels loaded (``warm_up`` runs first, once), where joblib's loky
workers each start an interpreter and import rpmap, numpy and scipy again — about 1 s of both
cores, measured, a tenth of a 20 s capacity map at ``-j 2``. The task reaches them by
inheritance, not pickled. Elsewhere (or with ``RPMAP_NO_FORK=1``) they are loky's.

BLAS threads: every task computes with :data:`BLAS_THREADS` (one) BLAS thread — the workers are
the parallelism. Left alone, numpy's OpenBLAS starts a thread per core in every worker (and in
the ``-j 1`` process), which oversubscribes the cores and spins between the small matrix
products of the capacity and stiffness tasks: measured, 1.6x the CPU time per pose of one
thread. Matrix products split rows and columns among threads, never the sums, so the results
do not depend on it.
"""

from __future__ import annotations

import gc
import itertools
import multiprocessing
import os
import signal
import sys
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from rpmap.errors import RpmapError

# Default number of workers.
DEFAULT_N_JOBS = 2
# Poses per task (a task computes consecutive chunks; results are still written chunk by chunk).
TASK_POSES = 32768
# Execution backends of the maps (as the user names them; "threading" is chosen by the job).
BACKENDS = ("loky", "dask")
# BLAS threads per worker (numpy's matrix products inside the tasks).
BLAS_THREADS = 1

R = TypeVar("R")
R_contra = TypeVar("R_contra", contravariant=True)
W = TypeVar("W", bound="ChunkWriter")


class ChunkTask(Protocol[R]):
    """A job's per-chunk function: picklable (it is sent to worker processes) and hashable
    (joblib's dask backend puts tasks in a set; a frozen dataclass needs ``eq=False``)."""

    def __call__(self, chunk_indices: Sequence[int]) -> list[R]:
        """One result per index of ``chunk_indices`` (consecutive, ascending), in that order."""
        ...


class ChunkWriter(Protocol[R_contra]):
    """A job's work file: which chunks are left, and where their results go."""

    @property
    def pending_chunks(self) -> list[int]:
        """Indices of the chunks not written yet, ascending."""
        ...

    def write_chunks(self, chunks: Sequence[R_contra]) -> None:
        """Store the results of several chunks (whole on disk before they count as done)."""
        ...

    def close(self) -> None:
        """Close the work file (still incomplete unless the job's ``finish`` completed it)."""
        ...


def task_groups(
    pending: Sequence[int], chunk_size: int, n_jobs: int, task_poses: int = TASK_POSES
) -> list[list[int]]:
    """Consecutive pending chunks grouped into tasks of about ``task_poses`` poses.

    With few chunks, tasks are made smaller so every worker gets some (at least 2 per worker
    when there are enough chunks). With ``n_jobs == 1`` (in process, nothing to amortise) every
    task is one chunk, so an interrupted run keeps every chunk finished before the interrupt.
    """
    if n_jobs == 1:
        return [[int(k)] for k in pending]
    per_task = max(1, task_poses // max(1, chunk_size))
    balanced = max(1, len(pending) // max(1, 2 * n_jobs))
    per_task = min(per_task, balanced)
    return [list(pending[i : i + per_task]) for i in range(0, len(pending), per_task)]


def check_backend(backend: str, scheduler: str | None) -> None:
    """Raise :class:`RpmapError` for an unknown backend or a scheduler without the dask one."""
    if backend not in BACKENDS:
        raise RpmapError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if scheduler is not None and backend != "dask":
        raise RpmapError("a scheduler address needs the dask backend (--backend dask)")


def _dask_client(scheduler: str | None) -> Any:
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


def _worker_count(n_jobs: int, backend: str, client: Any) -> int:
    """How many tasks run at once: ``n_jobs``, or the cluster's threads (dask, n_jobs < 2)."""
    if backend == "dask":
        threads = sum(client.nthreads().values()) if client is not None else 0
        return n_jobs if n_jobs > 1 else max(2, threads)
    return local_jobs(n_jobs)


def local_jobs(n_jobs: int) -> int:
    """Tasks at once on this machine: ``n_jobs``, or its cores for ``n_jobs`` <= 0 (joblib's -1)."""
    return n_jobs if n_jobs > 0 else max(1, os.cpu_count() or 1)


@dataclass(frozen=True, eq=False)  # hashed by identity, as the tasks (joblib's dask backend)
class _OneBlasThread:
    """A task run with :data:`BLAS_THREADS` BLAS threads, wherever it runs (a Dask worker)."""

    task: Any

    def __call__(self, chunk_indices: Sequence[int]) -> Any:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
            return self.task(chunk_indices)


def _run_tasks(
    task: Callable[[Sequence[int]], Any], groups: Sequence[Sequence[int]], n_jobs: int,
    backend: str,
) -> Iterator[Any]:
    """Run ``task`` on every group of chunk indices, each with :data:`BLAS_THREADS` BLAS threads,
    yielding lists of consecutive task results in submission order (what was ready: the forked
    pool hands over every finished task at once, written together)."""
    for result in _run_each(task, groups, n_jobs, backend):
        yield result if isinstance(result, _Ready) else [result]


class _Ready(list):
    """Several consecutive task results (from :func:`_run_forked`)."""


def _run_each(
    task: Callable[[Sequence[int]], Any], groups: Sequence[Sequence[int]], n_jobs: int,
    backend: str,
) -> Iterator[Any]:
    """The results of :func:`_run_tasks` one task at a time (the forked pool: _Ready lists)."""
    from joblib import Parallel, delayed, parallel_config

    if backend == "dask":  # limited in the task: the workers are other processes, elsewhere
        limited = _OneBlasThread(task)
        with parallel_config(backend="dask", n_jobs=n_jobs if n_jobs > 1 else -1):
            yield from Parallel(return_as="generator", pre_dispatch="2*n_jobs")(
                delayed(limited)(group) for group in groups
            )
        return
    tasks = (delayed(task)(group) for group in groups)
    fork = _fork_context()
    if n_jobs != 1 and backend != "threading" and fork is None:  # loky: in the workers' env
        with parallel_config(backend="loky", inner_max_num_threads=BLAS_THREADS):
            yield from Parallel(n_jobs=n_jobs, return_as="generator", pre_dispatch="2*n_jobs")(
                tasks
            )
        return
    from threadpoolctl import threadpool_limits

    # in this process (one thread, or threads sharing its BLAS), or inherited by the workers
    # forked from it: limited here, once
    with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
        if n_jobs == 1:  # no pickling, no worker start-up
            yield from Parallel(n_jobs=1, return_as="generator")(tasks)
        elif backend == "threading":
            yield from Parallel(
                n_jobs=n_jobs, return_as="generator", pre_dispatch="2*n_jobs",
                backend="threading",
            )(tasks)
        else:  # forked workers: they start with this process's modules and kernels loaded
            yield from _run_forked(task, groups, n_jobs, fork)


#: The task of the running _run_forked: the workers forked from this process find it here.
_FORKED_TASK: Any = None


def _call_forked(group: Sequence[int]) -> Any:
    return _FORKED_TASK(group)


def _run_forked(
    task: Callable[[Sequence[int]], Any], groups: Sequence[Sequence[int]], n_jobs: int,
    context: Any,
) -> Iterator[Any]:
    """``task`` of every group in ``n_jobs`` processes forked from this one, the results in
    submission order (each time every finished one: a :class:`_Ready` list), at most
    ``2 * n_jobs`` tasks in flight. The workers inherit the task (it is not pickled) and ignore
    SIGINT (Ctrl-C interrupts this process, which ends them)."""
    global _FORKED_TASK
    if _FORKED_TASK is not None or context.current_process().daemon:  # inside a worker
        yield from (_Ready([task(group)]) for group in groups)
        return
    _FORKED_TASK = task
    # the objects so far out of the collector's sight: a worker's garbage collections would
    # otherwise walk them all (numba's and scipy's registries) and write to every page holding
    # one, copying what the fork shares
    gc.freeze()
    try:
        pool = context.Pool(
            n_jobs, initializer=signal.signal, initargs=(signal.SIGINT, signal.SIG_IGN)
        )
    finally:
        _FORKED_TASK = None  # the forked workers keep their copy
        gc.unfreeze()
    try:
        todo = iter(groups)
        first = itertools.islice(todo, 2 * n_jobs)
        in_flight = deque(pool.apply_async(_call_forked, (group,)) for group in first)
        while in_flight:
            ready = _Ready([in_flight.popleft().get()])
            while in_flight and in_flight[0].ready():  # written together: one flush
                ready.append(in_flight.popleft().get())
            for group in itertools.islice(todo, len(ready)):  # the workers go on meanwhile
                in_flight.append(pool.apply_async(_call_forked, (group,)))
            yield ready
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def forks_workers() -> bool:
    """Whether worker processes are forked from this process (Linux, unless ``RPMAP_NO_FORK``)
    rather than started as loky's interpreters."""
    return _fork_context() is not None


def _fork_context() -> Any:
    """multiprocessing's "fork" context on Linux (workers forked from this process start at
    once: no interpreter to start, nothing to import or load again), else None (loky)."""
    if not sys.platform.startswith("linux") or os.environ.get("RPMAP_NO_FORK"):
        return None
    if "fork" not in multiprocessing.get_all_start_methods():  # pragma: no cover
        return None
    return multiprocessing.get_context("fork")


@contextmanager
def _progress_bar(description: str | None, total: int, done: int) -> Iterator[Any]:
    """A tqdm bar on stderr (shown only when stderr is a terminal), or None."""
    if description is None:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        initial=done,
        unit="chunk",
        file=sys.stderr,
        disable=not sys.stderr.isatty(),
        desc=description,
    )
    try:
        yield bar
    finally:
        bar.close()


def run_chunks(
    task: ChunkTask[R],
    open_writer: Callable[[], W],
    *,
    n_chunks: int,
    chunk_size: int,
    n_jobs: int = DEFAULT_N_JOBS,
    backend: str = "loky",
    scheduler: str | None = None,
    threads: bool = False,
    task_poses: int = TASK_POSES,
    warm_up: Callable[[], object] | None = None,
    progress: str | None = None,
    finish: Callable[[W], object],
) -> None:
    """Run every pending chunk of a job and write the results in chunk order.

    Parameters
    ----------
    task
        The per-chunk function (picklable for the loky and dask backends).
    open_writer
        Creates (or, to resume, reopens) the work file; called once, after the Dask client is
        up. The writer's ``close()`` is called at the end whatever happens (the work file stays
        incomplete unless ``finish`` completed it).
    n_chunks, chunk_size
        Chunks of the whole grid and poses per chunk.
    task_poses
        Poses per task (whole chunks, at least one): enough that a task's fixed costs (sending
        it and its results, joblib's dispatch) stay small next to its work, few enough that
        every worker gets several tasks — :data:`TASK_POSES` for the microseconds per pose of
        the area maps, fewer for costlier poses.
    n_jobs
        Workers; results do not depend on it. With the dask backend, values > 1 limit the
        tasks run at once; 1 or -1 use every worker thread of the cluster. With loky, a job of
        one task runs in this process (starting workers would cost more than it).
    backend, scheduler
        ``"loky"`` or ``"dask"`` (see :func:`check_backend`); the Dask scheduler address (None:
        a local cluster).
    threads
        With loky and ``n_jobs > 1``: run the tasks in threads of this process (the job's work
        is all in nogil compiled kernels); ``warm_up`` is called first, to compile them once.
    progress
        Description of a tqdm bar on stderr, or None for no bar.
    finish
        Called with the writer when every chunk is written (e.g. label areas, move the file
        into place).

    Raises
    ------
    RpmapError
        Unknown backend, a scheduler without the dask backend, dask not installed, or a
        scheduler that cannot be reached.
    """
    check_backend(backend, scheduler)
    client = _dask_client(scheduler) if backend == "dask" else None
    try:
        writer = open_writer()
        try:
            pending = writer.pending_chunks
            with _progress_bar(progress, n_chunks, n_chunks - len(pending)) as bar:
                if pending:
                    workers = _worker_count(n_jobs, backend, client)
                    groups = task_groups(pending, chunk_size, workers, task_poses)
                    local, jobs = backend, (workers if backend == "loky" else n_jobs)
                    if backend == "loky" and len(groups) == 1:
                        jobs = 1  # one task: in this process, no workers to start
                    elif backend == "loky" and (threads or _fork_context() is not None):
                        if threads:
                            local = "threading"
                        if warm_up is not None and jobs != 1:  # once, before threads or forks
                            warm_up()
                    for ready in _run_tasks(task, groups, jobs, local):
                        chunks = [chunk for result in ready for chunk in result]
                        writer.write_chunks(chunks)
                        if bar is not None:
                            bar.update(len(chunks))
            finish(writer)
        finally:
            writer.close()
    finally:
        if client is not None:
            client.close()
