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
from rpmap.forces.search import sign_matrix, sign_text
from rpmap.forces.trajectory import compute_trajectory
from rpmap.robot import load_robot
from rpmap.storage_trajectory import read_trajectory_file

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "robots"
CONFIGS = ROOT / "configs"


def run(args, cwd):
    runner = CliRunner()
    with runner.isolated_filesystem(temp_dir=cwd):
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
