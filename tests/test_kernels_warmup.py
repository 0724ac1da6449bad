"""``rpmap warmup`` and the first-run compile notice (rpmap.kernels)."""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from rpmap import kernels
from rpmap.cli import main
from rpmap.feasibility.nullspace import NullspaceEngine
from rpmap.jobs.cost import STARTUP_SECONDS, estimate_seconds, format_seconds

ROOT = Path(__file__).resolve().parent.parent
PLANAR_4RR = ROOT / "robots" / "planar_4rr.yaml"
SMALL = ["--grid", "x=0.1:0.4:4", "--grid", "y=0.1:0.4:4", "-j", "1"]


def test_every_njit_entry_point_is_in_a_group_and_cached():
    """Every @njit function of rpmap is an entry point of KERNEL_GROUPS or is called from another
    compiled function (found by reading the sources), and keeps its code in numba's cache."""
    listed = {name for _, names in kernels.KERNEL_GROUPS.values() for name in names}
    sources = {p: p.read_text() for p in (ROOT / "rpmap").rglob("*.py") if "njit(" in p.read_text()}
    text = "\n".join(sources.values())
    decorators = re.findall(r"njit(\([^)]*\))?\s*\ndef (\w+)", text)
    decorated = [name for _, name in decorators]
    assert len(decorated) > 30
    for options, name in decorators:
        assert "cache=True" in options, name
        called_inside = len(re.findall(rf"\b{name}\(", text)) > 1  # its def and a call
        assert name in listed or called_inside, name
    assert listed <= set(decorated)
    assert set(kernels.COMPILE_SECONDS) == set(kernels.KERNEL_GROUPS)


