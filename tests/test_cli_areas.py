"""``rpmap areas`` / ``export`` / ``compare`` end to end through click's CliRunner."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.io.areas import partial_path, read_map

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
PLANAR_4RR = ROBOTS / "planar_4rr.yaml"
SMALL = ["--grid", "x=-0.1:0.6:12", "--grid", "y=-0.1:0.6:11"]


def invoke(args, cwd=None):
    runner = CliRunner()
    if cwd is None:
        return runner.invoke(main, [str(a) for a in args], catch_exceptions=False)
    import contextlib
    import tempfile

    # a fresh folder inside cwd, as the deprecated CliRunner.isolated_filesystem(temp_dir=cwd) did
    with contextlib.chdir(tempfile.mkdtemp(dir=cwd)):
        return runner.invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "small.areas.h5"
    result = invoke(["areas", PLANAR_4RR, *SMALL, "-o", out, "-q", "-j", "1", "--chunk-size", "17"])
    assert result.exit_code == 0, result.output
    return out, result.output


def test_areas_writes_map_and_summary(small_map):
    out, output = small_map
    assert "rank" in output and "coverage" in output
    mf = read_map(out)
    assert mf.shape == (12, 11) and mf.n == 4
    assert mf.attrs["engine"] == "nullspace"
    assert "areas" in mf.attrs["command"]
    # the summary's best sign vector is the first ranked one
    best = mf.sign_strings[mf.rank[0]]
    table_lines = [ln for ln in output.splitlines() if ln[:4].strip() == "1"]
    assert table_lines and table_lines[0].split()[1] == best
    # the nullspace map agrees with the LP engine (independent oracle via HiGHS)
    out_lp = out.with_name("small.lp.areas.h5")
    result = invoke(["areas", PLANAR_4RR, *SMALL, "--engine", "lp", "-o", out_lp, "-q", "-j", "1"])
    assert result.exit_code == 0, result.output
    result = invoke(["compare", out, out_lp])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("same")


def test_default_output_name(tmp_path):
    result = invoke(
        ["areas", PLANAR_4RR, "--grid", "x=0:0.5:3", "--grid", "y=0:0.5:3", "-q"], cwd=tmp_path
    )
    assert result.exit_code == 0, result.output
    assert list(tmp_path.rglob("planar_4rr.areas.h5"))


def test_export_csv(small_map, tmp_path):
    out, _ = small_map
    csv_path = tmp_path / "map.csv"
    result = invoke(["export", out, "-o", csv_path])
    assert result.exit_code == 0, result.output
    rows = list(csv.reader(io.StringIO(csv_path.read_text())))
    assert rows[0] == ["x", "y", "reachable", "singular", "good", "undecided"]
    mf = read_map(out)
    assert len(rows) == 1 + 12 * 11
    for flat, row in enumerate(rows[1:]):
        i, j = np.unravel_index(flat, mf.shape)
        assert float(row[0]) == mf.axes[0][1][i] and float(row[1]) == mf.axes[1][1][j]
        assert row[2] == str(int(mf.reachable[i, j]))
        good = set(row[4].split())
        expected = {mf.sign_strings[k] for k in range(mf.n_signs) if mf.good(k)[i, j]}
        assert good == expected


def test_compare_detects_differences(small_map, tmp_path):
    out, _ = small_map
    other = tmp_path / "other.areas.h5"
    other.write_bytes(out.read_bytes())
    with h5py.File(other, "r+") as f:
        good = f["result/good"][()]
        good[5, 0] ^= 0b1
        f["result/good"][...] = good
    result = invoke(["compare", out, other])
    assert result.exit_code == 1
    assert "differ at 1 of 132 poses" in result.output
    coarse = tmp_path / "coarse.areas.h5"
    invoke(["areas", PLANAR_4RR, "--grid", "x=0:0.5:3", "--grid", "y=0:0.5:3", "-q", "-o", coarse])
    result = invoke(["compare", out, coarse])
    assert result.exit_code == 1 and "different grids" in result.output
    result = invoke(["compare", out, tmp_path / "missing.h5"])
    assert result.exit_code == 2 and "no such file" in result.output


def test_bad_grid_is_one_line_error(tmp_path):
    result = invoke(["areas", PLANAR_4RR, "--grid", "q=0:1:3", "-o", tmp_path / "x.h5"])
    assert result.exit_code == 2
    assert "unknown coordinate 'q'" in result.output
    assert "Traceback" not in result.output


def test_interrupt_then_resume_via_cli(small_map, tmp_path, monkeypatch):
    out, _ = small_map
    again = tmp_path / "again.areas.h5"
    args = ["areas", PLANAR_4RR, *SMALL, "-q", "--chunk-size", "17", "-o", again]
    result = invoke([*args, "--resume"])
    assert result.exit_code == 2 and "nothing to resume" in result.output

    import rpmap.jobs.areas

    real = rpmap.jobs.areas.CompiledEvaluate.__call__
    calls = []

    def interrupted(self, robot, poses):
        calls.append(len(poses))
        if len(calls) > 3:
            raise KeyboardInterrupt
        return real(self, robot, poses)

    monkeypatch.setattr(rpmap.jobs.areas.CompiledEvaluate, "__call__", interrupted)
    result = invoke([*args, "-j", "1"])  # -j 1 runs in this process, so the patch applies
    assert result.exit_code == 130 and "--resume" in result.output
    assert partial_path(again).exists() and not again.exists()
    result = invoke(["compare", out, again])
    assert result.exit_code == 2 and "not completed" in result.output
    monkeypatch.setattr(rpmap.jobs.areas.CompiledEvaluate, "__call__", real)
    result = invoke(["areas", PLANAR_4RR, *SMALL, "-q", "-j", "2", "-o", again, "--resume"])
    assert result.exit_code == 0, result.output
    assert not partial_path(again).exists()
    assert invoke(["compare", out, again]).exit_code == 0
    with h5py.File(again, "r") as f:
        assert f.attrs["chunk_size"] == 17  # taken from the work file


def test_numpy_reference_gives_the_same_map(small_map, tmp_path):
    """--numpy (the pure-numpy reference code) and the compiled kernels: the same map."""
    out, output = small_map
    reference = tmp_path / "numpy.areas.h5"
    result = invoke(["areas", PLANAR_4RR, *SMALL, "-o", reference, "-q", "-j", "2", "--numpy"])
    assert result.exit_code == 0, result.output
    assert result.output == output  # the same summary table
    assert invoke(["compare", out, reference]).exit_code == 0
    a, b = read_map(out), read_map(reference)
    assert np.array_equal(a.reachable, b.reachable) and np.array_equal(a.singular, b.singular)
    assert np.allclose(a.conditioning, b.conditioning, rtol=1e-9, atol=0)
