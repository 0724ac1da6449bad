"""``rpmap stiffness eval / control / estimate`` end to end through click's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.io.stiffness import read_stiffness_file
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.stiffness import STATUS_NAMES, solve_stiffness_task

ROOT = Path(__file__).resolve().parent.parent
PLANAR_4RR = ROOT / "robots" / "planar_4rr.yaml"
PLANAR_3RR = ROOT / "robots" / "planar_3rr.yaml"
SMALL = ["--grid", "x=0.0:0.5:6", "--grid", "y=0.0:0.5:5"]


def invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_control_writes_file_matching_library(tmp_path):
    out = tmp_path / "s.h5"
    r = invoke(
        [
            "stiffness",
            "control",
            PLANAR_4RR,
            "--task",
            "max-k11",
            "--load",
            "4,4",
            *SMALL,
            "--report-gear-scale",
            "10",
            "-o",
            out,
        ]
    )
    assert r.exit_code == 0, r.output
    assert "mean k_a11" in r.output or "k_a11 [N/m]: mean" in r.output
    f = read_stiffness_file(out)
    assert f.attrs["task"] == "max-k11" and f.shape == (6, 5)
    assert f.status_names == STATUS_NAMES
    robot = load_robot(PLANAR_4RR)
    poses = f.data["poses/values"]
    kin = evaluate_kinematics(robot, poses)
    lib = solve_stiffness_task(
        "max-k11", kin.jacobian, kin.hessian, [4.0, 4.0], k_phi=robot.k_phi, T_max=robot.T_max
    )
    np.testing.assert_array_equal(f.data["result/status"], lib.status)
    np.testing.assert_allclose(f.data["result/K_Xa"], lib.K_Xa, rtol=1e-9, equal_nan=True)
    np.testing.assert_allclose(f.data["result/K_Xp"], lib.K_Xp, rtol=1e-12, equal_nan=True)


def test_control_refuses_too_few_drives():
    r = CliRunner().invoke(
        main,
        [
            "stiffness",
            "control",
            str(PLANAR_4RR),
            "--task",
            "isotropic-k",
            "--load",
            "4,4",
            "--k",
            "100",
        ],
    )
    assert r.exit_code == 2
    assert "n >= 5" in r.output and "n = 4" in r.output
    assert "Traceback" not in r.output


def test_control_config_file_and_circle(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "task: max-directional\ncircle: '0,0,0.1,8'\ncircle_load: -50\n"
        "normal_to_circle: true\ndirections: 12\nk_phi: '0'\n"
    )
    out = tmp_path / "c.h5"
    r = invoke(["stiffness", "control", PLANAR_3RR, "--config", cfg, "-o", out])
    assert r.exit_code == 0, r.output
    f = read_stiffness_file(out)
    assert f.data["directional/K_S"].shape == (8, 12)
    d = f.data["result/direction"]
    poses = f.data["poses/values"]
    np.testing.assert_allclose(d, poses / 0.1, atol=1e-12)  # outward normal of the circle
    np.testing.assert_allclose(f.data["result/F_e"], -50 * d, atol=1e-12)
    ks = np.einsum("pi,pij,pj->p", d, f.data["result/K_X"], d)
    np.testing.assert_allclose(ks, f.data["result/objective"], rtol=1e-9)
    bad = tmp_path / "bad.yaml"
    bad.write_text("tsk: isotropic\n")
    r = CliRunner().invoke(main, ["stiffness", "control", str(PLANAR_3RR), "--config", str(bad)])
    assert r.exit_code != 0 and "unknown key" in r.output


def test_eval_json_reports_load_and_stiffness():
    r = invoke(
        [
            "stiffness",
            "eval",
            PLANAR_4RR,
            "--pose",
            "0.25,0.25",
            "--forces",
            "1,2,3,4",
            "--direction",
            "1,0",
            "--json",
        ]
    )
    assert r.exit_code == 0, r.output
    rec = json.loads(r.output)[0]
    robot = load_robot(PLANAR_4RR)
    kin = evaluate_kinematics(robot, np.array([[0.25, 0.25]]))
    np.testing.assert_allclose(rec["F_e"], kin.jacobian[0].T @ [1, 2, 3, 4], rtol=1e-12)
    K = np.array(rec["K_X"])
    assert rec["K_S"][0] == pytest.approx(K[0, 0], rel=1e-12)


def test_estimate_csv(tmp_path):
    path = tmp_path / "readings.csv"
    path.write_text(
        "pose,x,y,F_x,F_y\nA,0.3,0.2,7.4,-0.3\nA,0.3,0.2,7.6,-0.1\n"
        "B,0.3,0.21,7.0,0.6\nB,0.3,0.21,7.2,0.8\n"
    )
    r = invoke(["stiffness", "estimate", path, "--json"])
    assert r.exit_code == 0, r.output
    est = json.loads(r.output)
    assert est["K_Sm"] == pytest.approx((0.7 - -0.2) / 0.01, rel=1e-9)
    s = np.std([-0.3, -0.1], ddof=1)
    assert est["S_Ks"] == pytest.approx(2 / 1e-4 * 0.01 * s, rel=1e-9)


def test_plot_stiffness_map_and_circle(tmp_path):
    grid_file = tmp_path / "g.h5"
    r = invoke(
        [
            "stiffness",
            "control",
            PLANAR_4RR,
            "--task",
            "max-k11",
            "--load",
            "4,4",
            *SMALL,
            "-o",
            grid_file,
        ]
    )
    assert r.exit_code == 0, r.output
    r = invoke(["plot", "stiffness", grid_file, "-o", tmp_path / "map.png"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "map.png").stat().st_size > 1000
    circle_file = tmp_path / "c.h5"
    r = invoke(
        [
            "stiffness",
            "control",
            PLANAR_3RR,
            "--task",
            "max-directional",
            "--circle",
            "0,0,0.1,6",
            "--circle-load",
            "-50",
            "--normal-to-circle",
            "--sweep",
            "6",
            "-o",
            circle_file,
        ]
    )
    assert r.exit_code == 0, r.output
    f = read_stiffness_file(circle_file)
    # the sweep column of the normal direction equals the task's objective where they coincide
    assert f.data["directional/sweep"].shape == (6, 6)
    np.testing.assert_allclose(
        np.diag(f.data["directional/sweep"]), f.data["result/objective"], rtol=1e-9
    )
    r = invoke(["plot", "stiffness", circle_file, "-o", tmp_path / "circle.svg"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(
        main,
        ["plot", "stiffness", str(circle_file), "--kind", "map", "-o", str(tmp_path / "x.png")],
    )
    assert r.exit_code == 2 and "2-D grid" in r.output


def test_foreign_file_is_refused(tmp_path):
    import h5py

    from rpmap.errors import ResultFileError

    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(ResultFileError, match="not an rpmap stiffness file"):
        read_stiffness_file(path)


def test_eval_along_a_trajectory_result(tmp_path):
    """eval --trajectory: the drive forces of each cycle point reproduce its F_X, and K_Xa is
    Σ T_k H_k with that point's forces (independent evaluation through the kinematics)."""
    import json

    from rpmap.io.trajectory import read_trajectory_file
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot

    out = tmp_path / "c.h5"
    cycle = Path(PLANAR_3RR).parent.parent / "configs" / "circle_3rr.yaml"
    r = invoke(["trajectory", PLANAR_3RR, cycle, "--t-min", "0.02", "-q", "-o", out])
    assert r.exit_code == 0, r.output
    r = invoke(["stiffness", "eval", PLANAR_3RR, "--trajectory", out, "--json"])
    assert r.exit_code == 0, r.output
    records = json.loads(r.output)
    tf = read_trajectory_file(out)
    assert len(records) == len(tf.arrays["t"])
    np.testing.assert_allclose([rec["F_e"] for rec in records], tf.arrays["F_X"], atol=1e-9)
    robot = load_robot(PLANAR_3RR)
    kin = evaluate_kinematics(robot, robot.from_file_units(tf.arrays["X"]))
    expected = np.einsum("pk,pkij->pij", tf.arrays["T_a"], kin.hessian)
    np.testing.assert_allclose([rec["K_Xa"] for rec in records], expected, rtol=1e-12, atol=1e-12)
    assert invoke(["stiffness", "eval", PLANAR_3RR, "--trajectory", out, "--forces", "1,1,1"]).exit_code == 2
