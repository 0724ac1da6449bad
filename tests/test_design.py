"""``rpmap design``: design files, the evaluation against ``rpmap areas``, a toy problem with a
known optimum, determinism, --resume, the result file and its plot."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import rpmap
from rpmap.cli import main
from rpmap.design import design_robot, evaluate_design, load_design, pareto_front
from rpmap.design import search as search_module
from rpmap.design.expressions import ExpressionError, evaluate_expression, parse_expression
from rpmap.io.areas import read_map
from rpmap.io.capacity import read_capacity
from rpmap.io.design import journal_path, read_design_file

# A point platform held by three telescopic drives (n = 3, m = 2): the null space of J⁺ᵀ is one
# line, so at every non-singular pose exactly one sign vector (with its negative) is good, and it
# changes only on the lines through two bases. The square [-0.5, 0.5]² lies in one cell (the
# triangle) iff the lines b2-b3 and b1-b3 miss it: iff h > 2 and |t| < (h - 2) / 3.
TRIANGLE = """\
robot:
  name: toy_triangle
  platform: {kind: point2d}
  drives: {T_min: 1.0e-6, T_max: 10}
  legs:
    - {kind: telescopic, base: [-1, -1]}
    - {kind: telescopic, base: [1, -1]}
    - {kind: telescopic, base: ["${t}", "${h}"]}
variables:
  t: [-1.0, 1.0]
  h: [1.0, 3.0]
workspace:
  x: [-0.5, 0.5, 11]
  y: [-0.5, 0.5, 11]
objectives: [coverage]
constraints: {reachable: 1.0, nonsingular: 1.0}
"""

# planar 4RR with an anti-backlash reserve: coverage well below 1, depends on a and l.
PLANAR = """\
robot:
  platform: {kind: point2d}
  drives: {T_min: 2, T_max: 10}
  legs:
    - {kind: rotary, base: ["${0.25 - a/2}", "${0.25 - a/2}"], l1: "${l}", l2: 0.6, branch: 1}
    - {kind: rotary, base: ["${0.25 + a/2}", "${0.25 - a/2}"], l1: "${l}", l2: 0.6, branch: 1}
    - {kind: rotary, base: ["${0.25 + a/2}", "${0.25 + a/2}"], l1: "${l}", l2: 0.6, branch: 1}
    - {kind: rotary, base: ["${0.25 - a/2}", "${0.25 + a/2}"], l1: "${l}", l2: 0.6, branch: 1}
variables:
  a: [0.3, 0.8]
  l: [0.4, 0.8]
workspace:
  x: [-0.1, 0.6, 15]
  y: [-0.1, 0.6, 15]
