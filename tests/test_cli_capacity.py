"""``rpmap capacity`` and ``rpmap plot capacity`` end to end, and the capacity file format."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.capacity import LoadSet, capacity_margin
from rpmap.cli import main
from rpmap.errors import ResultFileError
from rpmap.grid import build_axes, poses_of_chunk
from rpmap.io.capacity import read_capacity
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.signs import sign_matrix
from tests.conftest import killed_mid_run, resolve_references

ROOT = Path(__file__).resolve().parent.parent
PLANAR_3RR = ROOT / "robots" / "planar_3rr.yaml"
CROSSHEAD = ROOT / "robots" / "crosshead.yaml"
SMALL = ["--grid", "x=-0.45:0.45:7", "--grid", "y=-0.45:0.45:6"]


def invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def planar_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("cap") / "p.capacity.h5"
    r = invoke(
        [
            "capacity",
            PLANAR_3RR,
            *SMALL,
            "--t-max",
            "10",
            "--load",
            "1,0.5",
            "--load-box",
            "0.2",
            "-q",
            "--chunk-size",
            "5",
            "-o",
            out,
        ]
    )
    assert r.exit_code == 0, r.output
    assert "best margin" in r.output
    return out


def test_file_matches_library(planar_file):
    robot = load_robot(PLANAR_3RR)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, SMALL[1::2])
    poses = poses_of_chunk(axes, 10**6, 0)
    kin = evaluate_kinematics(robot, poses, hessians=False)
    cf = read_capacity(planar_file)
    assert cf.shape == (7, 6) and cf.n == 3 and cf.m == 2 and cf.unit == "N"
    assert cf.load == {"F": [1.0, 0.5], "ball": 0.0, "box": [0.2, 0.2]}
    tested = (cf.reachable & ~cf.singular).reshape(-1)
    np.testing.assert_array_equal(cf.reachable.reshape(-1), kin.reachable)
    assert 0 < tested.sum() < tested.size  # the corners are out of reach
    expected = capacity_margin(
        kin.jacobian[tested],
        sign_matrix(3),
        robot.T_min,
        np.full(3, 10.0),
        LoadSet(F=[1.0, 0.5], box=[0.2, 0.2]),
    )
    for k in range(8):
        got = cf.margin(k).reshape(-1)
        assert np.all(np.isnan(got[~tested]))
        np.testing.assert_allclose(got[tested], expected[:, k], rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(cf.best_sign.reshape(-1)[tested], expected.argmax(axis=1))
    np.testing.assert_allclose(
        cf.best_margin.reshape(-1)[tested], expected.max(axis=1), rtol=1e-6, atol=1e-6
    )
    assert np.all(cf.best_sign.reshape(-1)[~tested] == -1)
    with h5py.File(planar_file) as f:
        assert f.attrs["format"] == "rpmap-capacity" and bool(f.attrs["complete"])
        assert f["capacity/margin"].dtype == np.float32 and f["capacity/margin"].shape == (42, 8)
        assert json.loads(f["capacity/margin"].attrs["load"])["F"] == [1.0, 0.5]
        np.testing.assert_array_equal(f["capacity/margin"].attrs["weights"], [1.0, 1.0])
        assert f["grid/x"].attrs["unit"] == "m"


def test_chunk_size_does_not_change_results(planar_file, tmp_path):
    out = tmp_path / "whole.h5"
    r = invoke(
        [
            "capacity",
            PLANAR_3RR,
            *SMALL,
            "--t-max",
            "10",
            "--load",
            "1,0.5",
            "--load-box",
            "0.2",
            "-q",
            "-o",
            out,
        ]
    )
    assert r.exit_code == 0
    with h5py.File(planar_file) as a, h5py.File(out) as b:
        for name in (
            "capacity/margin",
            "capacity/best_sign",
            "capacity/best_margin",
            "poses/reachable",
        ):
            np.testing.assert_array_equal(a[name][()], b[name][()])


@pytest.mark.parametrize("sign", ["best", "+-+", "3"])
def test_plot_capacity(planar_file, tmp_path, sign):
    out = tmp_path / f"cap_{sign}.png"
    r = invoke(["plot", "capacity", planar_file, "--sign", sign, "-o", out])
    assert r.exit_code == 0, r.output
    assert out.stat().st_size > 1000


def test_plot_capacity_slices_a_3d_grid(tmp_path):
    out = tmp_path / "c.h5"
    r = invoke(
        [
            "capacity",
            CROSSHEAD,
            "--grid",
            "x=0.1:0.5:4",
            "--grid",
            "y=0.1:0.5:3",
            "--grid",
            "psi=-30:30:3",
            "--weights",
            "1,1,10",
            "--t-max",
            "5",
            "-o",
            out,
        ]
    )
    assert r.exit_code == 0, r.output
    assert read_capacity(out).unit.startswith("weighted")
    for extra in ([], ["--at", "psi_deg=30"], ["--at", "x=0.3", "--at", "y=0.3"]):
        fig = tmp_path / "c.svg"
        r = invoke(["plot", "capacity", out, *extra, "-o", fig])
        assert r.exit_code == 0, r.output
    r = invoke(["plot", "capacity", out, "--at", "z=1", "-o", tmp_path / "z.png"])
    assert r.exit_code == 2 and "unknown axis" in r.output


def test_user_errors_are_one_line(tmp_path, planar_file):
    r = invoke(["capacity", PLANAR_3RR, *SMALL, "--load", "1,2,3", "-o", tmp_path / "x.h5"])
    assert r.exit_code == 2 and "--load" in r.output
    r = invoke(["capacity", PLANAR_3RR, *SMALL, "--weights", "1,-1", "-o", tmp_path / "x.h5"])
    assert r.exit_code == 2 and "--weights" in r.output
    r = invoke(["plot", "capacity", planar_file, "--sign", "++", "-o", tmp_path / "x.png"])
    assert r.exit_code == 2
    r = invoke(["plot", "capacity", tmp_path / "missing.h5", "-o", tmp_path / "x.png"])
    assert r.exit_code == 2 and "no such file" in r.output


def test_read_capacity_refuses_foreign_and_areas_without_capacity(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(ResultFileError, match="not an rpmap capacity"):
        read_capacity(foreign)
    areas = tmp_path / "a.h5"
    r = invoke(["areas", PLANAR_3RR, *SMALL, "-q", "-j", "1", "-o", areas])
    assert r.exit_code == 0, r.output
    with pytest.raises(ResultFileError, match="no capacity results"):
        read_capacity(areas)


def test_capacity_group_in_an_areas_map_agrees_with_its_good_bits(tmp_path):
    """What ``rpmap areas --capacity`` will store: /capacity beside the map, readable by
    read_capacity; at no load, margin > 0 exactly where the map says good."""
    from rpmap.capacity import capacity_for_chunk, margin_unit
    from rpmap.io.areas import read_map
    from rpmap.io.capacity import create_capacity_group, write_capacity_rows

    areas = tmp_path / "a.h5"
    grid = ["--grid", "x=-0.4:0.4:17", "--grid", "y=-0.4:0.4:15"]
    r = invoke(["areas", PLANAR_3RR, *grid, "-q", "-j", "1", "-o", areas])
    assert r.exit_code == 0, r.output
    robot = load_robot(PLANAR_3RR)
    mf = read_map(areas)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, grid[1::2])
    kin = evaluate_kinematics(robot, poses_of_chunk(axes, 10**6, 0), hessians=False)
    tested = (mf.reachable & ~mf.singular).reshape(-1)
    chunk = capacity_for_chunk(robot, kin.jacobian, mf.sign_matrix, tested=tested)
    with h5py.File(areas, "a") as f:
        create_capacity_group(
            f,
            tested.size,
            mf.n_signs,
            {
                "unit": margin_unit(robot.angular),
                "weights": np.ones(2),
                "load": LoadSet().as_attrs(),
            },
        )
        write_capacity_rows(f, 0, chunk)
    cf = read_capacity(areas)
    assert cf.format == "rpmap-areas" and cf.shape == mf.shape
    for k in range(mf.n_signs):
        margin = cf.margin(k)
        good = mf.good(k)
        clear = (mf.reachable & ~mf.singular) & (np.abs(margin) > 1e-6)
        np.testing.assert_array_equal(good[clear], margin[clear] > 0)
    some_good = np.any([mf.good(k) for k in range(mf.n_signs)], axis=0)
    t = mf.reachable & ~mf.singular
    np.testing.assert_array_equal(some_good[t], cf.best_margin[t] > 0)


def test_areas_with_capacity_stores_margins_that_agree_with_the_good_bits(tmp_path):
    """``rpmap areas --capacity``: margin > 0 at no load exactly where the sign vector is good,
    and a resumed run with another --load is refused."""
    from rpmap.io.areas import read_map

    robot = Path(__file__).resolve().parent.parent / "robots" / "planar_3rr.yaml"
    out = tmp_path / "m.h5"
    args = ["areas", str(robot), "--grid", "x=-0.3:0.3:9", "--grid", "y=-0.3:0.3:9", "-o", str(out)]
    result = CliRunner().invoke(main, [*args, "--capacity", "-q", "-j", "1"])
    assert result.exit_code == 0, result.output
    mf, cf = read_map(out), read_capacity(out)
    tested = mf.reachable & ~mf.singular
    for k in range(mf.n_signs):
        margin = cf.margin(k)
        assert np.array_equal(mf.good(k)[tested], margin[tested] > 0)
    refused = CliRunner().invoke(main, [*args, "--load", "1,2", "-q"])
    assert refused.exit_code == 2 and "--capacity" in refused.output


# ------------------------------------------------------------------------------------------------
# the chunk runner: -j independence, kill and --resume

KILL_GRID = ["--grid", "x=0.1:0.5:41", "--grid", "y=0.1:0.5:41", "--grid", "psi=-20:20:5"]


def datasets_and_attrs(path: Path) -> tuple[dict[str, np.ndarray], dict[str, object]]:
    """Every dataset's values (object strings as str) and the root attrs but the volatile ones."""
    data: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                data[name] = np.asarray(obj.asstr()[()] if obj.dtype.kind == "O" else obj[()])
                for key, value in obj.attrs.items():
                    # dimension-scale attrs hold object references: compare what they point to
                    resolved = resolve_references(f, value)
                    data[f"{name}@{key}"] = (
                        np.asarray(resolved, dtype=object)
                        if isinstance(resolved, list)
                        else np.asarray(value)
                    )

        f.visititems(visit)
        attrs = {
            k: np.asarray(v).tolist()
            for k, v in f.attrs.items()
            if k not in ("started", "created", "finished", "command")
        }
    return data, attrs


