"""Robot files: every class of bad input is one line naming file and key, exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.cli import main
from tests.conftest import ROBOTS

GOOD = """\
name: tiny
platform: {kind: point2d}
drives: {T_min: 1.0e-6, T_max: 10, k_phi: 1000}
legs:
  - {kind: rotary, base: [0.0, 0.0], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.5, 0.0], l1: 0.6, l2: 0.6}
  - {kind: rotary, base: [0.5, 0.5], l1: 0.6, l2: 0.6, T_max: 5}
workspace:
  x: [0.0, 0.5, 11]
  y: [0.0, 0.5, 11]
"""

GOOD_3D = """\
platform: {kind: point3d}
legs:
  - {kind: rotary3d, base: [1, 0, 0], axis: [0, 1, 0], l1: 0.6, l2: 0.9}
  - {kind: rotary3d, base: [-1, 0, 0], axis: [0, 1, 0], l1: 0.6, l2: 0.9}
  - {kind: rotary3d, base: [0, 1, 0], axis: [1, 0, 0], l1: 0.6, l2: 0.9}
  - {kind: rotary3d, base: [0, 0, 1], axis: [1, 1, 0], l1: 0.6, l2: 1.2}
workspace: {x: [-0.3, 0.3, 7], y: [-0.3, 0.3, 7], z: [-0.3, 0.3, 7]}
"""

BAD = {
    "rotary3d on a plane": (
        GOOD.replace("kind: rotary, base: [0.0, 0.0],", "kind: rotary3d, base: [0.0, 0.0],"),
        "legs[0].kind: rotary3d legs are spatial",
    ),
    "rotary3d without axis": (
        GOOD_3D.replace("axis: [0, 1, 0], l1: 0.6, l2: 0.9}", "l1: 0.6, l2: 0.9}", 1),
        "legs[0]: missing required key axis",
    ),
    "rotary3d zero axis": (
        GOOD_3D.replace("axis: [1, 0, 0]", "axis: [0, 0, 0]"),
        "legs[2].axis: must be a non-zero vector",
    ),
    "rotary3d zero along axis": (
        GOOD_3D.replace("axis: [1, 1, 0],", "axis: [1, 1, 0], zero: [2, 2, 0],"),
        "legs[3].zero: the zero direction [2.0, 2.0, 0.0] must not be parallel",
    ),
    "rotary3d negative crank": (
        GOOD_3D.replace("l1: 0.6, l2: 1.2", "l1: -0.6, l2: 1.2"),
        "legs[3].l1: must be > 0",
    ),
    "malformed yaml": (GOOD.replace("legs:", "legs: [", 1), "invalid YAML"),
    "unknown top key": (GOOD + "colour: red\n", "colour: unknown key"),
    "unknown leg key": (GOOD.replace("branch: 1}", "branch: 1, l3: 2}"), "legs[0].l3: unknown key"),
    "missing key": (
        GOOD.replace(
            "  - {kind: rotary, base: [0.5, 0.0], l1: 0.6, l2: 0.6}\n",
            "  - {kind: rotary, base: [0.5, 0.0], l1: 0.6}\n",
        ),
        "legs[1]: missing required key l2",
    ),
    "missing section": (
        "\n".join(GOOD.splitlines()[:-3]) + "\n",
        "workspace: missing required key",
    ),
    "wrong type": (
        GOOD.replace("l1: 0.6, l2: 0.6, branch: 1", "l1: long, l2: 0.6, branch: 1"),
        "legs[0].l1: must be a number",
    ),
    "wrong shape": (
        GOOD.replace("base: [0.0, 0.0]", "base: [0.0, 0.0, 1.0]"),
        "legs[0].base: must be a list of 2 numbers",
    ),
    "negative length": (
        GOOD.replace("l1: 0.6, l2: 0.6, branch: 1", "l1: -0.1, l2: 0.6, branch: 1"),
        "legs[0].l1: must be > 0",
    ),
    "zero length": (
        GOOD.replace("l1: 0.6, l2: 0.6, branch: 1", "l1: 0, l2: 0.6, branch: 1"),
        "legs[0].l1: must be > 0",
    ),
    "bad branch": (GOOD.replace("branch: 1}", "branch: 2}"), "legs[0].branch: must be +1 or -1"),
    "n <= m": (
        GOOD.replace("  - {kind: rotary, base: [0.5, 0.5], l1: 0.6, l2: 0.6, T_max: 5}\n", ""),
        "needs more drives than platform coordinates",
    ),
    "negative T_min": (GOOD.replace("T_min: 1.0e-6", "T_min: -1"), "drives.T_min: must be > 0"),
    "T_max below T_min": (GOOD.replace("T_max: 5}", "T_max: 1.0e-9}"), "legs[2]: T_max"),
    "nan": (GOOD.replace("k_phi: 1000", "k_phi: .nan"), "drives.k_phi: must be a finite number"),
    "unknown platform": (GOOD.replace("point2d", "hexagon"), "platform.kind: must be one of"),
    "angle in wrong unit": (
        (ROBOTS / "crosshead.yaml").read_text().replace("psi_deg:", "psi:"),
        "workspace.psi: unknown key (allowed here: psi_deg",
    ),
    "grid not a triple": (
        GOOD.replace("x: [0.0, 0.5, 11]", "x: [0.0, 0.5]"),
        "workspace.x: must be [min, max, number of points]",
    ),
    "grid count not integer": (
        GOOD.replace("x: [0.0, 0.5, 11]", "x: [0.0, 0.5, 2.5]"),
        "workspace.x[2]: must be an integer",
    ),
    "python tag": (
        GOOD.replace("name: tiny", "name: !!python/object/apply:os.system ['echo hacked']"),
        "invalid YAML",
    ),
    "anchor on point platform": (
        GOOD.replace("base: [0.0, 0.0],", "base: [0.0, 0.0], anchor: [0.1, 0],"),
        "legs[0].anchor: a point2d platform is a point",
    ),
    "top level not a mapping": ("- 1\n- 2\n", "must be a mapping"),
    "empty file": ("", "must be a mapping"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_robot_file_is_one_line_exit_2(case, tmp_path):
    text, expected = BAD[case]
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    result = CliRunner().invoke(main, ["robot", "check", str(path)])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    assert str(path) in lines[0]
    assert expected in lines[0]
    assert "Traceback" not in result.output


def test_python_tag_is_not_executed(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "robot.yaml"
    path.write_text(
        GOOD.replace("name: tiny", f"name: !!python/object/apply:os.system ['touch {marker}']")
    )
    CliRunner().invoke(main, ["robot", "check", str(path)])
    assert not marker.exists()


def test_missing_file_is_one_line(tmp_path):
    result = CliRunner().invoke(main, ["robot", "check", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2
    assert "no such file" in result.output


def test_real_process_exit_status_and_no_traceback(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(BAD["negative length"][0])
    proc = subprocess.run(
        [sys.executable, "-m", "rpmap", "robot", "check", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "legs[0].l1: must be > 0 (in m), got -0.1" in proc.stderr


def test_drive_defaults_and_overrides(tmp_path):
    from rpmap.robot import load_robot

    path = tmp_path / "robot.yaml"
    path.write_text(GOOD)
    robot = load_robot(path)
    assert robot.T_max.tolist() == [10, 10, 5]
    assert robot.k_phi.tolist() == [1000] * 3
    assert robot.gear_ratio.tolist() == [1, 1, 1]
    assert robot.legs[1].branch == 1


def test_shipped_robots_are_valid(shipped_robot_path):
    result = CliRunner().invoke(main, ["robot", "check", str(shipped_robot_path)])
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(main, ["robot", "show", str(shipped_robot_path)])
    assert result.exit_code == 0 and "default grid" in result.output


def test_kinematics_json_matches_library(tmp_path):
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot

    path = ROBOTS / "crosshead.yaml"
    result = CliRunner().invoke(main, ["kinematics", str(path), "--pose", "0.3,0.25,45", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert set(data) >= {"reachable", "phi", "jacobian", "hessian", "coordinates", "units"}
    robot = load_robot(path)
    kin = evaluate_kinematics(robot, np.array([[0.3, 0.25, np.radians(45)]]))
    np.testing.assert_allclose(data["jacobian"], kin.jacobian[0], rtol=1e-12)
    assert np.array(data["hessian"]).shape == (4, 3, 3)
    assert data["coordinates"] == ["x", "y", "psi"]


def test_kinematics_csv_of_many_poses(tmp_path):
    csv = tmp_path / "poses.csv"
    csv.write_text("psi_deg,x,y\n0,0.3,0.3\n45,0.3,0.25\n0,5,5\n")
    result = CliRunner().invoke(
        main, ["kinematics", str(ROBOTS / "crosshead.yaml"), "--poses", str(csv), "--json"]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert [d["reachable"] for d in data] == [True, True, False]
    assert data[1]["pose"][2] == pytest.approx(np.radians(45))


@pytest.mark.parametrize("pose", ["0.1", "x=0.1,q=2", "a,b"])
def test_bad_pose_is_one_line(pose):
    result = CliRunner().invoke(
        main, ["kinematics", str(ROBOTS / "planar_3rr.yaml"), "--pose", pose]
    )
    assert result.exit_code == 2
    assert len(result.output.strip().splitlines()) == 1


def test_draw_writes_an_image(tmp_path):
    out = tmp_path / "robot.png"
    result = CliRunner().invoke(
        main,
        ["robot", "draw", str(ROBOTS / "crosshead.yaml"), "--pose", "0.3,0.3,30", "-o", str(out)],
    )
    assert result.exit_code == 0, result.output
    from matplotlib.image import imread

    image = imread(out)
    assert image.shape[0] > 300 and image.shape[1] > 300
    assert image[..., :3].std() > 0.05  # not a blank canvas
