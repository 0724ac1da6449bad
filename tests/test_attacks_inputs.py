"""Attacks on the input side (issue 15): hostile YAML and CSV files, hostile sizes and option values.

Every CLI case runs under a time limit (SIGALRM: a hang is a failure, not a stuck suite), must give
exit status 0 or one line ``rpmap: error: …`` with exit 2 and no traceback, and must leave every
input file byte for byte as it was.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.errors import RobotFileError
from rpmap.feasibility import DriveBounds, make_engine
from rpmap.feasibility.qp import QPEngine
from rpmap.forces.cycle import MAX_SAMPLES, read_cycle
from rpmap.grid import build_axes, iter_pose_chunks
from rpmap.inputfile import (
    MAX_ALIAS_NODES,
    MAX_YAML_DEPTH,
    describe_value,
    parse_yaml_text,
)
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.robot.loader import load_robot_text
from rpmap.robot.model import MAX_LEGS

ROOT = Path(__file__).resolve().parents[1]
PLANAR_3RR = ROOT / "robots" / "planar_3rr.yaml"
PLANAR_4RR = ROOT / "robots" / "planar_4rr.yaml"
CROSSHEAD = ROOT / "robots" / "crosshead.yaml"
CIRCLE_3RR = ROOT / "configs" / "circle_3rr.yaml"
#: Seconds any one command may take here.
COMMAND_SECONDS = 20

#: 9 levels of 9 aliases in one value: 9⁹ ≈ 3.9e8 strings once expanded, from under 825 bytes.
BILLION_LAUGHS = (
    '[&l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"], '
    + ", ".join(f"&l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, 10))
    + "]"
)


def without_description() -> str:
    """planar_3rr.yaml without its ``description`` line (the tests give their own)."""
    lines = PLANAR_3RR.read_text().splitlines(keepends=True)
    return "".join(ln for ln in lines if not ln.startswith("description:"))


@contextlib.contextmanager
def time_limit(seconds: float):
    """Fail (TimeoutError) instead of hanging when the block takes longer than ``seconds``."""

    def expire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def snapshot(paths) -> dict[str, bytes | None]:
    out = {}
    for p in paths:
        p = Path(p)
        out[str(p)] = p.read_bytes() if p.is_file() else None
    return out


def run(args, inputs=()):
    """``rpmap ARGS`` in-process under :data:`COMMAND_SECONDS`; inputs must stay unchanged."""
    before = snapshot(inputs)
    with time_limit(COMMAND_SECONDS):
        result = CliRunner().invoke(main, [str(a) for a in args])
    assert not isinstance(result.exception, TimeoutError), f"hangs: {args}"
    assert snapshot(inputs) == before, f"an input file changed: {args}"
    assert "Traceback" not in result.output, result.output
    return result


def assert_one_line_error(result, *fragments: str) -> str:
    """Exit 2, one line starting with 'rpmap: error:' holding every fragment, no traceback."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("rpmap: error: "), result.output
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


# ---------------------------------------------------------------------------------------------
# class 2: hangs (alias bombs, deep nesting, special files)


def test_billion_laughs_robot_file_is_refused_at_once(tmp_path):
    path = tmp_path / "robot.yaml"
    # the error names the value: "description: must be a string, got [...]"
    path.write_text(without_description() + f"description: {BILLION_LAUGHS}\n")
    assert len(BILLION_LAUGHS) < 825
    started = time.perf_counter()
    result = run(["robot", "check", path], [path])
    assert_one_line_error(result, str(path), f"aliases expand to more than {MAX_ALIAS_NODES}")
    assert time.perf_counter() - started < 2.0


def test_billion_laughs_as_stored_robot_text_is_refused():
    """The robot text stored in a map goes through the same loader (plot, trajectory --areas)."""
    with time_limit(5), pytest.raises(RobotFileError, match="aliases expand"):
        load_robot_text(f"name: {BILLION_LAUGHS}\n", source="M.h5:robot_yaml")


def test_an_error_message_never_builds_the_repr_of_a_huge_value():
    """A value of 10¹⁰ shared nodes (no alias limit in the way): described in microseconds."""
    value = ["lol"]
    for _ in range(10):
        value = [value] * 10
    with time_limit(2):
        text = describe_value(value)
    assert len(text) <= 60 and text.startswith("[[[[[[[[[[['lol'], ['lol']")
    assert describe_value([1, 2, 3]) == repr([1, 2, 3])
    assert describe_value({"a": (1,)}) == repr({"a": (1,)})


