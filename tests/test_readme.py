"""README claims that can be checked mechanically: its YAML example loads, the files it names exist,
its test command is the one CI runs."""

from __future__ import annotations

import re

import numpy as np

from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot_text
from tests.conftest import ROOT

README = (ROOT / "README.md").read_text()


def test_yaml_example_is_a_valid_robot():
    block = re.search(r"```yaml\n(.*?)```", README, re.S).group(1)
    robot = load_robot_text(block, "README example")
    assert robot.n == 4 and robot.m == 3
    assert robot.T_max.tolist() == [25, 20, 20, 20]
    kin = evaluate_kinematics(robot, np.array([[0.3, 0.3, 0.0]]))
    assert kin.reachable.all()


def test_named_files_exist():
    for path in set(re.findall(r"\b((?:robots|configs|docs/img)/[\w./-]+\.(?:yaml|png))", README)):
        assert (ROOT / path).exists(), path


def test_ci_runs_the_readme_test_command():
    command = 'pip install -e ".[test]" && python -m pytest'
    assert command in README
    assert command in (ROOT / ".ci" / "run").read_text()
