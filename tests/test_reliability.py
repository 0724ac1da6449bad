"""Reliability through the command line (issue 7): degenerate robots and grids, corrupt and foreign
files, an interrupted (SIGKILL'd) run and its --resume, determinism of the map files.

Every user error must be one line on stderr and exit status 2; never a traceback or exit 1
(``rpmap compare`` alone uses 1, for "the maps differ").
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.optimize import linprog

from rpmap.cli import main
from rpmap.errors import ResultFileError
from rpmap.io.areas import read_map
from tests.conftest import killed_mid_run, resolve_references

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "robots"
CONFIGS = ROOT / "configs"
PLANAR_3RR = ROBOTS / "planar_3rr.yaml"
CROSSHEAD = ROBOTS / "crosshead.yaml"
SMALL_3RR = ["--grid", "x=-0.2:0.2:9", "--grid", "y=-0.2:0.2:9"]
# an interrupted map: ~370 000 poses, 1 435 chunks of 256 — a few seconds on one core
KILL_GRID = ["--grid", "x=0.1:0.5:101", "--grid", "y=0.1:0.5:101", "--chunk-size", "256"]
VOLATILE_ATTRS = {"started", "finished"}


def invoke(args, cwd: Path | None = None):
    runner = CliRunner()
    argv = [str(a) for a in args]
    if cwd is None:
        return runner.invoke(main, argv)
    old = Path.cwd()
    os.chdir(cwd)
    try:
        return runner.invoke(main, argv)
    finally:
        os.chdir(old)


def assert_one_line_error(result) -> None:
    """Exit 2, one line starting with 'rpmap: error:', no traceback."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("rpmap: error:"), result.output
    assert "Traceback" not in result.output