def test_warmup_leaves_no_cold_kernel():
    result = CliRunner().invoke(main, ["warmup"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert kernels.cold_kernels(kernels.KERNEL_GROUPS) == []
    assert result.stdout == ""  # one line per kernel, on stderr
    entry_points = {name for _, names in kernels.KERNEL_GROUPS.values() for name in names}
    assert len(result.stderr.splitlines()) == 1 + len(entry_points)


def test_no_notice_when_warm_and_notice_counted_in_the_estimate_when_cold(tmp_path, monkeypatch):
    CliRunner().invoke(main, ["warmup"], catch_exceptions=False)
    args = ["areas", str(PLANAR_4RR), *SMALL, "-o", str(tmp_path / "a.h5")]
    warm = CliRunner().invoke(main, args, catch_exceptions=False)
    assert warm.exit_code == 0 and "compiling kernels" not in warm.stderr
    run = estimate_seconds(NullspaceEngine(), 16, 4, 2, jobs=1)  # STARTUP_SECONDS and 16 poses
    assert STARTUP_SECONDS < run < STARTUP_SECONDS + 0.01
    assert f"estimated time {format_seconds(run)}" in warm.stderr
    # a cold cache: no index file for any kernel (nothing is deleted; the run loads the cache)
    monkeypatch.setattr(kernels, "index_path", lambda d: tmp_path / "missing.nbi")
    cold = CliRunner().invoke(main, args, catch_exceptions=False)
    groups = ["kinematics", "nullspace engine r = 2", "labelling", "bit tables n < 6"]
    expected = kernels.compile_seconds(groups)  # -j 1: compiled in the run's own process
    assert f"first run only, about {expected:.0f} s" in cold.stderr
    assert f"estimated time {format_seconds(expected + run)}" in cold.stderr
    assert "compiling" not in cold.stdout


def test_compile_estimate_in_parallel_processes():
    groups = ["kinematics", "nullspace engine r = 2", "labelling", "bit tables n >= 6"]
    one = kernels.compile_seconds(groups)
    two = kernels.compile_seconds(groups, jobs=2)
    assert one == kernels.COMPILE_START_SECONDS + sum(kernels.COMPILE_SECONDS[g] for g in groups)
    assert max(kernels.COMPILE_SECONDS[g] for g in groups) < two - kernels.COMPILE_START_SECONDS
    assert two < one
    assert kernels.compile_seconds([], jobs=2) == 0.0
    tasks = kernels._tasks(list(kernels.KERNEL_GROUPS), 3)
    assert sorted(g for t in tasks for g in t) == sorted(kernels.KERNEL_GROUPS)
    together = [t for t in tasks if "nullspace engine r = 1" in t][0]
    assert "nullspace engine r = 2" in together  # they share null_bases: compiled once


def _record_entry_points(monkeypatch) -> set[str]:
    """Replace every map kernel entry point by a wrapper that records its name and calls it."""
    import importlib

    called: set[str] = set()
    for group, (module, names) in kernels.KERNEL_GROUPS.items():
        if group == "control distributor":
            continue
        mod = importlib.import_module(module)
        for name in names:
            dispatcher = getattr(mod, name)
            if getattr(dispatcher, "recorded", False):
                continue

            def wrapper(*args, _d=dispatcher, _name=name):
                called.add(_name)
                return _d(*args)

            wrapper.recorded = True  # type: ignore[attr-defined]
            wrapper._cache = dispatcher._cache  # type: ignore[attr-defined]  # is_cached
            monkeypatch.setattr(mod, name, wrapper)
    return called


@pytest.mark.parametrize(
    "robot, grid, slabs",
    [
        ("planar_3rr", ["x=-0.2:0.2:5", "y=-0.2:0.2:4"], False),  # r = 1, 8 sign vectors
        ("planar_4rr", ["x=0.1:0.4:5", "y=0.1:0.4:4"], True),  # r = 2, in slabs
        ("octapod", [f"{a}=-0.05:0.05:2" for a in ("x", "y")] + ["z=0.5:0.55:2"], False),
    ],
)
def test_a_map_run_calls_exactly_the_kernels_of_its_groups(
    robot, grid, slabs, tmp_path, monkeypatch
):
    """The groups the compile notice checks (rpmap.cli.areas._kernel_groups) are the entry points
    the run calls: none missing (a cold kernel compiled without notice), none extra (a notice on
    every run for a kernel that never compiles)."""
    import rpmap.io.areas
    from rpmap.cli.areas import _kernel_groups
    from rpmap.feasibility import make_engine
    from rpmap.grid import build_axes, grid_shape
    from rpmap.robot import load_robot

    if slabs:  # one hyperplane of the first axis per finalize slab
        monkeypatch.setattr(rpmap.io.areas, "SLAB_POSES", 4)
    path = ROOT / "robots" / f"{robot}.yaml"
    args = [f"--grid={g}" for g in grid]
    called = _record_entry_points(monkeypatch)
    out = str(tmp_path / "a.h5")
    result = CliRunner().invoke(
        main, ["areas", str(path), *args, "-o", out, "-q", "-j", "1"], catch_exceptions=False
    )
    assert result.exit_code == 0, result.output
    r = load_robot(path)
    shape = grid_shape(build_axes(r.coordinates, r.angular, r.workspace, grid))
    groups = _kernel_groups(make_engine("nullspace"), r, shape, numpy_only=False)
    assert ("labelling in slabs" in groups) == slabs != ("labelling" in groups)
    assert f"nullspace engine r = {r.n - r.m}" in groups
    listed = {name for g in groups for name in kernels.KERNEL_GROUPS[g][1]}
    assert called == listed


def test_kernels_start_without_scipy_linalg_and_numba_still_has_blas():
    """rpmap._numba: a kernel runs without importing the package scipy.linalg (its start-up
    cost), numba still sees a BLAS, and scipy.linalg imports and works afterwards."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from rpmap.areas_kernels import count_sizes\n"
        "assert count_sizes(np.array([0, 1, 1], np.int32), 1).tolist() == [2]\n"
        "print('scipy.linalg' in sys.modules)\n"
        "from numba.np import arraymath\n"
        "print(arraymath._HAVE_BLAS)\n"
        "import scipy.linalg\n"
        "print(scipy.linalg.solve(2 * np.eye(2), np.ones(2)).tolist())\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.split("\n")[:3] == ["False", "True", "[0.5, 0.5]"]


def test_warmup_in_parallel_processes_reports_every_entry_point_once(monkeypatch):
    """rpmap warmup -j 2: the groups go to two processes, this one and a fresh one (here as if
    cold: they load them from the cache), and every entry point is reported once."""
    groups = ["bit tables n < 6", "labelling in slabs"]
    monkeypatch.setattr(kernels, "cold_kernels", lambda gs: list(gs))
    assert len(kernels._tasks(groups, 2)) == 2
    seen: list[str] = []
    kernels.warmup(lambda group, kernel, seconds: seen.append(kernel), groups=groups, jobs=2)
    assert sorted(seen) == sorted({k for g in groups for k in kernels.KERNEL_GROUPS[g][1]})


def test_compile_ahead_only_where_parallel_processes_can_gain(monkeypatch):
    """A run's cold groups compile ahead in parallel processes only when they make two tasks or
    more and more than one job is allowed; a warm cache or -j 1 leaves them to first use."""
    calls: list[tuple[list[str], int]] = []
    monkeypatch.setattr(kernels, "warmup", lambda groups, jobs: calls.append((groups, jobs)))
    two = ["kinematics", "nullspace engine r = 2"]
    monkeypatch.setattr(kernels, "cold_kernels", lambda gs: [])
    assert not kernels.compile_ahead(two, 2)
    monkeypatch.setattr(kernels, "cold_kernels", lambda gs: [g for g in gs if g != "labelling"])
    assert not kernels.compile_ahead(two, 1)
    assert not kernels.compile_ahead(["kinematics", "labelling"], 2)  # one cold group: one task
    assert calls == []
    assert kernels.compile_ahead([*two, "labelling"], 2)
    assert calls == [(two, 2)]  # the cold ones only


def test_compile_ahead_falls_back_to_first_use_when_the_pool_breaks(monkeypatch, caplog):
    from concurrent.futures.process import BrokenProcessPool

    def broken(groups, jobs):
        raise BrokenProcessPool("a worker was killed")

    monkeypatch.setattr(kernels, "cold_kernels", lambda gs: list(gs))
    monkeypatch.setattr(kernels, "warmup", broken)
    assert not kernels.compile_ahead(["kinematics", "nullspace engine r = 2"], 2)
    assert "the run compiles them itself" in caplog.text


def test_a_cold_run_with_two_jobs_compiles_ahead_in_two_processes(tmp_path, monkeypatch):
    """rpmap areas -j 2 on a cold cache: the notice and the estimate count two processes, the
    cold groups go to two processes before the run (here they load the cache), and the
    map equals the one of a warm -j 1 run."""
    import h5py
    import numpy as np

    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: compiling ahead needs two")
    CliRunner().invoke(main, ["warmup"], catch_exceptions=False)
    grid = ["--grid", "x=0.1:0.4:4", "--grid", "y=0.1:0.4:4"]
    warm_out, cold_out = tmp_path / "warm.h5", tmp_path / "cold.h5"
    warm = CliRunner().invoke(
        main, ["areas", str(PLANAR_4RR), *grid, "-j", "1", "-o", str(warm_out)],
        catch_exceptions=False,
    )
    assert warm.exit_code == 0, warm.output
    monkeypatch.setattr(kernels, "index_path", lambda d: tmp_path / "missing.nbi")
    pools: list[list[list[str]]] = []
    real_pool = kernels._compile_in_processes
    monkeypatch.setattr(
        kernels, "_compile_in_processes", lambda tasks: pools.append(tasks) or real_pool(tasks)
    )
    cold = CliRunner().invoke(
        main, ["areas", str(PLANAR_4RR), *grid, "-j", "2", "-o", str(cold_out)],
        catch_exceptions=False,
    )
    assert cold.exit_code == 0, cold.output
    groups = ["kinematics", "nullspace engine r = 2", "labelling", "bit tables n < 6"]
    seconds = kernels.compile_seconds(groups, jobs=2)
    assert seconds < kernels.compile_seconds(groups)
    assert f"first run only, about {seconds:.0f} s in 2 processes" in cold.stderr
    assert len(pools) == 1 and len(pools[0]) == 2  # one pool, two processes
    assert sorted(g for t in pools[0] for g in t) == sorted(groups)
    with h5py.File(warm_out) as a, h5py.File(cold_out) as b:
        names = _datasets(a)
        assert "result/good" in names and names == _datasets(b)
        for name in names:
            assert np.array_equal(a[name][()], b[name][()]), name


def _datasets(f) -> list[str]:
    import h5py

    names: list[str] = []
    f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    return names


def test_a_tiny_chunk_size_is_refused_before_any_kernel_compiles(tmp_path, monkeypatch):
    """--chunk-size 1 on a grid of more than MAX_CHUNKS poses: one line, exit 2, and neither the
    compile notice nor compiling ahead has run (a cold cache would compile for seconds first)."""
    from rpmap.limits import MAX_CHUNKS

    def never(*args, **kwargs):
        raise AssertionError("kernels looked at before the chunk count was checked")

    monkeypatch.setattr(kernels, "compile_ahead", never)
    monkeypatch.setattr(kernels, "cold_kernels", never)
    side = math.isqrt(MAX_CHUNKS) + 1
    grid = ["--grid", f"x=0.1:0.4:{side}", "--grid", f"y=0.1:0.4:{side}"]
    result = CliRunner().invoke(
        main, ["areas", str(PLANAR_4RR), *grid, "--chunk-size", "1", "-o", str(tmp_path / "a.h5")]
    )
    assert result.exit_code == 2, result.output
    assert f"more than {MAX_CHUNKS}" in result.stderr
    assert "Traceback" not in result.output
    assert not list(tmp_path.iterdir())
