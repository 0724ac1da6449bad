"""The cost model of a map: wall time from the engines' declared cost, file size, and the checks
that refuse a run that cannot finish (disk space, days of solver time, too many solves per pose).
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

from rpmap.errors import RpmapError
from rpmap.feasibility import FeasibilityEngine
from rpmap.jobs.runner import TASK_POSES, forks_workers

#: A solver run (qp/lp) estimated longer than this is refused without --force.
MAX_SOLVER_HOURS = 24.0
#: Solver engines solve one problem per canonical sign vector: above this many per pose (n > 13)
#: they are refused without --force — the nullspace engine decides all of them exactly at once.
MAX_SOLVER_SIGNS = 4096


#: Wall time of a map command before and after its poses (interpreter, imports, the kernels
#: loaded from numba's cache, the HDF5 file and its area labels), s: 1.0-1.2 s measured on every
#: shipped robot's default grid (benchmarks/RESULTS.md, "Kernel compilation").
STARTUP_SECONDS = 1.0
#: Added when the tasks run in worker processes (an engine outside the compiled kernels: qp, lp,
#: nullspace with n - m > 2, ``--numpy``, ``--capacity``) and more than one job, s: workers
#: forked from this process on Linux (first task after ≈ 0.1 s, measured), else loky's
#: interpreters, each importing rpmap and loading its kernels (≈ 1-1.5 s).
FORKED_WORKER_START_SECONDS = 0.2
SPAWNED_WORKER_START_SECONDS = 1.5


def worker_start_seconds() -> float:
    """Start-up of a run's worker processes on this platform, s (see above)."""
    return FORKED_WORKER_START_SECONDS if forks_workers() else SPAWNED_WORKER_START_SECONDS


def estimate_seconds(
    engine: FeasibilityEngine,
    n_poses: int,
    n: int,
    m: int,
    jobs: int,
    compiled: bool = True,
    capacity: bool = False,
) -> float:
    """Rough wall time of a map command: :data:`STARTUP_SECONDS`, :func:`worker_start_seconds`
    when the tasks run in worker processes (not in threads of the compiled kernels; ``capacity``:
    the run also maps capacity margins), then every pose tested at the engine's
    :meth:`~rpmap.feasibility.FeasibilityEngine.seconds_per_pose`, spread over ``jobs``
    (measured against the estimate: benchmarks/bench_estimates.py)."""
    threads = compiled and not capacity and engine.runs_in_threads(n, m)
    start = STARTUP_SECONDS + (worker_start_seconds() if not threads and jobs != 1 else 0.0)
    return start + n_poses * engine.seconds_per_pose(n, m, compiled) / max(1, jobs)


def format_seconds(seconds: float) -> str:
    """A duration for people: "0.8 s", "4.5 s", "42 s", "17 min", "3.5 h", "12 days"."""
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.0f} days"


def format_bytes(n: float) -> str:
    """A size for people, decimal units: "512 B", "1.5 MB"."""
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"  # pragma: no cover


def check_resources(
    out: str | os.PathLike[str],
    n_bytes: int,
    engine: FeasibilityEngine,
    n: int,
    seconds: float,
    force: bool = False,
) -> None:
    """Refuse, with the estimate, a run whose file would not fit the free disk space, or a solver
    run estimated to take longer than ``MAX_SOLVER_HOURS`` or with more than ``MAX_SOLVER_SIGNS``
    solves per pose (``force`` overrides them).

    Raises
    ------
    RpmapError
        One line saying what would not fit and how to get round it.
    """
    if force:
        return
    out = Path(out)
    folder = out.resolve().parent
    if folder.is_dir():
        free = shutil.disk_usage(folder).free
        if n_bytes > free:
            raise RpmapError(
                f"{out}: the map needs about {format_bytes(n_bytes)} but {folder} has "
                f"{format_bytes(free)} free; use a coarser --grid, another -o, or --force"
            )
    solves = engine.solves_per_pose(n)
    if solves > MAX_SOLVER_SIGNS:
        raise RpmapError(
            f"--engine {engine.name} solves one problem per sign vector: {solves} per pose for "
            f"n = {n} drives, about {format_seconds(seconds)} for this grid; the nullspace "
            f"engine decides them exactly at once (or use --force)"
        )
    if solves and seconds > MAX_SOLVER_HOURS * 3600:
        raise RpmapError(
            f"--engine {engine.name} would take about {format_seconds(seconds)} for this grid "
            f"(a solve per pose and sign vector); use the nullspace engine, a coarser --grid, "
            f"or --force"
        )


#: (pose, facet, sign vector) entries of a capacity task: ~0.25 s of work (the octapod: 56 facets
#: x 256 sign vectors, about 120 µs per pose on this machine's cores: two chunks of 1024 poses).
#: Small tasks keep both workers busy to the end; not smaller, or the parent's writing (a few ms
#: per task) takes a share of the cores the workers need.
TASK_ENTRIES = 1 << 25


def capacity_task_poses(n: int, m: int) -> int:
    """Poses per capacity task for n drives and m coordinates: :data:`TASK_ENTRIES` over the
    facets C(n, m-1) times the sign vectors 2^n, at most the area maps'
    :data:`rpmap.jobs.runner.TASK_POSES`."""
    entries = math.comb(n, max(0, m - 1)) * 2**n
    return max(1, min(TASK_POSES, TASK_ENTRIES // max(1, entries)))
