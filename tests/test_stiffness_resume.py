"""``rpmap stiffness control -o`` through the chunk runner and its work file: the same file for
any ``-j``, a SIGKILL'd run continued with ``--resume`` equal to an uninterrupted one, and a
resume of another definition refused in one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.io.stiffness import read_stiffness_file, write_stiffness_study
from rpmap.jobs.stiffness import study_stiffness_file
from rpmap.robot import load_robot
from rpmap.stiffness.study import grid_poses, run_control_study
from tests.conftest import killed_mid_run
from tests.test_cli_capacity import assert_same_capacity_files

ROOT = Path(__file__).resolve().parent.parent
PLANAR_4RR = ROOT / "robots" / "planar_4rr.yaml"
GRID = ["x=0:0.5:9", "y=0:0.5:8"]  # 4 corners out of reach: NaN results
# max-directional with K_S along 3 directions: every optional dataset but the sweep
STUDY = ["--task", "max-directional", "--load", "4,4", "--direction", "1,2", "--directions", "3"]
KILL_GRID = ["--grid", "x=0:0.5:31", "--grid", "y=0:0.5:31"]  # 61 chunks of 16 poses


def invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def _grid_args(grid):
    return [part for g in grid for part in ("--grid", g)]


def test_two_jobs_write_the_same_file_as_one_and_as_the_whole_study(tmp_path):
    args = ["stiffness", "control", PLANAR_4RR, *STUDY, *_grid_args(GRID)]
    args += ["--chunk-size", "5", "--report-gear-scale", "10", "-q"]  # 15 chunks: workers run
    one, two = tmp_path / "one.h5", tmp_path / "two.h5"
    r1 = invoke([*args, "-j", "1", "-o", one])
    assert r1.exit_code == 0, r1.output
    r2 = invoke([*args, "-j", "2", "-o", two])
    assert r2.exit_code == 0, r2.output
    assert r1.output.replace(str(one), "OUT") == r2.output.replace(str(two), "OUT")
    assert_same_capacity_files(one, two)
    assert not Path(f"{one}.partial").exists() and not Path(f"{one}.tmp").exists()
    # the file of the study of all poses at once, held in memory and written in one go
    robot = load_robot(PLANAR_4RR)
    options = {"load": np.array([4.0, 4.0]), "direction": np.array([1.0, 2.0]), "n_directions": 3}
    whole = run_control_study(robot, "max-directional", grid_poses(robot, GRID), **options)
    assert 10 < whole.result.solved.sum() < whole.result.status.size
    reference = tmp_path / "whole.h5"
    summary = "\n".join(whole.summary_lines(robot, 10.0))
    write_stiffness_study(reference, whole, robot, str(PLANAR_4RR), "", summary)
    assert_same_capacity_files(one, reference)
    f = read_stiffness_file(one)
    assert f.data["directional/K_S"].shape == (72, 3) and f.attrs["summary"] == summary
    np.testing.assert_array_equal(f.data["result/status"], whole.result.status)


def test_the_library_call_returns_the_summary_of_the_whole_study(tmp_path):
    robot = load_robot(PLANAR_4RR)
    poses = grid_poses(robot, GRID)
    whole = run_control_study(robot, "isotropic", poses, load=np.array([1.0, 0.0]))
    out = tmp_path / "iso.h5"
    got = study_stiffness_file(
        out, robot, "isotropic", poses, n_jobs=1, chunk_size=7, load=np.array([1.0, 0.0])
    )
    assert got.record() == whole.summary_record()
    assert got.lines() == whole.summary_lines(robot)
    assert read_stiffness_file(out).attrs["summary"] == "\n".join(got.lines())


def _control_command(out: Path, *extra: str, grid: list[str] = KILL_GRID) -> list[str]:
    return [
        sys.executable, "-m", "rpmap", "stiffness", "control", str(PLANAR_4RR), "--task",
        "max-k11", "--load", "4,4", *grid, "--chunk-size", "16", "-j", "1", "-q",
        "-o", str(out), *extra,
    ]  # fmt: skip


def _one_error_line(result, *words: str) -> None:
    lines = result.output.strip().splitlines()
    assert result.exit_code == 2 and len(lines) == 1, result.output
    assert lines[0].startswith("rpmap: error:") and "Traceback" not in result.output
    for word in words:
        assert word in lines[0], lines[0]


def test_sigkill_then_resume_equals_an_uninterrupted_run_and_another_definition_is_refused(
    tmp_path,
):
    out = tmp_path / "killed.stiffness.h5"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # the subprocess imports this checkout
    work = killed_mid_run(_control_command(out), out, read_stiffness_file, cwd=ROOT, env=env)
    # another definition is refused in one line, the work file left as it was
    before = work.read_bytes()
    other_grid = ["--grid", "x=0:0.5:30", "--grid", "y=0:0.5:31"]
    for args in (
        _control_command(out, "--resume", "--load", "4,5"),
        _control_command(out, "--resume", "--chunk-size", "8"),
        _control_command(out, "--resume", "--T-max", "5"),
        _control_command(out, "--resume", grid=other_grid),
    ):
        _one_error_line(CliRunner().invoke(main, args[3:]), str(work), "different")
    assert work.read_bytes() == before
    # the same one finishes the work file, in worker processes this time
    resumed = subprocess.run(
        _control_command(out, "--resume", "-j", "2"), capture_output=True, cwd=ROOT, env=env
    )
    assert resumed.returncode == 0, resumed.stderr
    assert out.exists() and not work.exists() and not Path(f"{out}.tmp").exists()
    fresh = tmp_path / "fresh.stiffness.h5"
    assert invoke(_control_command(fresh)[3:]).exit_code == 0
    assert_same_capacity_files(out, fresh)
    assert read_stiffness_file(out).attrs["complete"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a pseudo-terminal for stderr")
def test_progress_bar_on_a_terminal_unless_quiet(tmp_path):
    import fcntl
    import pty
    import struct
    import termios

    def stderr_on_a_terminal(args: list[str]) -> str:
        master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=slave, cwd=ROOT,
            env=env,
        )  # fmt: skip
        os.close(slave)
        out = b""
        while True:
            try:
                block = os.read(master, 65536)
            except OSError:  # the other end closed
                break
            if not block:
                break
            out += block
        os.close(master)
        assert proc.wait() == 0
        return out.decode(errors="replace")

    grid = ["--grid", "x=0:0.5:11", "--grid", "y=0:0.5:11"]  # 121 poses: 8 chunks of 16
    quiet = _control_command(tmp_path / "a.h5", grid=grid)
    assert "-q" in quiet
    shown = stderr_on_a_terminal([a for a in quiet if a != "-q"])
    assert "planar_4rr stiffness max-k11" in shown and "8/8" in shown
    assert stderr_on_a_terminal(quiet).strip() == ""

    args = ["stiffness", "control", str(PLANAR_4RR), "--task", "max-k11", "--load", "4,4"]
    args += _grid_args(GRID)
    _one_error_line(CliRunner().invoke(main, [*args, "--resume"]), "--resume needs -o")
    out = tmp_path / "none.h5"
    result = CliRunner().invoke(main, [*args, "--resume", "-o", str(out)])
    _one_error_line(result, "nothing to resume")
    assert not out.exists() and not Path(f"{out}.partial").exists()
