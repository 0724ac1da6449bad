"""The benchmark scripts still run against the library (smallest sizes; their numbers are not
checked here: speed is measured in benchmarks/, never asserted in a test)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.mark.parametrize(
    "args",
    [
        ["bench_areas.py", "--quick", "--section", "kinematics"],
        ["bench_parallel.py", "--quick", "--repeat", "1", "--section", "capacity",
         "--section", "areas"],
        ["bench_kinematics.py", "--poses", "200"],
        ["bench_trajectory.py", "--repeat", "1"],
        ["bench_control.py", "--repeat", "1", "--points", "20", "--solver-points", "5"],
        ["bench_floor.py", "--repeat", "1", "--section", "startup"],
    ],
    ids=lambda args: args[0],
)
def test_benchmark_script_runs(args, tmp_path):
    run = subprocess.run(
        [sys.executable, str(BENCHMARKS / args[0]), *args[1:]],
        capture_output=True, text=True, cwd=tmp_path, check=False, timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    rows = [line for line in run.stdout.splitlines() if line.startswith("| ")]
    assert len(rows) >= 4  # a header and a row per case


def test_cost_law_benchmark_counts_and_plots(tmp_path):
    """bench_cost_law.py --quick: the exact operation count runs the kernels' own source and must
    reproduce the compiled answers; every measured case finds every chamber of its generic
    arrangement (an independent count); the figure is written."""
    run = subprocess.run(
        [sys.executable, str(BENCHMARKS / "bench_cost_law.py"), "--quick", "--plot", "c.png"],
        capture_output=True, text=True, cwd=tmp_path, check=False, timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "counting run equal to the compiled kernels: yes" in run.stdout
    table = run.stdout[run.stdout.index("## cost law"):run.stdout.index("Law of the facet")]
    cases = [line.split("|") for line in table.splitlines()[4:] if line.startswith("| ")]
    assert len(cases) >= 4
    assert all(cells[-3].strip() == cells[-2].strip() for cells in cases)  # good = chambers
    assert (tmp_path / "c.png").stat().st_size > 10_000
