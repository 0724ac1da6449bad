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
