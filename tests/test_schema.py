"""The JSON Schemas of the robot and cycle files (``rpmap robot schema``) against the loaders.

What is guaranteed, and checked here on the shipped files and on fuzzed mutations of them:

- **loader accepts ⇒ schema valid**: an editor never flags a file rpmap reads (equivalently, a
  file the schema refuses is refused by the loader);
- **structural refusals agree**: where the loader refuses a file for a reason the schema states —
  an unknown or missing key, a value of the wrong type, shape or sign, a choice that is none, the
  rules between keys the schema spells out (its message is one of :data:`STRUCTURAL`) — the
  schema refuses it too; mutations that always make such a file (:func:`mutate_structure`: an
  unknown key, a renamed key, another type, a bad choice) are refused by both.

"schema valid ⇒ loader accepts" does not hold and is not tested: the loader also checks what JSON
Schema cannot state (NaN, T_max > T_min, a zero vector, continuity of a cycle, ...).
"""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from collections import defaultdict
from functools import cache

import jsonschema
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rpmap.cli import main
from rpmap.errors import RobotFileError
from rpmap.forces.cycle import parse_cycle
from rpmap.forces.cycle_schema import cycle_schema
from rpmap.robot import LEG_KINDS, PLATFORM_KINDS, load_robot
from rpmap.robot.json_schema import leg_kinds_on, leg_schema, robot_schema
from rpmap.robot.loader import parse_robot
from tests.conftest import ROOT
from tests.yaml_mutations import get_parent, mutate, mutate_structure, paths

ROBOT_FILES = sorted((ROOT / "robots").glob("*.yaml"))
CYCLE_FILES = sorted(
    p for p in (ROOT / "configs").glob("*.yaml") if not p.name.startswith("stiffness_")
)
#: Each shipped cycle with the robot it is written for.
CYCLE_ROBOT = {
    "circle_3rr.yaml": "planar_3rr.yaml",
    "circle_3rr_timed.yaml": "planar_3rr_masses.yaml",
    "crosshead_cycle.yaml": "crosshead.yaml",
    "octapod_cycle.yaml": "octapod.yaml",
}
NASTY_VALUES = [None, True, "text", "", float("nan"), float("inf"), -float("inf"), 1e300, -1.0,
                0, 0.0, [], [1], [1, 2, 3, 4], {}, {"a": 1}, 10**30, "1e6", "2.5E-3", "1e6x",
                {"line": {}}, "accelerate", 1.0, -1]  # fmt: skip
FACTORS = [-1, 0, 1e-12, 1e12, 10, -10, 1 + 1e-12, float("nan")]

#: Loader messages (their start) for refusals the schema states.
STRUCTURAL = re.compile(
    "|".join(
        [
            r"unknown (key|coordinate|segment kind)",
            r"missing (required key|coordinate)",
            r"keys must be strings",
            r"must be (a mapping|a non-empty list|a string|one of|a number|a list of|> 0|>= \d"
            r"|≥ 0|\+1 or -1|\[min, max, number of points\]|a 3x3 list|<= \d|at most)",
            r"at most \d+ entries",
            r"\w+ legs are (planar|spatial)",
            r"a redundantly actuated robot needs more drives",
            r"a \w+ platform is a point",
            r"required($|:| \()",
            r"needs both x and y",
            r"not used (with circle|by profile)",
            r"only used with circle",
            r"x and y come from the circle",
            r"give (speed|v1) or duration, not both",
        ]
    )
)


@cache
def validator(which: str) -> jsonschema.Draft202012Validator:
    """The validator of ``robot``, ``cycle`` (any robot) or ``cycle:<robot file>``."""
    if which == "robot":
        schema = robot_schema()
    elif which == "cycle":
        schema = cycle_schema()
    else:
        schema = cycle_schema(robot(which.split(":")[1]).file_coordinate_names())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@cache
def robot(name: str):
    return load_robot(ROOT / "robots" / name)


def robot_refusal(doc) -> str | None:
    """The loader's message for ``doc`` as a robot file, None if it accepts it."""
    try:
        parse_robot(doc, "", "fuzz")
    except RobotFileError as error:
        return error.message
    return None


def cycle_refusal(doc, robot_name: str) -> str | None:
    r = robot(robot_name)
    try:
        parse_cycle(doc, r.coordinates, r.angular, path="fuzz")
    except RobotFileError as error:
        return error.message
    return None


