"""The compiled (numba) kernels: which are cold, what compiling them costs, and compiling them all.

numba compiles a kernel on its first call and keeps the machine code in its cache (``.nbi``
index and ``.nbc`` data files in the ``__pycache__`` folder next to the source, or in
``NUMBA_CACHE_DIR``). A kernel is *cold* when the cache holds nothing for its source as it is:
its first call compiles. :func:`map_groups` tells which kernel groups a map run calls,
:func:`cold_kernels` which of them are cold, :func:`compile_seconds` what compiling them takes,
and :func:`warmup` compiles them (all by default: ``rpmap warmup``), in parallel processes if
asked; :func:`compile_ahead` does that for a run's cold groups before the run starts.

Importing this module does not import numba; the functions do.
"""

from __future__ import annotations

import importlib
import logging
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

#: Kernel group → (module, entry points called from Python). Helpers called only from inside
#: these (``_find``, ``_laguerre_root``, ...) are compiled with them. A run compiles only the
#: groups it calls (:func:`map_groups`): the nullspace decision for its redundancy, the bit-table
#: kernels for its word size, the labelling of a grid finalized in one slab or in several.
KERNEL_GROUPS: dict[str, tuple[str, tuple[str, ...]]] = {
    "kinematics": ("rpmap.kinematics._kernels", ("kinematics_kernel",)),
    "nullspace engine r = 1": ("rpmap.feasibility._kernels", ("null_bases", "decide_r1")),
    "nullspace engine r = 2": ("rpmap.feasibility._kernels", ("null_bases", "decide_r2")),
    "labelling": ("rpmap.areas_kernels", ("label_cells_shuffled", "byte_columns")),
    "labelling in slabs": (
        "rpmap.areas_kernels",
        (
            "byte_columns",
            "label_cells",
            "join_labels",
            "renumber",
            "map_labels",
            "count_sizes",
            "sizes_and_shuffle",
        ),
    ),
    "bit tables n < 6": ("rpmap.areas_kernels", ("bit_counts_bytes", "mirror_differences_bytes")),
    "bit tables n >= 6": ("rpmap.areas_kernels", ("bit_counts_words", "mirror_differences_words")),
    "control distributor": (
        "rpmap.control._kernels", ("distribute_kernel", "distribute_poses_kernel")
    ),
}

#: Cold compile time of each group, s: the CPU time of its kernels' first compile in
#: ``rpmap warmup`` (benchmarks/RESULTS.md, "Kernel compilation": 2 cores at load ~4, rounded
#: up; a group sharing a kernel with one compiled before it costs less).
COMPILE_SECONDS: dict[str, float] = {
    "kinematics": 6.0,
    "nullspace engine r = 1": 2.5,
    "nullspace engine r = 2": 4.0,
    "labelling": 2.5,
    "labelling in slabs": 1.5,
    "bit tables n < 6": 0.5,
    "bit tables n >= 6": 1.0,
    "control distributor": 15.0,
}

#: Once per process, before the first kernel compiles: numba's CPU target and the compiled
#: array helpers every kernel shares (np.empty, np.zeros, ...), s.
COMPILE_START_SECONDS = 1.0


def map_groups(n: int, m: int, compiled: bool, nullspace_kernel: bool, slabs: bool) -> list[str]:
    """The kernel groups a map run calls: ``n`` drives, ``m`` coordinates; kinematics and engine
    ``compiled`` (not ``--numpy``); ``nullspace_kernel`` when the engine runs the compiled
    nullspace kernel (:meth:`rpmap.feasibility.nullspace.NullspaceEngine.runs_in_threads`);
    ``slabs`` when the file is finalized in more than one slab (rpmap.io.areas.slab_rows)."""
    groups = []
    if compiled:
        groups.append("kinematics")
        if nullspace_kernel:
            groups.append(f"nullspace engine r = {n - m}")
    groups.append("labelling in slabs" if slabs else "labelling")
    groups.append("bit tables n >= 6" if n >= 6 else "bit tables n < 6")
    return groups


def index_path(dispatcher) -> Path:
    """The ``.nbi`` cache index file of a numba dispatcher (exists once it was compiled)."""
    return Path(dispatcher._cache._cache_file._index_path)


def is_cached(dispatcher) -> bool:
    """Whether numba's cache holds code of ``dispatcher`` for its source as it is now: its index
    file exists and was written for this version of the source file (numba keeps the file's
    modification time and size in the index, and ignores an index of an edited file)."""
    if not os.path.exists(index_path(dispatcher)):
        return False
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # another numba's layout: the file's existence is what we know
        return True


def _dispatchers(group: str) -> list:
    module, names = KERNEL_GROUPS[group]
    mod = importlib.import_module(module)
    return [getattr(mod, name) for name in names]