def assert_same_capacity_files(a: Path, b: Path) -> None:
    data_a, attrs_a = datasets_and_attrs(a)
    data_b, attrs_b = datasets_and_attrs(b)
    assert sorted(data_a) == sorted(data_b)
    for name, value in data_a.items():
        other = data_b[name]
        assert value.dtype == other.dtype and value.shape == other.shape, name
        if value.dtype.kind == "f":
            assert np.array_equal(value, other, equal_nan=True), name
        else:
            assert np.array_equal(value, other), name
    assert attrs_a == attrs_b


def test_two_jobs_write_the_same_file_as_one(tmp_path):
    args = ["capacity", CROSSHEAD, "--grid", "x=0.1:0.5:9", "--grid", "y=0.1:0.5:7"]
    args += ["--grid", "psi=-20:20:3", "--load", "0,-20,0", "--chunk-size", "7", "-q"]
    one, two = tmp_path / "one.h5", tmp_path / "two.h5"
    assert invoke([*args, "-j", "1", "-o", one]).exit_code == 0
    assert invoke([*args, "-j", "2", "-o", two]).exit_code == 0
    assert_same_capacity_files(one, two)
    cf = read_capacity(two)
    assert np.isfinite(cf.best_margin).sum() > 0 and cf.attrs["chunk_size"] == 7


