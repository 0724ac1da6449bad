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


def test_time_estimate_counts_worker_start_and_the_work_of_the_exact_methods():
    """The cost model's terms (rpmap.jobs.cost; its figures: benchmarks/bench_estimates.py):
    worker processes cost a start-up that threads do not, and per pose an engine outside the
    compiled kernels (n - m > 2) costs the work of its vertex or facet method."""
    from rpmap.feasibility import make_engine
    from rpmap.feasibility.nullspace import NullspaceEngine
    from rpmap.jobs.cost import STARTUP_SECONDS, estimate_seconds, worker_start_seconds

    engine = NullspaceEngine()
    threads = estimate_seconds(engine, 1000, 8, 6, jobs=2)  # r = 2: compiled, in threads
    assert threads == STARTUP_SECONDS + 1000 * engine.seconds_per_pose(8, 6) / 2
    for other in (
        estimate_seconds(engine, 1000, 8, 6, jobs=2, capacity=True),
        estimate_seconds(engine, 1000, 8, 6, jobs=2, compiled=False),
        estimate_seconds(engine, 1000, 5, 2, jobs=2),  # r = 3: numpy, in processes
        estimate_seconds(make_engine("lp"), 1000, 8, 6, jobs=2),
    ):
        assert other >= threads + worker_start_seconds()
    one_job = estimate_seconds(engine, 1000, 5, 2, jobs=1)  # tasks in this process
    assert one_job == STARTUP_SECONDS + 1000 * engine.seconds_per_pose(5, 2)
    per_pose = [engine.seconds_per_pose(n, m) for n, m in [(8, 6), (5, 2), (7, 4), (10, 7)]]
    assert per_pose == sorted(per_pose)  # more vertices or facets, more time