def cold_kernels(groups: Iterable[str]) -> list[str]:
    """The groups among ``groups`` with a kernel not in numba's cache (:func:`is_cached`)."""
    return [g for g in groups if not all(is_cached(d) for d in _dispatchers(g))]


def compile_seconds(groups: Iterable[str], jobs: int = 1) -> float:
    """Estimated compile time of ``groups`` (s; 0 for none) in ``jobs`` processes at once (each
    pays numba's start-up, :data:`COMPILE_START_SECONDS`)."""
    tasks = _tasks(list(groups), jobs)
    if not tasks[0]:
        return 0.0
    return max(COMPILE_START_SECONDS + sum(COMPILE_SECONDS[g] for g in t) for t in tasks)


def _warm_kinematics() -> None:
    from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics
    from rpmap.robot import load_robot_text

    robot = load_robot_text(WARMUP_ROBOT, "<warmup robot>")
    compiled_kinematics(CompiledRobot.of(robot), np.zeros((1, robot.m)))


def _warm_nullspace(r: int) -> None:
    """The engine's compiled path on one full-rank pose with n - m = r (2 coordinates)."""
    from rpmap.feasibility import DriveBounds
    from rpmap.feasibility.nullspace import NullspaceEngine

    n = 2 + r
    J = np.eye(n, 2) + np.eye(n, 2, -2)
    NullspaceEngine().test_packed(J[None], DriveBounds(np.full(n, 0.1), np.full(n, 10.0)))


def _warm_labelling() -> None:
    """One map's labelling as rpmap.io.areas finalizes a grid of one slab."""
    from rpmap.areas import label_shuffled
    from rpmap.io.areas import _sign_columns

    packed = np.ones((4, 1), dtype=np.uint8)
    column_of, columns = _sign_columns(packed, [0])
    label_shuffled(columns[column_of[0]].reshape(-1, 1), 0, (2, 2), (False, True), 4)


def _warm_slabs() -> None:
    """Slab-wise labelling, as rpmap.io.areas finalizes a grid of several slabs."""
    from rpmap import areas_kernels as k
    from rpmap.areas import AreaStitcher, label_packed
    from rpmap.io.areas import _deflate_labels

    packed = np.ones((4, 1), dtype=np.uint8)
    stitcher = AreaStitcher(True, 4)
    for _ in range(2):
        labels, count = label_packed(packed, 0, (2, 2), (False, True))
        stitcher.add(count, k.count_sizes(labels, count), labels[:2].copy(), labels[-2:].copy())
    new_id, n_areas, _ = stitcher.finish()
    k.map_labels(labels, new_id, stitcher.offsets[1])
    _deflate_labels(labels, n_areas, 4)


