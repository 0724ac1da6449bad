"""The compiled (numba) kernels: which are cold, what compiling them costs, and compiling them all.

numba compiles a kernel on its first call and keeps the machine code in its cache (``.nbi``
index and ``.nbc`` data files in the ``__pycache__`` folder next to the source). A kernel is
*cold* when its index file does not exist yet: its first call compiles. :func:`cold_kernels`
tells which of a run's kernels are cold, :func:`compile_seconds` what compiling them takes, and
:func:`warmup` compiles every kernel once (``rpmap warmup``).

Importing this module does not import numba; the functions do.
"""

from __future__ import annotations

import importlib
import logging
import os
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

#: Kernel group → (module, entry points called from Python). Helpers called only from inside
#: these (``_find``, ``decide_r2``, ...) are compiled with them.
KERNEL_GROUPS: dict[str, tuple[str, tuple[str, ...]]] = {
    "kinematics": ("rpmap.kinematics._kernels", ("kinematics_kernel",)),
    "nullspace engine": ("rpmap.feasibility._kernels", ("nullspace_kernel",)),
    "labelling": (
        "rpmap.areas_kernels",
        (
            "label_cells",
            "label_cells_shuffled",
            "join_labels",
            "renumber",
            "map_labels",
            "count_sizes",
            "sizes_and_shuffle",
        ),
    ),
    "map file": (
        "rpmap.areas_kernels",
        (
            "bit_counts_bytes",
            "bit_counts_words",
            "mirror_differences_bytes",
            "mirror_differences_words",
            "byte_columns",
        ),
    ),
    "control distributor": ("rpmap.control._kernels", ("distribute_kernel",)),
}

#: Cold compile time of each group, s (benchmarks/RESULTS.md, ``rpmap warmup`` on an idle
#: 2-core machine, rounded up).
COMPILE_SECONDS: dict[str, float] = {
    "kinematics": 6.0,
    "nullspace engine": 5.0,
    "labelling": 3.0,
    "map file": 1.5,
    "control distributor": 4.0,
}


def index_path(dispatcher) -> Path:
    """The ``.nbi`` cache index file of a numba dispatcher (exists once it was compiled)."""
    return Path(dispatcher._cache._cache_file._index_path)


def _dispatchers(group: str) -> list:
    module, names = KERNEL_GROUPS[group]
    mod = importlib.import_module(module)
    return [getattr(mod, name) for name in names]


def cold_kernels(groups: Iterable[str]) -> list[str]:
    """The groups among ``groups`` with a kernel whose cache index file does not exist."""
    return [g for g in groups if any(not os.path.exists(index_path(d)) for d in _dispatchers(g))]


def compile_seconds(groups: Iterable[str]) -> float:
    """Estimated compile time of ``groups`` (s)."""
    return float(sum(COMPILE_SECONDS[g] for g in groups))


def _warm_maps(tmp: Path) -> None:
    """Kinematics, nullspace engine, labelling and map-file kernels: a tiny map, written and read."""
    from rpmap.io.areas import read_map
    from rpmap.jobs import map_areas
    from rpmap.robot import load_robot_text

    robot = load_robot_text(WARMUP_ROBOT, "<warmup robot>")
    map_areas(robot, out_path=tmp / "warmup.areas.h5", n_jobs=1)
    read_map(tmp / "warmup.areas.h5")


def _warm_rest() -> None:
    """The kernels of large maps (slab-wise labelling, 64-bit word bit tables): tiny inputs of the
    types their callers pass (rpmap.areas, rpmap.io.areas)."""
    from rpmap import areas_kernels as k

    words = np.zeros((1, 1), dtype=np.uint64)
    k.bit_counts_words(words)
    k.mirror_differences_words(words)
    labels = np.zeros(1, dtype=np.int32)
    shape, wraps = np.ones(1, dtype=np.int64), np.zeros(1, dtype=np.bool_)
    k.label_cells(np.zeros((1, 1), dtype=np.uint8), 0, 0, shape, wraps, labels)
    parent = np.zeros(2, dtype=np.int32)
    k.join_labels(parent, labels, labels)
    new_id, n = k.renumber(parent)
    k.map_labels(labels, new_id, 0)
    k.count_sizes(labels, 1)
    k.sizes_and_shuffle(labels, 1, 1)


def _warm_distributor() -> None:
    from rpmap.control.distributor import ForceDistributor
    from rpmap.robot import load_robot_text

    robot = load_robot_text(WARMUP_ROBOT, "<warmup robot>")
    ForceDistributor(robot, "+-+-").distribute(np.zeros(2), pose=np.array([0.25, 0.25]))


#: A small robot (planar_4rr on a 5 x 5 grid) that runs every kernel.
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


def warmup(report: Callable[[str, str, float | None], None] = lambda *a: None) -> float:
    """Compile (or load from numba's cache) every kernel once.

    ``report(group, kernel, seconds)`` is called for every entry point of :data:`KERNEL_GROUPS`
    as it is compiled (``seconds`` its compile time, helpers included) and, at the end, with
    ``seconds=None`` for those that were loaded from the cache. Returns the total time, s.
    """
    from numba.core import event

    group_of = {name: g for g, (_, names) in KERNEL_GROUPS.items() for name in names}
    compiled: set[str] = set()
    started: dict[tuple[int, str], float] = {}

    class Listener(event.Listener):
        def on_start(self, ev):
            started[id(ev.data["dispatcher"]), str(ev.data["args"])] = time.perf_counter()

        def on_end(self, ev):
            name = ev.data["dispatcher"].py_func.__name__
            start = started.pop((id(ev.data["dispatcher"]), str(ev.data["args"])), None)
            if name in group_of and start is not None:
                compiled.add(name)
                seconds = time.perf_counter() - start
                log.info("compiled %s in %.1f s", name, seconds)
                report(group_of[name], name, seconds)

    total = time.perf_counter()
    with (
        tempfile.TemporaryDirectory(prefix="rpmap-warmup-") as tmp,
        event.install_listener("numba:compile", Listener()),
    ):
        _warm_maps(Path(tmp))
        _warm_rest()
        _warm_distributor()
    for name, group in group_of.items():
        if name not in compiled:
            report(group, name, None)
    return time.perf_counter() - total