def _capacity_command(out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "rpmap", "capacity", str(CROSSHEAD), *KILL_GRID, "--load", "0,-20,0",
        "--chunk-size", "64", "-j", "1", "-q", "-o", str(out), *extra,
    ]


def test_sigkill_leaves_no_accepted_file_and_resume_equals_an_uninterrupted_run(tmp_path):
    out = tmp_path / "killed.capacity.h5"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # the subprocess imports this checkout
    work = killed_mid_run(_capacity_command(out), out, read_capacity, cwd=ROOT, env=env)
    result = CliRunner().invoke(main, ["plot", "capacity", str(out), "-o", str(tmp_path / "k.png")])
    assert result.exit_code == 2 and "not completed" in result.output
    # another definition is refused; the same one finishes the work file
    differs = CliRunner().invoke(main, [str(a) for a in _capacity_command(out, "--resume")[3:]]
                                 + ["--load", "0,-30,0"])
    assert differs.exit_code == 2 and "different" in differs.output
    resumed = subprocess.run(
        _capacity_command(out, "--resume", "-j", "2"), capture_output=True, cwd=ROOT, env=env
    )
    assert resumed.returncode == 0, resumed.stderr
    assert out.exists() and not work.exists()
    fresh = tmp_path / "fresh.capacity.h5"
    assert invoke(_capacity_command(fresh)[3:]).exit_code == 0
    assert_same_capacity_files(out, fresh)
    with h5py.File(out, "r") as f:
        assert "work" not in f and "work_definition" not in f.attrs


def test_resume_without_a_work_file_is_one_line(tmp_path):
    out = tmp_path / "none.capacity.h5"
    result = CliRunner().invoke(main, ["capacity", str(PLANAR_3RR), *SMALL, "-o", str(out),
                                       "--resume", "-q"])
    assert result.exit_code == 2 and "nothing to resume" in result.output
