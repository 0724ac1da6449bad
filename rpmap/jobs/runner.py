"""The one chunk runner: every map-like job (areas, capacity) runs through :func:`run_chunks`.

A job is a grid cut into chunks of consecutive poses (C order) and two things:

- a **task** (:class:`ChunkTask`): a picklable callable computing a list of consecutive chunk
  indices into one result per chunk (it runs in a worker);
- a **writer** (:class:`ChunkWriter`): the work file, which knows the chunks still pending and
  stores results as they arrive (in the parent).

Chunks run through ``joblib.Parallel(return_as="generator")``, which yields them **in submission
order**, so the parent writes them in order and the file is the same for any ``n_jobs`` and any
backend. Every result is appended to the work file as it arrives (one checksummed record per
chunk, :mod:`rpmap.io.workfile`); an interrupted or failed run is continued from the writer's
pending chunks (``--resume``). At most ``2 * n_jobs`` tasks are in flight
(joblib's ``pre_dispatch``), so memory is bounded by the tasks, not by the grid.

A task call covers several consecutive chunks, about ``TASK_POSES`` poses, so the per-task costs
(pickling the robot and engine, joblib dispatch) stay small next to the work.

Backends: ``"loky"`` (joblib's default, worker processes on this machine), ``"threading"`` (for
tasks whose work is all in nogil compiled kernels: no worker start-up, no pickling) or ``"dask"``:
the same tasks on a Dask distributed cluster through joblib's Dask backend (``pip install
"rpmap[dask]"``), given the scheduler address (``tcp://host:8786``). Results come back in
submission order for all, so the file is identical.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Protocol, TypeVar

from rpmap.errors import RpmapError

# Default number of workers.
DEFAULT_N_JOBS = 2
# Poses per task (a task computes consecutive chunks; results are still written chunk by chunk).
TASK_POSES = 32768
# Execution backends of the maps (as the user names them; "threading" is chosen by the job).
BACKENDS = ("loky", "dask")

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


def task_groups(pending: Sequence[int], chunk_size: int, n_jobs: int) -> list[list[int]]:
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
    return n_jobs if n_jobs > 0 else max(1, os.cpu_count() or 1)


def _run_tasks(tasks: Iterable[Any], n_jobs: int, backend: str) -> Iterator[Any]:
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
        Chunks of the whole grid and poses per chunk (tasks group ~``TASK_POSES`` poses).
    n_jobs
        Workers; results do not depend on it. With the dask backend, values > 1 limit the
        tasks run at once; 1 or -1 use every worker thread of the cluster.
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
    from joblib import delayed

    check_backend(backend, scheduler)
    client = _dask_client(scheduler) if backend == "dask" else None
    try:
        writer = open_writer()
        try:
            pending = writer.pending_chunks
            with _progress_bar(progress, n_chunks, n_chunks - len(pending)) as bar:
                if pending:
                    workers = _worker_count(n_jobs, backend, client)
                    groups = task_groups(pending, chunk_size, workers)
                    local = backend
                    if backend == "loky" and threads:
                        local = "threading"
                        if warm_up is not None:
                            warm_up()
                    tasks = (delayed(task)(group) for group in groups)
                    for chunks in _run_tasks(tasks, n_jobs, local):
                        writer.write_chunks(chunks)
                        if bar is not None:
                            bar.update(len(chunks))
            finish(writer)
        finally:
            writer.close()
    finally:
        if client is not None:
            client.close()