def assert_agree(refusal: str | None, doc, *validators) -> None:
    """Loader accepts ⇒ every schema valid; a structural refusal ⇒ every schema refuses."""
    for v in validators:
        if refusal is None and not v.is_valid(doc):
            errors = [f"{list(e.absolute_path)}: {e.message}" for e in v.iter_errors(doc)][:3]
            raise AssertionError(f"the loader accepts, the schema refuses: {errors}")
        if refusal is not None and STRUCTURAL.match(refusal):
            assert not v.is_valid(doc), f"the loader refuses ({refusal}), the schema accepts"


# -- the schemas ---------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["robot", "cycle", "cycle:crosshead.yaml"])
def test_the_schemas_are_draft_2020_12_with_id_and_title(which):
    schema = validator(which).schema
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"].startswith("urn:rpmap:") and schema["title"].startswith("rpmap ")
    assert json.loads(json.dumps(schema, allow_nan=False)) == schema  # plain JSON, no NaN/inf


def test_every_key_has_a_type_and_a_description():
    """No key falls back to "any value": the built-in leg kinds declare every key's schema."""
    schema = robot_schema()
    places = [schema, schema["properties"]["drives"], schema["properties"]["platform"]]
    places += [
        leg_schema(kind, platform)
        for platform in PLATFORM_KINDS.values()
        for kind in leg_kinds_on(platform)
    ]
    cycle = cycle_schema()
    places += [cycle, cycle["properties"]["circle"], *cycle["$defs"].values()]
    for place in places:
        for key, sub in place.get("properties", {}).items():
            assert sub.get("description"), key
            assert set(sub) - {"description"}, f"{key}: any value"
    assert {k for p in PLATFORM_KINDS.values() for k in leg_kinds_on(p)} == set(LEG_KINDS)


# -- the shipped files ---------------------------------------------------------------------------


@pytest.mark.parametrize("path", ROBOT_FILES, ids=[p.stem for p in ROBOT_FILES])
def test_every_shipped_robot_is_valid(path):
    doc = yaml.safe_load(path.read_text())
    assert robot_refusal(doc) is None
    assert list(validator("robot").iter_errors(doc)) == []


def test_the_robot_file_reference_example_is_valid():
    page = (ROOT / "docs" / "reference" / "robot-file.md").read_text()
    doc = yaml.safe_load(re.search(r"```yaml\n(.*?)```", page, re.S).group(1))
    assert robot_refusal(doc) is None and validator("robot").is_valid(doc)


@pytest.mark.parametrize("path", CYCLE_FILES, ids=[p.stem for p in CYCLE_FILES])
def test_every_shipped_cycle_is_valid_for_every_robot_that_reads_it(path):
    doc = yaml.safe_load(path.read_text())
    readers = [p.name for p in ROBOT_FILES if cycle_refusal(doc, p.name) is None]
    assert CYCLE_ROBOT[path.name] in readers
    assert list(validator("cycle").iter_errors(doc)) == []
    for name in readers:
        assert list(validator(f"cycle:{name}").iter_errors(doc)) == [], name


def _representatives() -> list:
    """Robot files covering every (platform kind, leg kind) the shipped robots have, fewest
    first; the cycle files."""
    combos = {}
    for p in ROBOT_FILES:
        doc = yaml.safe_load(p.read_text())
        combos[p] = {(doc["platform"]["kind"], leg["kind"]) for leg in doc["legs"]}
    chosen, covered = [], set()
    for p in sorted(combos, key=lambda p: (-len(combos[p] - covered), p.name)):
        if combos[p] - covered:
            chosen.append(p)
            covered |= combos[p]
    return [("robot", p.name, yaml.safe_load(p.read_text())) for p in chosen] + [
        ("cycle", CYCLE_ROBOT[p.name], yaml.safe_load(p.read_text())) for p in CYCLE_FILES
    ]


