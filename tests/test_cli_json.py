"""``--json`` on every command that prints a summary: stdout is one JSON document, nothing else."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.io.capacity import read_capacity

ROOT = Path(__file__).resolve().parent.parent
PLANAR_3RR = ROOT / "robots" / "planar_3rr.yaml"
PLANAR_4RR = ROOT / "robots" / "planar_4rr.yaml"
CIRCLE_3RR = ROOT / "configs" / "circle_3rr.yaml"
CROSSHEAD = ROOT / "robots" / "crosshead.yaml"
CROSSHEAD_CYCLE = ROOT / "configs" / "crosshead_cycle.yaml"
GRID_3RR = ["--grid", "x=-0.2:0.2:9", "--grid", "y=-0.2:0.2:9"]


def run_json(args):
    """Run ``args`` with --json; stdout must parse as one JSON document."""
    result = CliRunner().invoke(main, [str(a) for a in [*args, "--json"]], catch_exceptions=False)
    assert result.exit_code in (0, 1), result.output
    return json.loads(result.stdout), result


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("json")
    a, b = tmp / "a.areas.h5", tmp / "b.areas.h5"
    areas, _ = run_json(["areas", PLANAR_3RR, *GRID_3RR, "-j", "1", "-o", a])
    run_json(["areas", PLANAR_3RR, *GRID_3RR, "-j", "1", "-o", b, "--engine", "lp"])
    return tmp, a, b, areas


def test_areas_json_matches_the_file(maps):
    from rpmap.io.areas import read_map

    _, a, _, doc = maps
    mf = read_map(a)
    assert doc["output"] == str(a) and doc["tested"] == mf.n_tested
    assert doc["poses"] == 81 and [x["size"] for x in doc["axes"]] == [9, 9]
    assert doc["signs"][0]["sign"] == mf.sign_strings[mf.rank[0]]
    assert sum(s["good"] for s in doc["signs"]) == int(mf.good_count.sum())


def test_compare_json(maps):
    _, a, b, _ = maps
    same, result = run_json(["compare", a, a])
    assert same["same"] and same["differing_poses"] == 0 and result.exit_code == 0
    other, result = run_json(["compare", a, b])
    assert other["same_grid"] and (result.exit_code == 1) == (not other["same"])


def test_export_json_with_csv_file(maps):
    tmp, a, _, _ = maps
    doc, _ = run_json(["export", a, "-o", tmp / "a.csv"])
    lines = (tmp / "a.csv").read_text().splitlines()
    assert doc["rows"] == len(lines) - 1 == 81
    assert lines[0].split(",") == doc["columns"]


def test_export_json_refuses_stdout_csv(maps):
    _, a, _, _ = maps
    result = CliRunner().invoke(main, ["export", str(a), "--json"])
    assert result.exit_code == 2 and "-o" in result.output


def test_capacity_json(tmp_path):
    doc, _ = run_json(["capacity", PLANAR_3RR, *GRID_3RR, "-q", "-o", tmp_path / "c.h5"])
    cf = read_capacity(tmp_path / "c.h5")
    assert doc["reachable"] == int(cf.reachable.sum()) and doc["unit"] == cf.unit
    assert doc["tested"] <= doc["reachable"] <= doc["poses"] == 81
    assert sum(s["poses"] for s in doc["best_signs"]) <= doc["tested"]


def test_trajectory_json_and_csv_to_stdout(tmp_path):
    args = ["trajectory", PLANAR_3RR, CIRCLE_3RR, "--t-min", "0.02"]
    doc, _ = run_json([*args, "-o", tmp_path / "t.h5"])
    assert doc["points"] > 0 and len(doc["peak_abs_T_a"]) == 3
    result = CliRunner().invoke(
        main, [str(a) for a in [*args, "-o", tmp_path / "u.h5", "--csv", "-"]]
    )
    assert result.exit_code == 0, result.output
    rows = result.stdout.splitlines()
    assert rows[0].startswith("t,") and len(rows) == doc["points"] + 1


def test_robot_show_and_check_json():
    doc, _ = run_json(["robot", "show", PLANAR_4RR])
    assert doc["n"] == len(doc["legs"]) == 4 and doc["m"] == 2
    assert doc["grid_poses"] == _product(p["points"] for p in doc["grid"])
    check, _ = run_json(["robot", "check", PLANAR_4RR])
    assert check["ok"] and check["n"] == 4


def test_simulate_kinematics_stiffness_json(tmp_path):
    sim, _ = run_json(
        ["simulate", CROSSHEAD, CROSSHEAD_CYCLE, "--distribution", "min-norm"]
        + ["--start", "0.9", "--duration", "0.005", "-o", tmp_path / "s.h5"]
    )
    assert sim["output"] == str(tmp_path / "s.h5")
    kin, _ = run_json(["kinematics", PLANAR_3RR, "--pose", "0,0"])
    assert len(kin["phi"]) == 3
    stiff, _ = run_json(
        ["stiffness", "eval", PLANAR_4RR, "--pose", "0.2,0.2", "--forces", "5,5,5,5"]
    )
    assert isinstance(stiff, list) and len(stiff) == 1
    out = tmp_path / "c.h5"
    control, _ = run_json(
        ["stiffness", "control", PLANAR_4RR, "--task", "max-k11", "--load", "4,4"]
        + ["--grid", "x=0.0:0.5:4", "--grid", "y=0.0:0.5:3", "-o", out]
    )
    keys = {"task", "condition_on", "n_equations", "criterion", "status_counts", "mean_k_a11",
            "mean_abs_k_a11", "mean_k_p11", "positive_definite", "output"}  # fmt: skip
    assert set(control) == keys  # the keys docs/json.md lists
    assert control["task"] == "max-k11" and control["output"] == str(out)
    assert sum(control["status_counts"].values()) == 12


def test_json_tool_parses_stdout_of_a_real_process():
    out = subprocess.run(
        [sys.executable, "-m", "rpmap", "robot", "show", str(PLANAR_4RR), "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    parsed = subprocess.run(
        [sys.executable, "-m", "json.tool"], input=out, capture_output=True, text=True, check=True
    )
    assert json.loads(parsed.stdout)["name"]


def _product(values):
    p = 1
    for v in values:
        p *= v
    return p


def test_simulate_csv_to_stdout(tmp_path):
    args = ["simulate", CROSSHEAD, CROSSHEAD_CYCLE, "--distribution", "min-norm"]
    args += ["--start", "0.9", "--duration", "0.005", "-o", tmp_path / "s.h5", "--csv", "-"]
    result = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    rows = result.stdout.splitlines()
    assert rows[0].startswith("t,") and len(rows) > 2
    assert all(len(r.split(",")) == len(rows[0].split(",")) for r in rows)
    assert "wrote" in result.stderr