def _warm_bit_tables(n: int) -> None:
    """The finalize's bit counts and mirror comparison of a table of n drives."""
    from rpmap.io.areas import _bit_counts, _mirror_differences

    S = 2**n
    packed = np.ones((2, -(-S // 8)), dtype=np.uint8)
    _bit_counts(packed, S)
    _mirror_differences(packed, S)


def _warm_distributor() -> None:
    from rpmap.control.distributor import ForceDistributor
    from rpmap.robot import load_robot_text

    robot = load_robot_text(WARMUP_ROBOT, "<warmup robot>")
    distributor = ForceDistributor(robot, "+-+-")
    distributor.distribute(np.zeros(2), pose=np.array([0.25, 0.25]))  # the kinematics inside
    distributor.distribute(np.zeros(2), jacobian=distributor.jacobian_at(np.array([0.25, 0.25])))


#: How each group is compiled: its kernels called through the functions that call them in a run
#: (the same argument types, so the same specialisation).
_WARM: dict[str, Callable[[], None]] = {
    "kinematics": _warm_kinematics,
    "nullspace engine r = 1": lambda: _warm_nullspace(1),
    "nullspace engine r = 2": lambda: _warm_nullspace(2),
    "labelling": _warm_labelling,
    "labelling in slabs": _warm_slabs,
    "bit tables n < 6": lambda: _warm_bit_tables(4),
    "bit tables n >= 6": lambda: _warm_bit_tables(8),
    "control distributor": _warm_distributor,
}


#: A small robot (planar_4rr) whose legs the kinematics kernel and the distributor run.
WARMUP_ROBOT = """
name: warmup
platform: {kind: point2d}
drives: {T_min: 1.0e-6, T_max: 10, k_phi: 1000}
legs:
  - {kind: rotary, base: [0.0, 0.0], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.5, 0.0], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.5, 0.5], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.0, 0.5], l1: 0.6, l2: 0.6, branch: 1}
workspace:
  x: [0.1, 0.4, 5]
  y: [0.1, 0.4, 5]
"""


def _compile_groups(groups: list[str]) -> list[tuple[str, float, float]]:
    """Compile (or load) ``groups`` in this process: [(entry point, wall s, CPU s)] of those
    compiled, in order (a caller's times include its helpers')."""
    from numba.core import event

    names = {name for g in groups for name in KERNEL_GROUPS[g][1]}
    compiled: list[tuple[str, float, float]] = []
    started: dict[tuple[int, str], tuple[float, float]] = {}

    def key(ev) -> tuple[int, str]:
        return id(ev.data["dispatcher"]), str(ev.data["args"])

    class Listener(event.Listener):
        def on_start(self, ev):
            started[key(ev)] = (time.perf_counter(), time.process_time())

        def on_end(self, ev):
            name = ev.data["dispatcher"].py_func.__name__
            start = started.pop(key(ev), None)
            if name in names and start is not None:
                wall = time.perf_counter() - start[0]
                cpu = time.process_time() - start[1]
                log.info("compiled %s in %.1f s (CPU %.1f s)", name, wall, cpu)
                compiled.append((name, wall, cpu))

    with event.install_listener("numba:compile", Listener()):
        for group in groups:
            _WARM[group]()
    return compiled


def _tasks(groups: list[str], jobs: int) -> list[list[str]]:
    """``groups`` in at most ``jobs`` lists of about equal estimated compile time (largest first,
    each to the least loaded list); groups sharing a kernel go together (it compiles once)."""
    units: list[list[str]] = []
    for g in groups:
        kernels = set(KERNEL_GROUPS[g][1])
        for unit in units:
            if any(kernels & set(KERNEL_GROUPS[x][1]) for x in unit):
                unit.append(g)
                break
        else:
            units.append([g])

    def cost(unit: list[str]) -> float:
        return sum(COMPILE_SECONDS[g] for g in unit)

    tasks: list[list[str]] = [[] for _ in range(max(1, min(jobs, len(units))))]
    for unit in sorted(units, key=cost, reverse=True):
        min(tasks, key=cost).extend(unit)
    return tasks


def _compile_in_processes(tasks: list[list[str]]) -> list[list[tuple[str, float, float]]]:
    """:func:`_compile_groups` of every task at once: the first here, each other in a fresh
    process of its own (this process needs numba and those kernels anyway; a process more would
    pay numba's start-up again)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # fresh interpreters ("spawn"): nothing of this process's numba (LLVM) state is forked
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(len(tasks) - 1, mp_context=context) as pool:
        others = [pool.submit(_compile_groups, task) for task in tasks[1:]]
        here = _compile_groups(tasks[0])
        return [here, *(future.result() for future in others)]


def warmup(
    report: Callable[[str, str, tuple[float, float] | None], None] = lambda *a: None,
    groups: Iterable[str] | None = None,
    jobs: int = 1,
) -> float:
    """Compile (or load from numba's cache) the kernels of ``groups`` (default: all) once.

    With ``jobs`` > 1 the cold groups (:func:`cold_kernels`) are compiled in up to that many
    processes at once, this one and fresh ones, which write numba's cache (this process loads
    their kernels from it on first use); otherwise every group is compiled or loaded here. ``report(group, kernel, seconds)`` is
    called once per entry point: as it is compiled (``seconds`` = (wall, CPU) of its compile,
    helpers included) and, at the end, with ``seconds=None`` for those that were cached. Returns
    the total wall time, s.
    """
    groups = list(KERNEL_GROUPS if groups is None else groups)
    group_of: dict[str, str] = {}
    for g in groups:
        for name in KERNEL_GROUPS[g][1]:
            group_of.setdefault(name, g)
    total = time.perf_counter()
    tasks = _tasks(cold_kernels(groups), jobs) if jobs > 1 else []
    if len(tasks) > 1:
        results = _compile_in_processes(tasks)
    else:
        results = [_compile_groups(groups)]
    compiled: set[str] = set()
    for result in results:
        for name, wall, cpu in result:
            if name not in compiled:
                compiled.add(name)
                report(group_of[name], name, (wall, cpu))
    for name, group in group_of.items():
        if name not in compiled:
            report(group, name, None)
    return time.perf_counter() - total


def compile_ahead(groups: Iterable[str], jobs: int) -> bool:
    """Compile the cold kernels of ``groups`` now, in up to ``jobs`` processes at once
    (:func:`warmup`), where the run that calls them would compile them one after another on first
    use. True when it did; nothing for a warm cache, ``jobs`` <= 1 or cold groups that make one
    task (they would compile in one process either way).

    A pool that cannot start or breaks (no processes to be had, a worker killed) is logged and
    left: the run then compiles on first use as it would have with one job.
    """
    if jobs <= 1:
        return False
    cold = cold_kernels(groups)
    if len(_tasks(cold, jobs)) < 2:
        return False
    from concurrent.futures.process import BrokenProcessPool

    try:
        warmup(groups=cold, jobs=jobs)
    except (OSError, BrokenProcessPool) as exc:
        log.warning("compiling in %d processes failed (%s): the run compiles them itself", jobs, exc)
        return False
    return True