def _edits(doc, seen=None):
    """The key paths of ``doc``, one of each role (``seen``: the roles done already): the legs
    only the first of each kind, one segment of each kind, one item of a vector (every item of
    a grid axis)."""
    seen = set() if seen is None else seen
    for path in paths(doc):
        if not path:
            continue
        node, role = doc, []
        for key in path[:-1]:
            node = node[key]
            kind = node.get("kind", "") if isinstance(node, dict) else ""
            role.append(f"{'#' if isinstance(key, int) else key}:{kind}")
        last = path[-1]
        if isinstance(last, int) and path[0] != "workspace":
            last = "#"
        if path[0] == "workspace" and len(path) > 1:  # one linear and one angular axis
            role[1:2] = [str(str(path[1]).endswith("_deg"))]
        if (*role, last) not in seen:
            seen.add((*role, last))
            yield path


def _verdicts(which: str, name: str, doc):
    if which == "robot":
        return robot_refusal(doc), validator("robot")
    return cycle_refusal(doc, name), validator(f"cycle:{name}")


def test_dropping_a_key_is_refused_as_missing_exactly_where_the_schema_requires_it():
    """Every key of the representative files (the legs: the first of each kind): the loader says
    "missing" exactly when the schema says "required"."""
    checked = 0
    for which, name, doc in _representatives():
        for path in _edits(doc):
            if not isinstance(path[-1], str):
                continue
            mutated = copy.deepcopy(doc)
            del get_parent(mutated, path)[path[-1]]
            refusal, v = _verdicts(which, name, mutated)
            missing = refusal is not None and bool(
                re.match(r"missing (required key|coordinate)|required($|:| \()|needs both", refusal)
            )
            if refusal is None:
                assert v.is_valid(mutated), (name, path)
                continue
            required = any(e.validator == "required" for e in v.iter_errors(mutated))
            assert missing == required, (name, path, refusal)
            checked += missing
    assert checked >= 30  # the files do have required keys


def test_zero_and_negative_numbers_agree():
    """Every number of the representative files (one of each role per platform kind) set to 0
    and to −(|v| + 1): where the loader refuses a bound (> 0, ≥ 0) the schema does, and where it
    accepts so does the schema."""
    bounded, done = 0, defaultdict(set)  # roles done, per platform kind (robots), per robot
    for which, name, doc in _representatives():
        kind = doc["platform"]["kind"] if which == "robot" else name
        for path in _edits(doc, done[which, kind]):
            value = get_parent(doc, path)[path[-1]]
            if isinstance(value, bool) or not isinstance(value, int | float):
                continue
            for new in (0, -(abs(value) + 1)):
                mutated = copy.deepcopy(doc)
                get_parent(mutated, path)[path[-1]] = new
                refusal, v = _verdicts(which, name, mutated)
                assert_agree(refusal, mutated, v)
                bounded += bool(refusal and re.match(r"must be (> 0|>= 0|≥ 0)", refusal))
    assert bounded >= 30


# -- fuzzed files --------------------------------------------------------------------------------


@st.composite
def mutated_robot(draw):
    path = draw(st.sampled_from(ROBOT_FILES))
    doc = yaml.safe_load(path.read_text())
    if draw(st.booleans()):
        return mutate_structure(draw, doc), doc
    mutate(draw, doc, NASTY_VALUES, FACTORS, [0.1, "a", None, [0.0, 0.0]])
    return "", doc


@st.composite
def mutated_cycle(draw):
    path = draw(st.sampled_from(CYCLE_FILES))
    doc = yaml.safe_load(path.read_text())
    if draw(st.booleans()):
        return mutate_structure(draw, doc), doc, CYCLE_ROBOT[path.name]
    mutate(draw, doc, NASTY_VALUES, FACTORS, [0.1, "a", None, {"dwell": {"duration": 1}}])
    return "", doc, CYCLE_ROBOT[path.name]


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=mutated_robot())
def test_loader_and_schema_agree_on_mutated_robot_files(case):
    structural, doc = case
    refusal = robot_refusal(doc)
    if structural:
        assert refusal is not None, structural
        assert not validator("robot").is_valid(doc), structural
    assert_agree(refusal, doc, validator("robot"))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=mutated_cycle())
def test_loader_and_schema_agree_on_mutated_cycle_files(case):
    structural, doc, name = case
    refusal = cycle_refusal(doc, name)
    if structural:
        assert refusal is not None, structural
        assert not validator(f"cycle:{name}").is_valid(doc), structural
    assert_agree(refusal, doc, validator(f"cycle:{name}"))
    if refusal is None:
        assert validator("cycle").is_valid(doc)  # the schema of any robot is looser