objectives: [coverage]
"""


def invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def write(tmp_path: Path, text: str, name: str = "d.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def side(p: np.ndarray, a, b) -> np.ndarray:
    """Sign of the orientation of (a, b, p) for points p (P, 2)."""
    return np.sign((b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0]))


def triangle_coverage_oracle(t: float, h: float) -> float:
    """Largest share of the 11×11 grid in one cell of the three lines through pairs of bases
    (geometry only: the good sign vector is constant on each cell)."""
    xs = np.linspace(-0.5, 0.5, 11)
    p = np.array([(x, y) for x in xs for y in xs])
    b = [(-1.0, -1.0), (1.0, -1.0), (t, h)]
    cells = np.stack([side(p, b[0], b[1]), side(p, b[1], b[2]), side(p, b[2], b[0])], axis=1)
    on_line = np.any(cells == 0, axis=1)
    _, counts = np.unique(cells[~on_line], axis=0, return_counts=True)
    return counts.max() / p.shape[0]


@pytest.mark.parametrize("t, h", [(0.0, 2.5), (0.3, 2.5), (-0.6, 1.5), (0.1, 2.2), (0.9, 3.0)])
def test_coverage_of_the_triangle_toy_matches_geometry(tmp_path, t, h):
    spec = load_design(write(tmp_path, TRIANGLE))
    e = evaluate_design(spec, np.array([t, h]))
    assert e.objectives[0] == pytest.approx(triangle_coverage_oracle(t, h), abs=1e-12)


def test_de_finds_the_known_optimum_of_the_triangle_toy(tmp_path):
    spec = load_design(write(tmp_path, TRIANGLE))
    run = design_robot(spec, tmp_path / "o.h5", seed=3, maxiter=15)
    t, h = run.best_x
    assert run.best.evaluation.objectives[0] == 1.0
    assert h > 2 and abs(t) < (h - 2) / 3  # the analytic optimum set
    # the box's middle (t, h) = (0, 2) is not optimal: the search did the work
    assert evaluate_design(spec, np.array([0.0, 2.0])).objectives[0] < 1.0


def test_objective_equals_rpmap_areas_on_the_written_robot(tmp_path):
    design = write(tmp_path, PLANAR)
    best = tmp_path / "best.yaml"
    r = invoke(
        ["design", design, "-o", tmp_path / "d.h5", "--seed", 2, "--maxiter", 2, "--popsize", 4,
         "--best-yaml", best, "--json"]
    )
    assert r.exit_code == 0, r.output
    reported = json.loads(r.output)["objectives"]["coverage"]
    assert 0 < reported < 1
    grid = ["--grid", "x=-0.1:0.6:15", "--grid", "y=-0.1:0.6:15"]
    r = invoke(["areas", best, "-o", tmp_path / "m.h5", "-j", 1, *grid])
    assert r.exit_code == 0, r.output
    mf = read_map(tmp_path / "m.h5")
    assert reported == pytest.approx(mf.good_count.max() / np.prod(mf.shape), abs=1e-12)
    df = read_design_file(tmp_path / "d.h5")
    assert df.level[df.best] == 1 and df.objectives[df.best, 0] == reported
    assert isinstance(rpmap.read_result(tmp_path / "d.h5"), rpmap.DesignFile)
    assert df.attrs["best_robot_yaml"] in best.read_text()
    assert df.attrs["robot_yaml"] == design.read_text()
    assert not journal_path(tmp_path / "d.h5").exists()


def test_payload_equals_rpmap_capacity_on_the_written_robot(tmp_path):
    # the triangle toy with the payload objective for a load set, over the poses of a disc: the
    # reported payload must be what `rpmap capacity` gives on the --best-yaml robot (its own job
    # and file), as max over s of the min margin over the disc's poses
    text = TRIANGLE.replace(
        "objectives: [coverage]",
        "disc: {centre: [0.1, 0.0], radius: 0.45}\n"
        "objectives:\n  - payload: {F: [0.5, -0.25], box: [1.0, 0.5]}",
    )
    design = write(tmp_path, text)
    best = tmp_path / "best.yaml"
    r = invoke(
        ["design", design, "-o", tmp_path / "d.h5", "--seed", 2, "--maxiter", 2, "--popsize", 4,
         "--best-yaml", best, "--json"]
    )
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    reported = summary["objectives"]["payload"]
    assert summary["feasible"] and math.isfinite(reported)
    load = ["--load", "0.5,-0.25", "--load-box", "1.0,0.5"]
    r = invoke(["capacity", best, *load, "-o", tmp_path / "c.h5", "-j", 1, "-q"])
    assert r.exit_code == 0, r.output
    cf = read_capacity(tmp_path / "c.h5")
    (_, xs, _), (_, ys, _) = cf.axes
    x, y = np.meshgrid(xs, ys, indexing="ij")
    disc = np.hypot(x - 0.1, y) <= 0.45
    assert 0 < disc.sum() < disc.size and cf.reachable[disc].all()
    margins = np.array([cf.margin(k)[disc] for k in range(len(cf.sign_strings))])  # (S, poses)
    assert np.isfinite(margins).all()
    assert reported == pytest.approx(margins.min(axis=1).max(), rel=1e-6, abs=1e-9)


def test_same_seed_same_result_for_any_workers(tmp_path):
    spec = load_design(write(tmp_path, PLANAR))
    runs = [
        design_robot(spec, tmp_path / f"{k}.h5", seed=5, maxiter=2, popsize=3, workers=w)
        for k, w in enumerate((1, 2, 1))
    ]
    files = [read_design_file(tmp_path / f"{k}.h5") for k in range(3)]
    for f in files[1:]:
        np.testing.assert_array_equal(f.parameters, files[0].parameters)
        np.testing.assert_array_equal(f.objectives, files[0].objectives)
        assert f.best == files[0].best
    other = design_robot(spec, tmp_path / "x.h5", seed=6, maxiter=2, popsize=3)
    assert not np.array_equal(other.result.records[0].x, runs[0].result.records[0].x)


def test_resume_replays_the_interrupted_run_from_the_journal(tmp_path, monkeypatch):
    spec = load_design(write(tmp_path, PLANAR))
    whole = design_robot(spec, tmp_path / "whole.h5", seed=4, maxiter=3, popsize=3)
    out = tmp_path / "cut.h5"
    batches = []

    def stop_after_two(count):
        batches.append(count)
        if len(batches) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        design_robot(spec, out, seed=4, maxiter=3, popsize=3, progress=stop_after_two)
    assert journal_path(out).exists() and not out.exists()
    calls = []
    real = search_module.evaluate_design
    monkeypatch.setattr(
        search_module, "evaluate_design", lambda *a, **k: calls.append(1) or real(*a, **k)
    )
    resumed = design_robot(spec, out, seed=4, maxiter=3, popsize=3, resume=True)
    a, b = read_design_file(tmp_path / "whole.h5"), read_design_file(out)
    np.testing.assert_array_equal(a.parameters, b.parameters)
    np.testing.assert_array_equal(a.objectives, b.objectives)
    assert b.best == a.best and resumed.best_x.tolist() == whole.best_x.tolist()
    assert len(calls) <= len(a.parameters) - sum(batches)  # the first two batches came cached


def test_resume_refuses_a_changed_design(tmp_path):
    design = write(tmp_path, PLANAR)
    out = tmp_path / "o.h5"
    spec = load_design(design)
    with pytest.raises(KeyboardInterrupt):
        design_robot(spec, out, seed=1, maxiter=2, popsize=3, progress=_interrupt)
    write(tmp_path, PLANAR.replace("l: [0.4, 0.8]", "l: [0.4, 0.9]"))
    r = invoke(["design", design, "-o", out, "--maxiter", 2, "--popsize", 3, "--seed", 1,
                "--resume"])
    assert r.exit_code == 2 and "design_yaml" in r.output and len(r.output.splitlines()) == 1


def _interrupt(count):
    raise KeyboardInterrupt


def test_pareto_front_with_nsga2_is_deterministic_and_non_dominated(tmp_path):
    pytest.importorskip("optuna")
    text = PLANAR.replace("objectives: [coverage]", "objectives: [coverage, conditioning]")
    spec = load_design(write(tmp_path, text))
    a = design_robot(spec, tmp_path / "a.h5", seed=7, maxiter=2, popsize=3)
    b = design_robot(spec, tmp_path / "b.h5", seed=7, maxiter=2, popsize=3, workers=2)
    xa = np.array([r.x for r in a.result.records])
    np.testing.assert_array_equal(xa, np.array([r.x for r in b.result.records]))
    df = read_design_file(tmp_path / "a.h5")
    assert df.attrs["method"] == "nsga2" and df.objectives.shape[1] == 2
    coarse = df.level == 0
    obj, feasible = df.objectives[coarse], df.feasible[coarse]
    for i in np.flatnonzero(df.pareto[coarse]):  # brute force: nobody dominates a front member
        assert not any(
            np.all(obj[j] >= obj[i]) and np.any(obj[j] > obj[i]) for j in np.flatnonzero(feasible)
        )
    assert df.pareto[coarse].any()
    r = invoke(["plot", "design", tmp_path / "a.h5", "-o", tmp_path / "a.png"])
    assert r.exit_code == 0 and (tmp_path / "a.png").stat().st_size > 10_000


def test_pareto_front_small_example():
    obj = np.array([[1, 0], [0, 1], [0.5, 0.5], [0.4, 0.4], [2, -1]], dtype=float)
    feasible = np.array([True, True, True, True, False])
    assert pareto_front(obj, feasible).tolist() == [True, True, True, False, False]


def test_expressions_are_evaluated_over_a_whitelist():
    tree = parse_expression("r * cos(twist + 2*pi*3/8) - sqrt(4) ** 2 / -2", {"r", "twist"})
    value = evaluate_expression(tree, {"r": 0.5, "twist": 0.1})
    assert value == pytest.approx(0.5 * math.cos(0.1 + 2 * math.pi * 3 / 8) + 2)
    for bad in ("__import__('os')", "r.real", "x", "r if r else 1", "[r]", "'a'", "r // 2",
                "sin(r, r)", "lambda: 1", "r; r"):
        with pytest.raises(ExpressionError):
            parse_expression(bad, {"r"})


@pytest.mark.parametrize(
    "change, where",
    [
        (("objectives: [coverage]", "objectives: [beauty]"), "objectives[0]"),
        (("h: [1.0, 3.0]", "h: [3.0, 1.0]"), "variables.h"),
        (('"${h}"', '"${h.real}"'), "robot.legs[2].base[1]"),
        (('"${h}"', '"${open(h)}"'), "robot.legs[2].base[1]"),
        (('"${h}"', '"${q}"'), "robot.legs[2].base[1]"),
        (("constraints:", "constrains:"), "constrains"),
        (("x: [-0.5, 0.5, 11]", "x: [0.5, -0.5, 11]"), "workspace.x"),
        (("drives: {T_min: 1.0e-6", "drives: {T_min: -1"), "robot.drives.T_min"),
        (("base: [-1, -1]", 'base: ["${t - 5}", -1, 0]'), "robot.legs[0].base"),
        (("reachable: 1.0", "reachable: 2.0"), "constraints.reachable"),
        (("  h: [1.0, 3.0]\n", "  h: [1.0, 3.0]\n  unused: [0, 1]\n"), "variables"),
    ],
)
def test_bad_design_files_are_one_line_exit_2(tmp_path, change, where):
    assert change[0] in TRIANGLE
    design = write(tmp_path, TRIANGLE.replace(*change, 1))
    r = invoke(["design", design, "-o", tmp_path / "o.h5"])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and f"{design}: {where}" in lines[0], lines


def test_robot_file_gives_the_same_design_as_the_inline_robot(tmp_path):
    import yaml

    data = yaml.safe_load(TRIANGLE)
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(data.pop("robot")), encoding="utf-8")
    data["robot_file"] = "robot.yaml"
    by_file = load_design(write(tmp_path, yaml.safe_dump(data, sort_keys=False), "by_file.yaml"))
    inline = load_design(write(tmp_path, TRIANGLE))
    x = np.array([0.2, 2.4])
    assert yaml.safe_load(by_file.robot_yaml(x)) == yaml.safe_load(inline.robot_yaml(x))
    a, b = evaluate_design(by_file, x), evaluate_design(inline, x)
    assert a.objectives.tolist() == b.objectives.tolist() and a.best_sign == b.best_sign