def write_robot(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def ring_robot(n: int, kind: str = "spatial") -> str:
    """n telescopic legs on a ring (spatial platform, 6 DOF), drives T_min 1e-3, T_max 100."""
    legs = []
    for k in range(n):
        a = 2 * np.pi * k / n
        b = a + (0.5 if k % 2 == 0 else -0.5)
        legs.append(
            f"  - {{kind: telescopic, base: [{0.5 * np.cos(a):.9f}, {0.5 * np.sin(a):.9f}, 0.0], "
            f"anchor: [{0.2 * np.cos(b):.9f}, {0.2 * np.sin(b):.9f}, 0.0], stroke: [0.2, 1.2]}}"
        )
    return (
        f"name: ring{n}\nplatform:\n  kind: {kind}\ndrives:\n  T_min: 1.0e-3\n  T_max: 100\n"
        "legs:\n" + "\n".join(legs) + "\nworkspace:\n  x: [0, 0, 1]\n  y: [-0.05, 0.05, 2]\n"
        "  z: [0.5, 0.5, 1]\n  roll_deg: [0, 0, 1]\n  pitch_deg: [0, 0, 1]\n  yaw_deg: [0, 0, 1]\n"
    )


COINCIDENT = """name: coincident
platform:
  kind: point2d
drives:
  T_min: 1.0e-3
  T_max: 10
legs:
  - {kind: rotary, base: [0.0, 0.0], l1: 0.5, l2: 0.5, branch: 1}
  - {kind: rotary, base: [0.0, 0.0], l1: 0.5, l2: 0.5, branch: 1}
  - {kind: rotary, base: [0.0, 0.0], l1: 0.5, l2: 0.5, branch: 1}
workspace:
  x: [0.1, 0.5, 5]
  y: [0.1, 0.5, 5]
"""


def anti_backlash_oracle(J: np.ndarray, s: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Independent LP: ∃ T_as with J⁺ᵀ D(s) T_as = 0 and lo ≤ T_as ≤ hi."""
    n = J.shape[0]
    res = linprog(
        np.zeros(n),
        A_eq=J.T * s[None, :],
        b_eq=np.zeros(J.shape[1]),
        bounds=list(zip(lo, hi, strict=True)),
        method="highs",
    )
    assert res.status in (0, 2), res.message
    return res.status == 0


# ------------------------------------------------------------------------------------------------
# degenerate robots and grids


def test_every_pose_unreachable_gives_an_empty_map_and_exit_2(tmp_path):
    # The summary and the (empty) map are written; the command then says nothing was tested.
    out = tmp_path / "far.h5"
    result = invoke(
        ["areas", PLANAR_3RR, "--grid", "x=5:6:3", "--grid", "y=5:6:3", "-o", out, "-q", "-j", "1"]
    )
    assert result.exit_code == 2, result.output
    assert "reachable: 0" in result.output and "tested: 0" in result.output
    assert "no pose of the grid is reachable and non-singular" in result.output
    mf = read_map(out)
    assert mf.n_tested == 0 and not mf.reachable.any() and mf.good_bits.sum() == 0
    # consumers of the empty map: a clear refusal or an honest empty answer, never a traceback
    assert_one_line_error(invoke(["plot", "areas", out, "-o", tmp_path / "e.png"]))
    result = invoke(["export", out])
    assert result.exit_code == 0 and len(result.output.splitlines()) == 1 + 9
    assert invoke(["compare", out, out]).exit_code == 0


@pytest.mark.parametrize("engine", ["nullspace", "lp", "qp"])
def test_coincident_base_points_are_singular_everywhere(tmp_path, engine):
    robot = write_robot(tmp_path / "coincident.yaml", COINCIDENT)
    out = tmp_path / f"c_{engine}.h5"
    result = invoke(["areas", robot, "--engine", engine, "-o", out, "-q", "-j", "1"])
    assert result.exit_code == 2, result.output  # nothing could be tested: said, not hidden
    mf = read_map(out)
    # three identical legs: J⁺ has rank 1 < m = 2 at every reachable pose
    assert mf.reachable.any() and np.array_equal(mf.singular, mf.reachable)
    assert mf.n_tested == 0 and mf.good_bits.sum() == 0
    assert "tested: 0" in result.output


def test_every_pose_singular_by_threshold(tmp_path):
    out = tmp_path / "s.h5"
    result = invoke(
        ["areas", PLANAR_3RR, *SMALL_3RR, "--singular-threshold", "1.0", "-o", out, "-q"]
        + ["-j", "1"]
    )
    mf = read_map(out)
    assert result.exit_code == (0 if mf.n_tested else 2), result.output
    # σ_min/σ_max < 1 unless J⁺ is isotropic: (almost) every reachable pose is singular
    assert mf.n_tested == int(np.count_nonzero(mf.reachable & ~mf.singular))
    assert mf.n_tested <= 1
    assert_one_line_error(invoke(["areas", PLANAR_3RR, "--singular-threshold", "nan", "-q"]))
    assert_one_line_error(invoke(["areas", PLANAR_3RR, "--singular-threshold", "-1", "-q"]))


def test_grid_of_one_point_against_an_lp_oracle(tmp_path):
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot

    out = tmp_path / "one.h5"
    result = invoke(
        ["areas", PLANAR_3RR, "--grid", "x=0.05:0.05:1", "--grid", "y=-0.1:-0.1:1"]
        + ["-o", out, "-q", "-j", "1"]
    )
    assert result.exit_code == 0, result.output
    mf = read_map(out)
    assert mf.shape == (1, 1) and mf.n_tested == 1
    robot = load_robot(PLANAR_3RR)
    J = evaluate_kinematics(robot, np.array([[0.05, -0.1]])).jacobian[0]
    lo = np.asarray(robot.T_min, dtype=float)
    hi = np.asarray(robot.T_max, dtype=float)
    for k in range(mf.n_signs):
        assert bool(mf.good(k)[0, 0]) == anti_backlash_oracle(J, mf.sign_matrix[k], lo, hi), k


def test_n_equals_m_plus_one_engines_agree(tmp_path):
    outs = []
    for engine in ("nullspace", "lp"):
        out = tmp_path / f"{engine}.h5"
        result = invoke(
            ["areas", PLANAR_3RR, *SMALL_3RR, "--engine", engine, "-o", out, "-q", "-j", "1"]
        )
        assert result.exit_code == 0, result.output
        outs.append(out)
    result = invoke(["compare", *outs])
    assert result.exit_code == 0 and result.output.startswith("same"), result.output


@pytest.mark.parametrize(
    "grid",
    [
        "x=0.1:0.1:5",  # LO = HI with several points
        "x=0.2:0.1:5",  # reversed
        "x=0:0.1:0",  # no point
        "x=0:0.1:-3",
        "x=0:nan:3",
        "x=0:inf:3",
        "x=0:0.1:2.5",
        "x=0:0.1",
        "q=0:1:3",
        "x=0:0.1:3,y",
    ],
)
def test_bad_grid_options_are_one_line_errors(grid):
    assert_one_line_error(invoke(["areas", PLANAR_3RR, "--grid", grid, "-q", "-o", "never.h5"]))


def test_zero_length_axis(tmp_path):
    out = tmp_path / "z.h5"
    result = invoke(["areas", PLANAR_3RR, "--grid", "x=0.1:0.1:1", "-o", out, "-q", "-j", "1"])
    assert result.exit_code == 0, result.output
    mf = read_map(out)
    assert mf.shape[0] == 1 and mf.axes[0][1].tolist() == [0.1]


def test_n16_nullspace_works_on_a_few_poses(tmp_path):
    """Issue 7: 16 drives (65 536 sign vectors): the nullspace engine must handle a few poses."""
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot

    robot_path = write_robot(tmp_path / "ring16.yaml", ring_robot(16))
    out = tmp_path / "r16.h5"
    start = time.perf_counter()
    result = invoke(["areas", robot_path, "-o", out, "-q", "-j", "1"])
    assert result.exit_code == 0, result.output
    assert time.perf_counter() - start < 60
    mf = read_map(out)
    assert mf.n_signs == 65_536 and mf.n_tested == 2
    robot = load_robot(robot_path)
    poses = np.array([[0.0, -0.05, 0.5, 0, 0, 0], [0.0, 0.05, 0.5, 0, 0, 0]])
    kin = evaluate_kinematics(robot, poses)
    lo, hi = np.asarray(robot.T_min, dtype=float), np.asarray(robot.T_max, dtype=float)
    rng = np.random.default_rng(0)
    for k in rng.choice(mf.n_signs, size=40, replace=False):
        good = mf.good(int(k)).reshape(-1)
        for p in range(2):
            assert good[p] == anti_backlash_oracle(kin.jacobian[p], mf.sign_matrix[k], lo, hi)


def test_n16_qp_engine_refuses_with_an_estimate(tmp_path):
    """Issue 7: the qp engine on 65 536 sign vectors must refuse at once, with a time estimate."""
    robot_path = write_robot(tmp_path / "ring16.yaml", ring_robot(16))
    args = [sys.executable, "-m", "rpmap", "areas", str(robot_path), "--engine", "qp", "-q"]
    args += ["-j", "1", "-o", str(tmp_path / "qp16.h5")]
    try:
        proc = subprocess.run(args, capture_output=True, text=True, timeout=20, cwd=tmp_path)
    except subprocess.TimeoutExpired:
        pytest.fail("rpmap areas --engine qp with n = 16 ran for 20 s instead of refusing")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert any(unit in lines[0] for unit in (" s", "min", " h", "hour", "day"))


# ------------------------------------------------------------------------------------------------
# corrupt and foreign files


@pytest.fixture(scope="module")
def good_map(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("good") / "p3.areas.h5"
    result = invoke(["areas", PLANAR_3RR, *SMALL_3RR, "-o", out, "-q", "-j", "1"])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory, good_map) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bad")
    data = good_map.read_bytes()
    files = {}
    for share in (0.02, 0.3, 0.6, 0.95):
        p = d / f"truncated_{int(100 * share)}.h5"
        p.write_bytes(data[: int(share * len(data))])
        files[p.stem] = p
    foreign = d / "foreign.h5"
    with h5py.File(foreign, "w") as h:
        h["values"] = np.arange(10)
        h.attrs["format"] = "someone-else"
    files["foreign"] = foreign
    plain = d / "plain.h5"
    with h5py.File(plain, "w") as h:
        h["values"] = np.arange(10)
    files["plain"] = plain
    text = d / "notes.h5"
    text.write_text("this is not HDF5\n")
    files["text"] = text
    empty = d / "empty.h5"
    empty.write_bytes(b"")
    files["empty"] = empty
    # an rpmap map with a dataset missing, and one marked incomplete
    damaged = d / "damaged.h5"
    damaged.write_bytes(data)
    with h5py.File(damaged, "r+") as h:
        del h["summary"]
    files["damaged"] = damaged
    incomplete = d / "incomplete.h5"
    incomplete.write_bytes(data)
    with h5py.File(incomplete, "r+") as h:
        h.attrs["complete"] = False
    files["incomplete"] = incomplete
    future = d / "future.h5"
    future.write_bytes(data)
    with h5py.File(future, "r+") as h:
        h.attrs["format_version"] = 99
    files["future"] = future
    files["missing"] = d / "missing.h5"
    return files


BAD = [
    "truncated_2",
    "truncated_30",
    "truncated_60",
    "truncated_95",
    "foreign",
    "plain",
    "text",
    "empty",
    "damaged",
    "incomplete",
    "future",
    "missing",
]


@pytest.mark.parametrize("name", BAD)
def test_bad_map_files_are_refused_in_one_line(tmp_path, bad_files, good_map, name):
    bad = bad_files[name]
    with pytest.raises(ResultFileError):
        read_map(bad)
    for args in (
        ["export", bad],
        ["export", bad, "-o", tmp_path / "x.csv"],
        ["compare", bad, good_map],
        ["compare", good_map, bad],
        ["plot", "areas", bad, "-o", tmp_path / "x.png"],
        ["trajectory", PLANAR_3RR, CONFIGS / "circle_3rr.yaml", "--areas", bad, "-q"]
        + ["-o", tmp_path / "t.h5"],
        ["plot", "trajectory", bad, "-o", tmp_path / "y.png"],
    ):
        assert_one_line_error(invoke(args, cwd=tmp_path))
    assert not (tmp_path / "t.h5").exists()


# ------------------------------------------------------------------------------------------------
# an interrupted run, then --resume


def _areas_command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "rpmap", "areas", str(CROSSHEAD), *KILL_GRID, "-j", "1", "-q"] + [
        "-o",
        str(out),
        *extra,
    ]


def test_sigkill_leaves_no_accepted_file_and_resume_completes_it(tmp_path):
    out = tmp_path / "killed.h5"
    work = killed_mid_run(_areas_command(out), out, read_map, cwd=tmp_path)
    for path in (out, work):  # nor any command that reads maps
        for args in (
            ["export", path],
            ["compare", path, path],
            ["plot", "areas", path, "-o", tmp_path / "k.png"],
            ["trajectory", CROSSHEAD, CONFIGS / "crosshead_cycle.yaml", "--no-dynamics", "-q"]
            + ["--areas", path, "-o", tmp_path / "k.h5"],
        ):
            assert_one_line_error(invoke(args, cwd=tmp_path))
    # --resume finishes it; it equals an uninterrupted run
    resumed = subprocess.run(_areas_command(out, "--resume"), capture_output=True, cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert out.exists() and not work.exists()
    fresh = tmp_path / "fresh.h5"
    run = subprocess.run(_areas_command(fresh), capture_output=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    result = invoke(["compare", out, fresh])
    assert result.exit_code == 0 and result.output.startswith("same"), result.output
    assert_same_files(out, fresh, ignore_attrs=VOLATILE_ATTRS | {"command"})


# ------------------------------------------------------------------------------------------------
# determinism


def _all_items(path: Path) -> tuple[dict[str, np.ndarray], dict[str, object]]:
    datasets: dict[str, np.ndarray] = {}
    attrs: dict[str, object] = {}
    with h5py.File(path, "r") as f:
        for key, value in f.attrs.items():
            attrs[f"/@{key}"] = value

        def visit(name, obj):
            for key, value in obj.attrs.items():
                attrs[f"{name}@{key}"] = resolve_references(f, value)
            if isinstance(obj, h5py.Dataset):
                datasets[name] = obj[()]

        f.visititems(visit)
    return datasets, attrs


def assert_same_files(a: Path, b: Path, ignore_attrs: set[str]) -> None:
    da, aa = _all_items(a)
    db, ab = _all_items(b)
    assert sorted(da) == sorted(db)
    for name in da:
        x, y = np.asarray(da[name]), np.asarray(db[name])
        assert x.dtype == y.dtype and x.shape == y.shape, name
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert np.array_equal(x, y), name
    keys = {k for k in aa if k.split("@", 1)[1] not in ignore_attrs}
    assert keys == {k for k in ab if k.split("@", 1)[1] not in ignore_attrs}
    for key in keys:
        x, y = np.asarray(aa[key]), np.asarray(ab[key])
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), key
        else:
            assert np.array_equal(x, y), key


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_same_command_twice_gives_identical_files(tmp_path, jobs):
    outs = []
    for run_dir in ("first", "second"):
        d = tmp_path / run_dir
        d.mkdir()
        result = invoke(
            ["areas", CROSSHEAD, "--grid", "x=0.1:0.5:15", "--grid", "y=0.1:0.5:15"]
            + ["--grid", "psi=-180:180:13", "--chunk-size", "200", "-j", jobs, "-q"]
            + ["-o", "map.h5"],
            cwd=d,
        )
        assert result.exit_code == 0, result.output
        outs.append(d / "map.h5")
    assert_same_files(*outs, ignore_attrs=VOLATILE_ATTRS)
    # and the trajectory files of one cycle, computed twice
    touts = []
    for d in (o.parent for o in outs):
        result = invoke(
            ["trajectory", CROSSHEAD, CONFIGS / "crosshead_cycle.yaml", "--t-min", "0.02"]
            + ["--samples", "2", "-q", "-o", "t.h5"],
            cwd=d,
        )
        assert result.exit_code == 0, result.output
        touts.append(d / "t.h5")
    assert_same_files(*touts, ignore_attrs=VOLATILE_ATTRS)


# ------------------------------------------------------------------------------------------------
# resource limits


def test_a_map_that_would_not_fit_the_disk_is_refused_with_its_estimate(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**6, 10**6 - 100, 100))
    out = tmp_path / "big.h5"
    result = invoke(["areas", PLANAR_3RR, *SMALL_3RR, "-o", out, "-q", "-j", "1"])
    assert_one_line_error(result)
    assert "100 B free" in result.output and "--force" in result.output
    assert not out.exists()
    result = invoke(["areas", PLANAR_3RR, *SMALL_3RR, "-o", out, "-q", "-j", "1", "--force"])
    assert result.exit_code == 0, result.output
    assert read_map(out).n_tested > 0


def test_a_solver_run_of_days_is_refused_with_its_estimate(tmp_path):
    result = invoke(["areas", str(ROOT / "robots" / "octapod.yaml"), "--engine", "lp", "--grid",
                     "x=-0.1:0.1:110", "--grid", "y=-0.1:0.1:110", "-j", "1", "-q",
                     "-o", tmp_path / "x.h5"])
    assert_one_line_error(result)
    import re

    assert re.search(r"about [\d.]+ (h|days)", result.output) and "--force" in result.output