@pytest.mark.parametrize("depth", [MAX_YAML_DEPTH + 1, 100_000])
def test_deep_nesting_is_refused_before_recursion(tmp_path, depth):
    path = tmp_path / "robot.yaml"
    path.write_text("name: " + "[" * depth + "]" * depth + "\n")
    assert_one_line_error(
        run(["robot", "check", path], [path]), f"nested more than {MAX_YAML_DEPTH}"
    )
    # the same depth less one is only a wrong value, not a refusal of the file
    ok_depth = MAX_YAML_DEPTH - 1
    path.write_text(without_description() + "description: " + "[" * ok_depth + "]" * ok_depth)
    assert_one_line_error(run(["robot", "check", path], [path]), "description: must be a string")


def test_recursive_alias_is_refused(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(without_description() + "description: &d [1, *d]\n")
    assert_one_line_error(run(["robot", "check", path], [path]), "alias *d refers to a node")


def test_fifo_device_and_directory_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "robot.yaml"
    os.mkfifo(fifo)
    for path, kind in [(fifo, "a FIFO"), ("/dev/zero", "a character device")]:
        assert_one_line_error(run(["robot", "check", path]), "not a regular file", kind)
    cycle_fifo = tmp_path / "cycle.csv"
    os.mkfifo(cycle_fifo)
    with time_limit(5):
        with pytest.raises(RobotFileError, match="a directory"):
            read_cycle(tmp_path, ("x", "y"))
        result = run(["kinematics", PLANAR_3RR, "--poses", cycle_fifo])
    assert_one_line_error(result, "not a regular file (a FIFO)")


def test_a_large_yaml_file_is_refused_before_reading(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(PLANAR_3RR.read_text() + "#" * (1 << 20) + "\n")
    assert_one_line_error(run(["robot", "check", path], [path]), "too large")


# ---------------------------------------------------------------------------------------------
# class 6: duplicate keys (the last one used to win silently)


def test_duplicate_key_in_robot_file_names_line_and_key(tmp_path):
    text = PLANAR_3RR.read_text().replace("  T_max: 50\n", "  T_max: 50\n  T_max: 5\n")
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    line = text.splitlines().index("  T_max: 5") + 1
    assert_one_line_error(
        run(["robot", "check", path], [path]), str(path), f"line {line}: duplicate key 'T_max'"
    )


def test_duplicate_key_in_flow_mapping_and_merge_keys(tmp_path):
    with pytest.raises(RobotFileError, match=r"line 1: duplicate key 'x'"):
        parse_yaml_text("{x: 1, y: 2, x: 3}", "f.yaml")
    # a merge key's values are overridden by explicit keys: YAML's own rule, not a duplicate
    assert parse_yaml_text("base: &b {x: 1, y: 2}\nother: {<<: *b, x: 5}\n")["other"] == {
        "x": 5,
        "y": 2,
    }


def test_duplicate_key_in_cycle_and_config_files(tmp_path):
    cycle = tmp_path / "cycle.yaml"
    cycle.write_text(CIRCLE_3RR.read_text() + "load: {constant: [0.0, 0.0]}\n")
    out = tmp_path / "t.h5"
    result = run(["trajectory", PLANAR_3RR, cycle, "-q", "-o", out], [cycle, PLANAR_3RR])
    assert_one_line_error(result, str(cycle), "duplicate key 'load'")
    assert not out.exists()
    config = tmp_path / "config.yaml"
    config.write_text("task: isotropic\ntask: max-k11\n")
    result = run(["stiffness", "control", PLANAR_3RR, "--config", config], [config])
    assert_one_line_error(result, str(config), "line 2: duplicate key 'task'")


# ---------------------------------------------------------------------------------------------
# class 5: text that is not UTF-8, an empty --pose

LATIN1 = "x,y\n0.1,0.2\n# caf\xe9\n".encode("latin-1")


def test_non_utf8_poses_csv(tmp_path):
    path = tmp_path / "poses.csv"
    path.write_bytes(LATIN1)
    offset = LATIN1.index(b"\xe9")
    result = run(["kinematics", PLANAR_3RR, "--poses", path], [path])
    assert_one_line_error(result, str(path), f"not UTF-8 text: byte 0xe9 at byte offset {offset}")


def test_non_utf8_cycle_yaml_and_csv(tmp_path):
    cycle = tmp_path / "cycle.yaml"
    cycle.write_bytes(CIRCLE_3RR.read_bytes() + "# r\xe9sum\xe9\n".encode("latin-1"))
    result = run(["trajectory", PLANAR_3RR, cycle, "-q", "-o", tmp_path / "t.h5"], [cycle])
    assert_one_line_error(result, str(cycle), "not UTF-8 text: byte 0xe9")
    csv_cycle = tmp_path / "cycle.csv"
    csv_cycle.write_bytes(b"t,x,y\n0,0,0\n1,0.1,\xff\n")
    result = run(["trajectory", PLANAR_3RR, csv_cycle, "-q", "-o", tmp_path / "t.h5"], [csv_cycle])
    assert_one_line_error(result, str(csv_cycle), "not UTF-8 text: byte 0xff")


def test_non_utf8_measurements_and_config(tmp_path):
    readings = tmp_path / "readings.csv"
    readings.write_bytes(b"pose,x,y,F_x,F_y\nA,0.3,0.25,7.4,-0.3\nB\xfe,0.31,0.25,7.0,0.6\n")
    result = run(["stiffness", "estimate", readings], [readings])
    assert_one_line_error(result, str(readings), "not UTF-8 text: byte 0xfe")
    config = tmp_path / "config.yaml"
    config.write_bytes("task: isotropic # \xe9\n".encode("latin-1"))
    result = run(["stiffness", "control", PLANAR_3RR, "--config", config], [config])
    assert_one_line_error(result, str(config), "not UTF-8 text")


@pytest.mark.parametrize("command", [["kinematics"], ["robot", "draw", "-o", "r.png"]])
def test_empty_pose_is_one_line(tmp_path, monkeypatch, command):
    monkeypatch.chdir(tmp_path)
    result = run([*command, PLANAR_3RR, "--pose", ""])
    assert_one_line_error(result, "--pose ''", "give 2 values")
    assert not (tmp_path / "r.png").exists()


# ---------------------------------------------------------------------------------------------
# class 4: sizes refused before anything is allocated


@pytest.mark.parametrize(
    "command",
    [
        ["areas", PLANAR_3RR],
        ["capacity", PLANAR_3RR],
        ["stiffness", "control", PLANAR_4RR, "--task", "isotropic"],
    ],
    ids=["areas", "capacity", "stiffness-control"],
)
def test_huge_grids_are_refused(tmp_path, command):
    out = tmp_path / "out.h5"
    result = run([*command, "--grid", "x=0:1:1000000000000", "-o", out])
    assert_one_line_error(result, "NUM must be <= 100000")
    # every axis within its limit, the product beyond 2^31 poses: refused, --force or not
    grids = ["--grid", "x=-0.4:0.4:100000", "--grid", "y=-0.4:0.4:100000"]
    for force in ([], ["--force"]) if command[0] == "areas" else ([],):
        result = run([*command, *grids, *force, "-o", out])
        assert_one_line_error(result, "1e+10 poses", "2^31")
    assert not out.exists()


def integer_options() -> list[tuple[tuple[str, ...], click.Option]]:
    """(command words, option) for every option of the ``rpmap`` command tree that takes an
    integer, found by walking the tree (a new integer option is found too); ``-v``-style count
    options take no value and are left out."""
    found: list[tuple[tuple[str, ...], click.Option]] = []

    def walk(command: click.Command, words: tuple[str, ...]) -> None:
        ctx = click.Context(command)
        if isinstance(command, click.Group):
            for name in command.list_commands(ctx):
                walk(command.get_command(ctx, name), (*words, name))
        for param in command.params:
            if (
                isinstance(param, click.Option)
                and isinstance(param.type, click.types.IntParamType)
                and not param.count
            ):
                found.append((words, param))

    walk(main, ())
    return found


INTEGER_OPTIONS = integer_options()


@pytest.mark.parametrize(
    "words, option", INTEGER_OPTIONS, ids=[" ".join([*w, o.opts[-1]]) for w, o in INTEGER_OPTIONS]
)
def test_every_integer_option_is_bounded_and_refuses_values_outside(words, option):
    """Every integer option has a minimum and a maximum (click.IntRange; its default inside):
    0, negatives, 10¹⁵ and the values just outside are one line (``rpmap: error: Invalid value
    for '--opt' …``) and exit 2 while the command line is read — the command never runs, so
    nothing is allocated."""
    assert isinstance(option.type, click.IntRange), f"{option.opts}: no bounds"
    low, high = option.type.min, option.type.max
    assert low is not None and high is not None, f"{option.opts}: bounds {low}, {high}"
    assert not option.type.min_open and not option.type.max_open
    if option.default is not None:
        assert low <= option.default <= high
    command = main
    for word in words:
        command = command.get_command(click.Context(command), word)
    arguments = [
        "X" for p in command.params if isinstance(p, click.Argument) and p.required
    ]  # never read: the option comes first and fails first
    name = option.opts[-1]
    outside = sorted(v for v in {low - 1, high + 1, 0, -1, -(10**15), 10**15} if not low <= v <= high)
    for value in outside:
        result = run([*words, name, str(value), *arguments])
        line = assert_one_line_error(result, "Invalid value for ", f"{value} is not in the range")
        assert f"'{name}'" in line, line


def test_sizes_made_of_bounded_options_are_refused_before_anything_runs(tmp_path):
    """Products of options within their bounds that would still allocate too much: chunks of a
    grid (--chunk-size 1 on 10⁷ poses), perturbed cycles × cycle points, directions × poses,
    control steps of a simulation and integrator steps per control period — one line each,
    exit 2, no file written."""
    crosshead = ROOT / "robots" / "crosshead.yaml"
    cycle = ROOT / "configs" / "crosshead_cycle.yaml"
    out = tmp_path / "out.h5"
    cases = [
        (
            ["areas", PLANAR_3RR, "--grid", "x=-0.4:0.4:10000", "--grid", "y=-0.4:0.4:1000",
             "--chunk-size", "1", "--force", "-q", "-o", out],
            "gives 10000000 chunks",
        ),
        (
            ["capacity", PLANAR_3RR, "--grid", "x=-0.4:0.4:10000", "--grid", "y=-0.4:0.4:1000",
             "--chunk-size", "2", "-q", "-o", out],
            "gives 5000000 chunks",
        ),
        (
            ["trajectory", crosshead, cycle, "--samples", "10000", "-q", "-o", out],
            "--samples 10000: 10000 perturbed cycles of",
        ),
        (
            ["stiffness", "eval", PLANAR_4RR, "--grid", "x=0.1:0.4:100", "--grid", "y=0.1:0.4:100",
             "--forces", "1,1,1,1", "--directions", "3600"],
            "--directions 3600: 3600 directions at 10000 poses",
        ),
        (
            ["stiffness", "control", PLANAR_4RR, "--task", "isotropic", "--load", "1,0", "--grid",
             "x=0.1:0.4:100", "--grid", "y=0.1:0.4:100", "--directions", "3600", "-o", out],
            "--directions 3600: 3600 directions at 10000 poses",
        ),
        (
            ["simulate", crosshead, cycle, "--control-period", "1e-9", "--max-step", "1e-9",
             "-o", out],
            "--control-period 1e-09 s gives",
        ),
        (
            ["simulate", crosshead, cycle, "--max-step", "1e-9", "-o", out],
            "--max-step 1e-09 s: more than 1000 integrator steps per control period",
        ),
    ]  # fmt: skip
    for args, message in cases:
        assert_one_line_error(run(args), message)
        assert not out.exists() and not list(tmp_path.iterdir()), args


def test_too_many_pose_rows_are_refused(tmp_path):
    path = tmp_path / "poses.csv"
    path.write_text("x,y\n" + "0.1,0.2\n" * 100_001)
    result = run(["kinematics", PLANAR_3RR, "--poses", path], [path])
    assert_one_line_error(result, "more than 100000 poses")


def test_cycle_with_too_many_samples_is_refused(tmp_path):
    cycle = tmp_path / "cycle.yaml"
    cycle.write_text(
        "time_step: 1.0e-6\nstart: {x: 0.0, y: 0.0}\nsegments:\n  - dwell: {duration: 3}\n"
    )
    with time_limit(5), pytest.raises(RobotFileError, match=f"3e\\+06 samples \\(> {MAX_SAMPLES}"):
        read_cycle(cycle, ("x", "y"))
    result = run(["trajectory", PLANAR_3RR, cycle, "-q", "-o", tmp_path / "t.h5"], [cycle])
    assert_one_line_error(result, "time_step: gives 3e+06 samples")


def test_more_legs_than_the_limit_are_refused(tmp_path):
    legs = "".join(
        f"  - {{kind: rotary, base: [{np.cos(a):.6f}, {np.sin(a):.6f}], l1: 0.6, l2: 0.6}}\n"
        for a in np.linspace(0, 2 * np.pi, MAX_LEGS + 1, endpoint=False)
    )
    path = tmp_path / "robot.yaml"
    path.write_text(
        "platform: {kind: point2d}\nlegs:\n" + legs + "workspace: {x: [0, 0, 1], y: [0, 0, 1]}\n"
    )
    assert_one_line_error(
        run(["robot", "check", path], [path]), f"legs: at most {MAX_LEGS} entries, got 65"
    )


# ---------------------------------------------------------------------------------------------
# class 6: silently misread


def test_duplicate_coordinates_in_poses_header_and_pose(tmp_path):
    path = tmp_path / "poses.csv"
    path.write_text("x,y,x\n0.1,0.2,0.3\n")
    assert_one_line_error(
        run(["kinematics", PLANAR_3RR, "--poses", path], [path]), "column x given twice"
    )
    result = run(["kinematics", PLANAR_3RR, "--pose", "x=0.1,y=0.2,x=0.3"])
    assert_one_line_error(result, "coordinate 'x' given twice")


def test_full_turn_in_two_values_is_refused(tmp_path):
    """psi_deg: [0, 360, 2] is one pose twice; dropping the duplicate leaves no turn to wrap."""
    text = CROSSHEAD.read_text()
    start = text.index("workspace:")
    path = tmp_path / "robot.yaml"
    path.write_text(
        text[:start]
        + "workspace:\n  x: [0.3, 0.3, 1]\n  y: [0.3, 0.3, 1]\n  psi_deg: [0, 360, 2]\n"
    )
    result = run(["areas", path, "-o", tmp_path / "m.h5"], [path])
    assert_one_line_error(result, "'psi'", "same angle")
    result = run(["areas", CROSSHEAD, "--grid", "psi=0:360:2", "-o", tmp_path / "m.h5"])
    assert_one_line_error(result, "same angle")
    # three values on a full turn: the duplicate end dropped, two poses, wrapping
    robot = load_robot(CROSSHEAD)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, ["psi=0:360:3"])
    psi = axes[robot.coordinates.index("psi")]
    assert psi.wraps and np.allclose(np.degrees(psi.values), [0, 180])


def test_exponent_floats_mean_numbers_in_cycle_files_as_in_robot_files(tmp_path):
    cycle = tmp_path / "cycle.yaml"
    cycle.write_text(
        "time_step: 1e-2\nstart: {x: 0.0, y: 0.0}\nsegments:\n"
        "  - line: {to: {x: 1e-1}, duration: 5E-1}\n"
    )
    description = read_cycle(cycle, ("x", "y"))
    assert description.time_step == 0.01 and description.duration == 0.5
    robot = tmp_path / "robot.yaml"
    robot.write_text(PLANAR_3RR.read_text().replace("T_min: 1.0e-6", "T_min: 1e-6"))
    assert load_robot(robot).T_min[0] == 1e-6


@pytest.mark.parametrize(
    "args",
    [
        ["trajectory", PLANAR_3RR, CIRCLE_3RR, "--perturb", "nan"],
        ["trajectory", PLANAR_3RR, CIRCLE_3RR, "--perturb", "inf"],
        ["trajectory", PLANAR_3RR, CIRCLE_3RR, "--t-max", "nan"],
        ["areas", PLANAR_3RR, "--singular-threshold", "nan"],
        ["capacity", PLANAR_3RR, "--load-ball", "-inf"],
        ["stiffness", "control", PLANAR_3RR, "--task", "isotropic-k", "--k", "nan"],
    ],
    ids=["perturb-nan", "perturb-inf", "t-max-nan", "singular-nan", "ball-inf", "k-nan"],
)
def test_non_finite_float_options_are_refused(tmp_path, args):
    result = run([*args, "-o", tmp_path / "out.h5"], [CIRCLE_3RR])
    assert_one_line_error(result, f"{args[-2]} '{args[-1]}': must be a")
    assert not (tmp_path / "out.h5").exists()


def test_deg_suffix_on_a_length_is_refused(tmp_path):
    result = run(["areas", PLANAR_3RR, "--grid", "x_deg=0:0.1:3", "-o", tmp_path / "m.h5"])
    assert_one_line_error(result, "x is a length, in m, not an angle")


# ---------------------------------------------------------------------------------------------
# class 10: the lp engine with a huge force ratio; class 11: the qp retry chain


def _good_and_undecided(robot, engine):
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    poses = np.concatenate([p for _, p in iter_pose_chunks(axes)])
    kin = evaluate_kinematics(robot, poses)
    usable = kin.reachable & (kin.conditioning > 1e-6)
    bounds = DriveBounds(robot.T_min, robot.T_max)
    return engine.test(kin.jacobian[usable], bounds), usable


def test_lp_engine_decides_every_test_at_a_force_ratio_of_1e15():
    """planar_4rr with T_min 1e-9, T_max 1e6: 454 of 1 872 tests were undecided."""
    text = PLANAR_4RR.read_text().replace("T_min: 1.0e-6", "T_min: 1.0e-9")
    text = text.replace("T_max: 10\n", "T_max: 1.0e6\n").replace(", 36]", ", 13]")
    robot = load_robot_text(text)
    lp, usable = _good_and_undecided(robot, make_engine("lp"))
    exact, _ = _good_and_undecided(robot, make_engine("nullspace"))
    assert usable.sum() > 100 and lp.undecided.sum() == 0
    assert np.array_equal(lp.good, exact.good)
    assert 0 < exact.good.sum() < exact.good.size  # both outcomes occur


def five_slider_robot() -> str:
    """A planar robot with 5 sliders in a star and its own bounds on every leg."""
    legs = []
    for k, (t_min, t_max) in enumerate(
        [(1.0, 6.0), (0.5, 4.0), (2.0, 9.0), (1.5, 3.0), (1.0, 8.0)]
    ):
        a = 2 * np.pi * k / 5
        b = a + np.pi / 4
        legs.append(
            f"  - {{kind: slider, base: [{0.15 * np.cos(a):.6f}, {0.15 * np.sin(a):.6f}], "
            f"direction: [{np.cos(a):.6f}, {np.sin(a):.6f}], length: 0.3, branch: 1, "
            f"stroke: [0.0, 0.6], anchor: [{0.05 * np.cos(b):.6f}, {0.05 * np.sin(b):.6f}], "
            f"T_min: {t_min}, T_max: {t_max}}}"
        )
    return (
        "name: five_sliders\nplatform: {kind: planar}\nlegs:\n" + "\n".join(legs) + "\n"
        "workspace:\n  x: [-0.1, 0.1, 3]\n  y: [-0.1, 0.1, 3]\n  psi_deg: [-30, 30, 3]\n"
    )


def test_qp_retry_chain_reaches_a_solver_that_decides():
    """osqp and clarabel (the fallback) stopped after one iteration decide nothing (78 of 864
    tests were left undecided); the chain goes on to piqp and the lp engine's test and decides
    every test, as the exact engine does."""
    robot = load_robot_text(five_slider_robot())
    exact, usable = _good_and_undecided(robot, make_engine("nullspace"))
    assert usable.sum() >= 20 and 0 < exact.good.sum() < exact.good.size
    engine = QPEngine("osqp", settings={"max_iter": 1}, fallback_settings={"max_iter": 1})
    result, _ = _good_and_undecided(robot, engine)
    assert result.undecided.sum() == 0
    assert np.array_equal(result.good, exact.good)


def test_qp_retry_chain_ends_with_the_lp_test(monkeypatch):
    """No QP solver decides anything: the lp engine's HiGHS test, last in the chain, does."""
    import rpmap.feasibility.qp as qp_module

    monkeypatch.setattr(qp_module, "solve_qp_feasibility", lambda *args, **kwargs: (-1, False))
    robot = load_robot_text(five_slider_robot())
    exact, _ = _good_and_undecided(robot, make_engine("nullspace"))
    result, _ = _good_and_undecided(robot, QPEngine("osqp"))
    assert result.undecided.sum() == 0
    assert np.array_equal(result.good, exact.good)
