"""The size estimate ``rpmap areas`` prints is within x1.5 of the file it writes, on every
shipped robot's default grid (times: benchmarks/bench_estimates.py, no wall-clock test)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.io.areas import estimate_output_bytes, read_map
from rpmap.jobs.cost import format_bytes
from rpmap.robot import load_robot

ROBOTS = sorted((Path(__file__).resolve().parent.parent / "robots").glob("*.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("robot_file", ROBOTS, ids=lambda p: p.stem)
def test_size_estimate_within_1_5_of_the_written_map(robot_file, tmp_path):
    robot = load_robot(robot_file)
    out = tmp_path / "map.areas.h5"
    result = CliRunner().invoke(
        main, ["areas", str(robot_file), "-o", str(out), "-j", "1"], catch_exceptions=False
    )
    assert result.exit_code == 0, result.output
    estimate = estimate_output_bytes(read_map(out).shape, robot.n)  # wrapped axes: one point less
    size = out.stat().st_size
    assert size / 1.5 <= estimate <= 1.5 * size, (estimate, size)
    assert f"(about {format_bytes(estimate)})" in result.stderr  # the printed estimate
