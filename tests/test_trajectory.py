"""``rpmap trajectory`` end to end: the thesis's two cycles, the HDF5 file, the error paths."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from scipy.optimize import linprog

from rpmap.cli import main
from rpmap.errors import PoseError, ResultFileError
from rpmap.forces.cycle import load_cycle, parse_cycle, sample_cycle
from rpmap.forces.trajectory import compute_trajectory
from rpmap.io.trajectory import read_trajectory_file
from rpmap.robot import load_robot
from rpmap.signs import sign_matrix
from rpmap.signs import sign_string as sign_text

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "robots"
CONFIGS = ROOT / "configs"


def run(args, cwd):
    runner = CliRunner()
    import contextlib
    import tempfile

    # a fresh folder inside cwd, as the deprecated CliRunner.isolated_filesystem(temp_dir=cwd) did
    with contextlib.chdir(tempfile.mkdtemp(dir=cwd)):
        result = runner.invoke(main, [str(a) for a in args], catch_exceptions=False)
        files = {p.name: p.resolve() for p in Path(".").iterdir()}
    return result, files


def brute_force(J, F, lo, hi):
    P, n, _ = J.shape
    out = []
    for k, s in enumerate(sign_matrix(n)):
        ok = True
        for p in range(P):
            A = J[p].T * s
            bounds = [(lo[i], hi[i] if np.isfinite(hi[i]) else None) for i in range(n)]
            res = linprog(np.zeros(n), A_eq=A, b_eq=F[p], bounds=bounds, method="highs")
            if res.status != 0:
                ok = False
                break
        if ok:
            out.append(k)
    return out


def test_fig_5_5_circle(tmp_path):
    robot = load_robot(ROBOTS / "planar_3rr.yaml")
    cycle = load_cycle(CONFIGS / "circle_3rr.yaml", robot.coordinates, robot.angular)
    res = compute_trajectory(robot, cycle, T_min=0.02)
    assert res.single_sign
    assert np.all(res.F_D == 0) and np.allclose(res.F_X, [5.0, 0.0])
    assert sorted(res.search.feasible.tolist()) == brute_force(
        res.jacobian, res.F_X, res.T_min, res.T_max
    )
    s = np.sign(res.T_a)
    assert np.all(s == s[0])  # constant signs along the whole circle
    assert np.all(np.abs(res.T_a) >= 0.02 * (1 - 1e-9))
    # the reserve is active somewhere (the thesis's remark on T1 in Fig. 5.5)
    assert np.isclose(np.min(np.abs(res.T_a)), 0.02, rtol=1e-9)
    np.testing.assert_allclose(np.einsum("pkm,pk->pm", res.jacobian, res.T_a), res.F_X, atol=1e-9)


def test_crosshead_cycle_with_dynamics(tmp_path):
    result, files = run(
        [
            "trajectory",
            ROBOTS / "crosshead.yaml",
            CONFIGS / "crosshead_cycle.yaml",
            "--t-min",
            "0.02",
            "--samples",
            "1",
            "-o",
            "out.h5",
        ],
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    assert "chosen: " in result.output
    f = read_trajectory_file(files["out.h5"])
    assert f.attrs["format"] == "rpmap-trajectory" and bool(f.attrs["complete"])
    sign = f.attrs["sign"]
    assert sign in f.feasible and len(sign) == 4
    T = f.arrays["T_a"]
    s = np.array([1 if c == "+" else -1 for c in sign])
    assert np.all(np.sign(T) == s[None, :])
    assert np.all(f.arrays["status"] == 0)
    assert f.units["X"] == "m, m, deg" and f.units["T_a"].count("N m") == 4
    # F_X = F_e + F_D and a non-zero dynamic part for the moving cycle
    np.testing.assert_allclose(f.arrays["F_X"], f.arrays["F_e"] + f.arrays["F_D"])
    assert np.max(np.abs(f.arrays["F_D"])) > 0.1
    np.testing.assert_allclose(f.arrays["Xd"][[0, -1]], 0.0, atol=1e-12)
    assert f.perturbation["held"].shape == (1, f.arrays["t"].size)
    with h5py.File(files["out.h5"]) as h:
        assert h["F_X"].attrs["unit"] == "N, N, N m"


def test_no_single_sign_gives_switches(tmp_path):
    # a large load rotating around the circle: no sign vector of the 3-drive robot serves it all
    robot = load_robot(ROBOTS / "planar_3rr.yaml")
    doc = {
        "circle": {"center": {"x": 0, "y": 0}, "radius": 0.3, "points": 60},
        "load": {"tangential": 20.0},
    }
    cycle = sample_cycle(parse_cycle(doc, robot.coordinates))
    res = compute_trajectory(robot, cycle, T_min=0.5)
    assert not res.single_sign and res.search.failures
    assert len(res.intervals) >= 2 and all(iv.sign_index >= 0 for iv in res.intervals)
    assert np.all(res.status == 0)
    for iv in res.intervals:
        T = res.T_a[iv.start : iv.stop]
        assert np.all(np.sign(T) == np.sign(T[0]))
    cpath = tmp_path / "rot.yaml"
    cpath.write_text(yaml.safe_dump(doc))
    result, _ = run(
        ["trajectory", ROBOTS / "planar_3rr.yaml", cpath, "--t-min", "0.5", "-q"], tmp_path
    )
    assert result.exit_code == 0
    assert "fewest sign switches" in result.output and "fails at" in result.output


def test_forced_sign_and_errors(tmp_path):
    result, files = run(
        [
            "trajectory",
            ROBOTS / "planar_3rr.yaml",
            CONFIGS / "circle_3rr.yaml",
            "--t-min",
            "0.02",
            "--sign",
            "+++",
            "-q",
        ],
        tmp_path,
    )
    assert result.exit_code == 0
    f = read_trajectory_file(files["circle_3rr.trajectory.h5"])
    assert f.attrs["sign"] == "+++"
    assert np.all(f.arrays["T_a"] > 0)
    # wrong length of --sign: one line, exit 2
    result, _ = run(
        ["trajectory", ROBOTS / "planar_3rr.yaml", CONFIGS / "circle_3rr.yaml", "--sign", "++"],
        tmp_path,
    )
    assert result.exit_code == 2 and result.output.count("\n") == 1
    # a cycle in the wrong coordinates
    result, _ = run(
        ["trajectory", ROBOTS / "planar_3rr.yaml", CONFIGS / "crosshead_cycle.yaml"], tmp_path
    )
    assert result.exit_code == 2
    assert "start.psi_deg: unknown coordinate" in result.output


def test_unreachable_point_is_named(tmp_path):
    robot = load_robot(ROBOTS / "planar_3rr.yaml")
    doc = {
        "circle": {"center": {"x": 0, "y": 0}, "radius": 5.0, "points": 4},
        "load": {"constant": [1, 0]},
    }
    with pytest.raises(PoseError, match="cycle point 0 .* is not reachable: leg"):
        compute_trajectory(robot, sample_cycle(parse_cycle(doc, robot.coordinates)))


def test_reader_refuses_foreign_and_incomplete(tmp_path):
    p = tmp_path / "x.h5"
    with h5py.File(p, "w") as h:
        h.attrs["format"] = "rpmap-areas"
    with pytest.raises(ResultFileError, match="not an rpmap trajectory file"):
        read_trajectory_file(p)
    with h5py.File(p, "w") as h:
        h.attrs["format"] = "rpmap-trajectory"
        h.attrs["format_version"] = 1
        h.attrs["complete"] = False
    with pytest.raises(ResultFileError, match="not completed"):
        read_trajectory_file(p)
    with pytest.raises(ResultFileError, match="no such file"):
        read_trajectory_file(tmp_path / "missing.h5")
    assert sign_text(5, 4) == "+-+-"


def test_plot_trajectory(tmp_path):
    result, files = run(
        [
            "trajectory",
            ROBOTS / "planar_3rr.yaml",
            CONFIGS / "circle_3rr.yaml",
            "--t-min",
            "0.02",
            "--samples",
            "1",
            "-q",
            "-o",
            "c.h5",
        ],
        tmp_path,
    )
    assert result.exit_code == 0
    out = tmp_path / "fig.png"
    result, _ = run(["plot", "trajectory", files["c.h5"], "-o", out], tmp_path)
    assert result.exit_code == 0, result.output
    assert out.stat().st_size > 10_000
    result, _ = run(["plot", "trajectory", files["c.h5"], "-o", tmp_path / "fig.txt"], tmp_path)
    assert result.exit_code == 2


# ---------------------------------------------------------------------------------------------
# --areas MAP.h5 (issue 5, items 6-7)

PLANAR_3RR = ROBOTS / "planar_3rr.yaml"
MAP_GRID = ["--grid", "x=-0.2:0.2:41", "--grid", "y=-0.2:0.2:41"]
CROSSING = {
    "time_step": 0.02,
    "start": {"x": 0.0, "y": 0.0},
    "load": {"constant": [5, 0]},
    "segments": [
        {"line": {"to": {"x": -0.18, "y": 0.18}, "profile": "accelerate", "v0": 0, "v1": 0.2}},
        {"line": {"to": {"x": -0.2, "y": 0.2}, "profile": "decelerate"}},
    ],
}


@pytest.fixture(scope="module")
def map_3rr(tmp_path_factory):
    out = tmp_path_factory.mktemp("map") / "p3.areas.h5"
    result = CliRunner().invoke(
        main, ["areas", str(PLANAR_3RR), *MAP_GRID, "-o", str(out), "-q", "-j", "1"]
    )
    assert result.exit_code == 0, result.output
    return out


def nearest_grid_pose_brute_force(mf, X):
    """Flat index of the nearest grid pose: distance to every grid pose (an independent oracle)."""
    grid = mf.poses_file_units()
    d = np.linalg.norm(grid[None, :, :] - X[:, None, :], axis=2)
    return np.argmin(d, axis=1)


def test_areas_cycle_inside_uses_the_area_sign(tmp_path, map_3rr):
    from rpmap.io.areas import read_map

    result, files = run(
        ["trajectory", PLANAR_3RR, CONFIGS / "circle_3rr.yaml", "--t-min", "0.02"]
        + ["--areas", map_3rr, "-o", "c.h5"],
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    f = read_trajectory_file(files["c.h5"])
    mf = read_map(map_3rr)
    flat = nearest_grid_pose_brute_force(mf, f.arrays["X"])
    # expected: the sign vectors one of whose areas holds every point; ties to the lowest index
    holding_all = []
    for k in mf.area_signs:
        lab = mf.labels(int(k)).reshape(-1)[flat]
        if np.all(lab > 0) and np.unique(lab).size == 1:
            holding_all.append(int(k))
    assert holding_all, "the circle should lie in an area"
    expected = sign_text(min(holding_all), 3)
    assert f.attrs["areas_sign"] == expected == f.attrs["sign"]
    assert f.attrs["areas_path"] == str(Path(map_3rr).resolve())
    assert np.all(f.areas["inside"]) and np.all(f.areas["on_grid"])
    assert "every cycle point is inside the area" in result.output
    assert "nearest grid pose" in result.output
    np.testing.assert_array_equal(
        np.ravel_multi_index(tuple(f.areas["grid_index"].T), mf.shape), flat
    )
    s = np.array([1 if c == "+" else -1 for c in expected])
    solved = f.arrays["status"] == 0
    assert np.all(np.sign(f.arrays["T_a"][solved]) == s)


def test_areas_cycle_crossing_the_boundary(tmp_path, map_3rr):
    from rpmap.io.areas import read_map

    cpath = tmp_path / "cross.yaml"
    cpath.write_text(yaml.safe_dump(CROSSING))
    result, files = run(
        ["trajectory", PLANAR_3RR, cpath, "--t-min", "0.02", "--areas", map_3rr, "-o", "x.h5"],
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    f = read_trajectory_file(files["x.h5"])
    mf = read_map(map_3rr)
    k = int(np.flatnonzero([s == f.attrs["areas_sign"] for s in mf.sign_strings])[0])
    flat = nearest_grid_pose_brute_force(mf, f.arrays["X"])
    not_good = np.flatnonzero(~mf.good(k).reshape(-1)[flat])
    assert 0 < not_good.size < flat.size
    np.testing.assert_array_equal(np.flatnonzero(~f.areas["inside"]), not_good)
    assert f"{not_good.size} of {flat.size} cycle points outside the area" in result.output
    listed = [
        int(line.split()[0])
        for line in result.output.splitlines()
        if line.startswith("  ") and " t = " in line
    ]
    assert listed == not_good[: len(listed)].tolist() and len(listed) == min(20, not_good.size)
    # the QP was still solved (or proven infeasible) at the outside points, with the map's sign
    assert np.all(f.arrays["sign_index"] == k)
    assert set(np.unique(f.arrays["status"][not_good])) <= {0, 1}
    # the figure: forces and the path over the map; then with the map gone
    fig = tmp_path / "x.png"
    result, _ = run(["plot", "trajectory", files["x.h5"], "-o", fig], tmp_path)
    assert result.exit_code == 0, result.output
    assert fig.stat().st_size > 20_000


def test_areas_map_gone_draws_the_path_alone(tmp_path, map_3rr):
    import shutil

    copy = tmp_path / "copy.areas.h5"
    shutil.copy(map_3rr, copy)
    result, files = run(
        ["trajectory", PLANAR_3RR, CONFIGS / "circle_3rr.yaml", "--t-min", "0.02", "-q"]
        + ["--areas", copy, "-o", "c.h5"],
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    copy.unlink()
    fig = tmp_path / "c.png"
    result, _ = run(["plot", "trajectory", files["c.h5"], "-o", fig], tmp_path)
    assert result.exit_code == 0, result.output
    assert "is gone" in result.output and fig.stat().st_size > 10_000


def test_areas_map_of_another_robot_is_refused(tmp_path, map_3rr):
    # another robot altogether (n = 4)
    other = tmp_path / "p4.areas.h5"
    result, _ = run(
        ["areas", ROBOTS / "planar_4rr.yaml", "--grid", "x=0:0.5:3", "--grid", "y=0:0.5:3"]
        + ["-o", other, "-q", "-j", "1"],
        tmp_path,
    )
    assert result.exit_code == 0
    result, _ = run(
        ["trajectory", PLANAR_3RR, CONFIGS / "circle_3rr.yaml", "--areas", other], tmp_path
    )
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert "rpmap: error:" in result.output and "n = 4" in result.output
    # same n and m, other geometry (longer links): refused
    text = PLANAR_3RR.read_text()
    longer = tmp_path / "longer.yaml"
    longer.write_text(text.replace("l1: 0.5, l2: 0.5", "l1: 0.55, l2: 0.5"))
    result, _ = run(
        ["trajectory", longer, CONFIGS / "circle_3rr.yaml", "--areas", map_3rr], tmp_path
    )
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert "map of another robot" in result.output
    # the same robot with other comments is accepted (parsed geometry equal)
    same = tmp_path / "same.yaml"
    same.write_text("# a copy\n" + text)
    result, _ = run(
        ["trajectory", same, CONFIGS / "circle_3rr.yaml", "--t-min", "0.02", "-q"]
        + ["--areas", map_3rr, "-o", "s.h5"],
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    # foreign and truncated files: one line, exit 2
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as h:
        h["x"] = np.arange(3)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(Path(map_3rr).read_bytes()[:5000])
    for bad in (foreign, truncated, tmp_path / "missing.h5"):
        result, _ = run(
            ["trajectory", PLANAR_3RR, CONFIGS / "circle_3rr.yaml", "--areas", bad], tmp_path
        )
        assert result.exit_code == 2 and result.output.count("\n") == 1, result.output


def test_areas_with_given_sign(tmp_path, map_3rr):
    result, files = run(
        ["trajectory", PLANAR_3RR, CONFIGS / "circle_3rr.yaml", "--t-min", "0.02", "-q"]
        + ["--areas", map_3rr, "--sign", "++-", "-o", "g.h5"],
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    f = read_trajectory_file(files["g.h5"])
    assert f.attrs["areas_sign"] == "++-" and f.attrs["areas_chosen_by"] == "given sign"
    # ++- is good on a small corner area only: the circle lies (mostly) outside it
    assert (~f.areas["inside"]).sum() > 0


def test_nearest_grid_pose_and_off_grid_points():
    from rpmap.forces.map_cycle import nearest_grid_indices, on_grid_mask

    psi = np.arange(-180.0, 180.0, 10.0)  # a wrapping axis: 360 is -180
    axes = (("x", np.array([0.0, 0.1, 0.2]), "m"), ("y", np.array([0.5]), "m"), ("psi", psi, "deg"))
    wraps = (False, False, True)
    X = np.array(
        [
            [0.04, 0.5, 178.0],
            [0.06, 0.5, -178.0],
            [0.26, 0.5, 172.0],  # beyond the x grid by more than half a step
            [0.2, 0.5 + 1e-6, 3.0],  # off the one-value y axis
            [-0.05, 0.5, 540.0],  # exactly half a step below x = 0: still on the grid
        ]
    )
    idx = nearest_grid_indices(axes, wraps, X)
    # brute force: distance to every grid value (modulo 360 on psi)
    for p in range(X.shape[0]):
        for i, (_, values, _) in enumerate(axes):
            d = np.abs(X[p, i] - values)
            if wraps[i]:
                d = np.minimum(d % 360, 360 - d % 360)
            assert d[idx[p, i]] == d.min()
    assert idx[0, 2] == 0 and idx[2, 2] == 35 and idx[4, 2] == 0
    np.testing.assert_array_equal(
        on_grid_mask(axes, wraps, X, idx), [True, True, False, False, True]
    )


def test_csv_output_equals_the_hdf5_file(tmp_path):
    out, csv_path = tmp_path / "c.h5", tmp_path / "c.csv"
    args = [
        "trajectory",
        str(ROBOTS / "planar_3rr.yaml"),
        str(CONFIGS / "circle_3rr.yaml"),
        "--t-min",
        "0.02",
        "-q",
        "-o",
        str(out),
        "--csv",
        str(csv_path),
    ]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    rows = np.genfromtxt(csv_path, delimiter=",", names=True, dtype=None, encoding="utf-8")
    with h5py.File(out) as f:
        assert len(rows) == f["t"].shape[0]
        np.testing.assert_array_equal(rows["t"], f["t"][()])
        np.testing.assert_array_equal(rows["x"], f["X"][:, 0])
        np.testing.assert_array_equal(rows["T_3N_m"], f["T_a"][:, 2])
        assert set(rows["sign"]) == {f.attrs["sign"]}
