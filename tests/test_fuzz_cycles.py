"""Fuzzing: mutated cycle files never crash ``rpmap trajectory`` — exit 0 or 2 with one line.

Mutations of the shipped cycles (configs/circle_3rr.yaml with robots/planar_3rr.yaml,
configs/crosshead_cycle.yaml with robots/crosshead.yaml): keys dropped, renamed or retyped,
numbers perturbed (sign, zero, tiny, huge), NaN/inf, wrong list lengths, YAML tags. The crosshead
cycle is sampled coarser than shipped (time_step 0.05 s) to keep the file fast.
"""

from __future__ import annotations

import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rpmap.cli import main
from tests.conftest import ROOT
from tests.yaml_mutations import mutate

CONFIGS = ROOT / "configs"
ROBOTS = ROOT / "robots"
CASES = {
    "circle": (ROBOTS / "planar_3rr.yaml", CONFIGS / "circle_3rr.yaml", {}),
    "crosshead": (ROBOTS / "crosshead.yaml", CONFIGS / "crosshead_cycle.yaml", {"time_step": 0.05}),
}
NASTY_VALUES = [
    None,
    True,
    "text",
    "",
    float("nan"),
    float("inf"),
    -float("inf"),
    1e300,
    -1e300,
    -1.0,
    0,
    0.0,
    [],
    [1],
    [1, 2, 3, 4, 5],
    [float("nan"), 0],
    {},
    {"x": 1},
    {"line": {}},
    10**30,
    "1e6",
    "accelerate",
]
FACTORS = [-1, 0, 1e-12, 1e12, 10, -10, 1 + 1e-12, float("nan")]


@st.composite
def mutated_cycle(draw):
    case = draw(st.sampled_from(sorted(CASES)))
    robot, cycle, overrides = CASES[case]
    doc = yaml.safe_load(cycle.read_text())
    doc.update(overrides)
    mutate(draw, doc, NASTY_VALUES, FACTORS, [0.1, "a", None, float("inf")])
    flags = draw(st.sampled_from([["--no-dynamics"], [], ["--method", "B"], ["--sign", "+-+"]]))
    return case, robot, yaml.safe_dump(doc), flags


def assert_clean(result, path) -> None:
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    assert result.exit_code in (0, 2), (result.exit_code, result.output)
    if result.exit_code == 2:
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("rpmap: error: "), result.output


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(case=mutated_cycle())
def test_mutated_cycle_files_exit_0_or_2_with_one_line(case, tmp_path):
    _, robot, text, flags = case
    path = tmp_path / "cycle.yaml"
    path.write_text(text)
    out = tmp_path / "out.h5"
    result = CliRunner().invoke(
        main, ["trajectory", str(robot), str(path), "-q", "-o", str(out), "--t-min", "0.02"] + flags
    )
    assert_clean(result, path)


@given(
    tag=st.sampled_from(
        [
            "!!python/object/apply:os.system ['true']",
            "!!python/name:os.system",
            "!!binary aGVsbG8=",
            "!!set {a, b}",
            "&a [*a]",
            "!!timestamp 2001-12-14",
            "!custom 1",
        ]
    ),
    where=st.sampled_from(["time_step", "radius", "points"]),
)
@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
def test_yaml_tags_are_rejected_cleanly(tag, where, tmp_path):
    if where == "time_step":
        robot = ROBOTS / "crosshead.yaml"
        text = (CONFIGS / "crosshead_cycle.yaml").read_text()
        text = text.replace("time_step: 0.01", f"time_step: {tag}")
    else:
        robot = ROBOTS / "planar_3rr.yaml"
        text = (CONFIGS / "circle_3rr.yaml").read_text()
        text = text.replace("radius: 0.1", f"radius: {tag}").replace(
            "points: 100", "points: 100" if where == "radius" else f"points: {tag}"
        )
    path = tmp_path / "cycle.yaml"
    path.write_text(text)
    result = CliRunner().invoke(
        main, ["trajectory", str(robot), str(path), "-q", "-o", str(tmp_path / "o.h5")]
    )
    assert result.exit_code == 2, result.output
    assert_clean(result, path)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    junk=st.one_of(
        st.text(st.characters(blacklist_categories=("Cs",)), max_size=40),
        st.sampled_from(["[", "{a: [1, 2", "- - -", "\t\tx: 1", "%YAML 9.9\n---\n", "---\n..."]),
    )
)
def test_garbage_cycle_text_is_rejected_cleanly(junk, tmp_path):
    path = tmp_path / "cycle.yaml"
    path.write_text(junk)
    result = CliRunner().invoke(
        main,
        [
            "trajectory",
            str(ROBOTS / "planar_3rr.yaml"),
            str(path),
            "-q",
            "-o",
            str(tmp_path / "o.h5"),
        ],
    )
    assert result.exit_code == 2, result.output
    assert_clean(result, path)


EXTREME = ["nan", "inf", "-inf", "0", "-1", "1e-300", "1e300", "1e-12", "3"]


@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    t_min=st.sampled_from(EXTREME + [None]),
    t_max=st.sampled_from(EXTREME + [None]),
    case=st.sampled_from(sorted(CASES)),
)
def test_extreme_drive_bounds_exit_0_or_2_with_one_line(t_min, t_max, case, tmp_path):
    robot, cycle, overrides = CASES[case]
    doc = yaml.safe_load(cycle.read_text())
    doc.update(overrides)
    path = tmp_path / "cycle.yaml"
    path.write_text(yaml.safe_dump(doc))
    args = [
        "trajectory",
        str(robot),
        str(path),
        "-q",
        "--no-dynamics",
        "-o",
        str(tmp_path / "o.h5"),
    ]
    if t_min is not None:
        args += ["--t-min", t_min]
    if t_max is not None:
        args += ["--t-max", t_max]
    result = CliRunner().invoke(main, args)
    assert_clean(result, path)
    if t_max == "nan" or t_min in ("nan", "inf", "0", "-1"):
        assert result.exit_code == 2