@pytest.mark.parametrize(
    "edit, valid",
    [
        (lambda d: d["legs"][0].update(l1="3e-1"), True),  # YAML 1.1 reads 3e-1 as text
        (lambda d: d["legs"][0].update(l1=" 3E-1 "), True),
        (lambda d: d["legs"][0].update(l1="3e-1 m"), False),
        (lambda d: d["legs"][0].update(l1="0.3"), False),  # a quoted number is text
        (lambda d: d["legs"][0].update(l1=-0.3), False),
        (lambda d: d["legs"][0].pop("l2"), False),
        (lambda d: d["legs"][0].update(kind="rotary3d"), False),  # a planar robot
        (lambda d: d["legs"][0].update(base=[0.0, 0.0, 0.0]), False),
        (lambda d: d["legs"][0].update(T_max=None), True),
        (lambda d: d["legs"][0].update(sign=0), False),
        (lambda d: d["workspace"].update(psi_deg=[-10, 10, 0]), False),
        (lambda d: d["workspace"].update(psi=[-10, 10, 3]), False),
        (lambda d: d.update(legs=d["legs"][:3]), False),  # n = m
        (lambda d: d["platform"].update(kind="point2d"), False),  # anchors, psi_deg
    ],
)
def test_chosen_edits_of_the_crosshead(edit, valid):
    doc = yaml.safe_load((ROOT / "robots" / "crosshead.yaml").read_text())
    edit(doc)
    assert (robot_refusal(doc) is None) == valid
    assert validator("robot").is_valid(doc) == valid


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: d.update(circle={"center": {"x": 0, "y": 0}, "radius": 1, "points": 3}),
        lambda d: d["segments"][0]["line"].update(profile="fast"),
        lambda d: d["segments"][0]["line"].update(speed=0.1),  # accelerate takes no speed
        lambda d: d["segments"][1]["arc"].update(v0=0.1),  # constant takes no v0
        lambda d: d["segments"][0]["line"].update(duration=1.0),  # and v1
        lambda d: d["segments"].append({"spiral": {}}),
        lambda d: d["segments"].append({"dwell": {"duration": 1}, "line": {"to": {"x": 0}}}),
        lambda d: d["start"].pop("psi_deg"),
        lambda d: d["start"].update(psi=0),
        lambda d: d.update(time_step=0),
        lambda d: d.update(load={"constant": [0, 0]}),  # m = 3
        lambda d: d.update(pose={"psi_deg": 0}),
    ],
)
def test_chosen_edits_of_the_crosshead_cycle_are_refused_by_both(edit):
    doc = yaml.safe_load((ROOT / "configs" / "crosshead_cycle.yaml").read_text())
    edit(doc)
    assert cycle_refusal(doc, "crosshead.yaml") is not None
    assert not validator("cycle:crosshead.yaml").is_valid(doc)


# -- the command ---------------------------------------------------------------------------------


def test_robot_schema_command_prints_the_schemas(tmp_path):
    runner = CliRunner()
    printed = runner.invoke(main, ["robot", "schema"])
    assert printed.exit_code == 0 and json.loads(printed.stdout) == robot_schema()
    crosshead = str(ROOT / "robots" / "crosshead.yaml")
    cycle = runner.invoke(main, ["robot", "schema", "--cycle", crosshead])
    assert json.loads(cycle.stdout) == cycle_schema(("x", "y", "psi_deg"))
    assert json.loads(runner.invoke(main, ["robot", "schema", "--cycle"]).stdout) == cycle_schema()
    out = tmp_path / "robot.schema.json"
    written = runner.invoke(main, ["robot", "schema", "-o", str(out)])
    assert written.exit_code == 0 and json.loads(out.read_text()) == robot_schema()
    tool = subprocess.run([sys.executable, "-m", "json.tool", str(out)], capture_output=True)
    assert tool.returncode == 0, tool.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["robots/crosshead.yaml"], "read only with --cycle"),
        (["--cycle", "robots/crosshead.yaml", "-o", "robots/crosshead.yaml"], "is the input"),
        (["--cycle", "robots/none.yaml"], "no such file"),
    ],
)
def test_robot_schema_command_refuses_with_one_line(args, message, monkeypatch):
    monkeypatch.chdir(ROOT)
    result = CliRunner().invoke(main, ["robot", "schema", *args])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.output
