"""``RPMAP_*`` environment defaults of options and ``-v`` logging on stderr."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from rpmap.cli import main

PLANAR_4RR = Path(__file__).resolve().parent.parent / "robots" / "planar_4rr.yaml"
SMALL = ["--grid", "x=0.1:0.4:4", "--grid", "y=0.1:0.4:4"]


def areas(tmp_path, *extra, env=None):
    args = [*extra, "areas", str(PLANAR_4RR), *SMALL, "-o", str(tmp_path / "a.h5")]
    result = CliRunner(env=env).invoke(main, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result


def test_environment_gives_option_defaults(tmp_path):
    assert ", 2 jobs," in areas(tmp_path).stderr  # the default
    assert ", 1 jobs," in areas(tmp_path, env={"RPMAP_AREAS_JOBS": "1"}).stderr
    # a flag from the environment, and the command line still wins over it
    quiet = areas(tmp_path, env={"RPMAP_AREAS_QUIET": "1"})
    assert quiet.stderr == ""
    assert ", 3 jobs," in CliRunner(env={"RPMAP_AREAS_JOBS": "1"}).invoke(
        main, ["areas", str(PLANAR_4RR), *SMALL, "-j", "3", "-o", str(tmp_path / "b.h5")]
    ).stderr


def test_verbose_logs_info_to_stderr_only(tmp_path):
    quiet = areas(tmp_path)
    assert "INFO" not in quiet.stderr
    loud = areas(tmp_path, "-v")
    assert "rpmap: INFO rpmap.jobs.areas: map planar_4rr: engine nullspace" in loud.stderr
    assert f"rpmap: INFO rpmap.jobs.areas: wrote {tmp_path / 'a.h5'}" in loud.stderr
    assert "INFO" not in loud.stdout
