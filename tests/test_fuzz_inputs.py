"""Fuzzing: mutated robot files never crash the CLI — exit 0 (still valid) or 2 with one line."""

from __future__ import annotations

import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rpmap.cli import main
from tests.conftest import ROBOTS, SHIPPED
from tests.yaml_mutations import mutate

NASTY_VALUES = [
    None,
    True,
    "text",
    "",
    float("nan"),
    float("inf"),
    -float("inf"),
    1e300,
    -1.0,
    0,
    0.0,
    -0,
    [],
    [1],
    [1, 2, 3, 4],
    {},
    {"a": 1},
    10**30,
    "1e6",
    "!!python/none",
]


@st.composite
def mutated_robot(draw):
    name = draw(st.sampled_from(SHIPPED))
    doc = yaml.safe_load((ROBOTS / f"{name}.yaml").read_text())
    mutate(draw, doc, NASTY_VALUES, [-1, 0, 1e-12, 1e12, 10, -10], [0.1, "a", None])
    return yaml.safe_dump(doc)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=mutated_robot())
def test_mutated_robot_files_exit_0_or_2_with_one_line(text, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    for args in (["robot", "check", str(path)], ["robot", "show", str(path)]):
        result = CliRunner().invoke(main, args)
        assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
        assert result.exit_code in (0, 2), result.output
        if result.exit_code == 2:
            lines = result.output.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("rpmap: error: "), result.output
            assert str(path) in lines[0]


@given(
    tag=st.sampled_from(
        [
            "!!python/object/apply:os.system ['true']",
            "!!python/name:os.system",
            "!!binary aGVsbG8=",
            "!!set {a, b}",
            "&a [*a]",
        ]
    )
)
@settings(
    max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
def test_yaml_tags_are_refused_or_rejected_cleanly(tag, tmp_path):
    text = (ROBOTS / "planar_4rr.yaml").read_text().replace("name: planar_4rr", f"name: {tag}")
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    result = CliRunner().invoke(main, ["robot", "check", str(path)])
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1, result.output
