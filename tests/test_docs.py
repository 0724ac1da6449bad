"""The documentation site: it builds without warnings, its gallery scripts run and make the
figures the gallery shows, its examples work, and its key tables name every key the loaders
accept (checked against the loaders and the shipped files, not against the table generator)."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from rpmap.errors import RobotFileError
from rpmap.forces.cycle import parse_cycle
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import LEG_KINDS, load_robot_text
from rpmap.signs import sign_vector
from tests.conftest import ROOT

DOCS = ROOT / "docs"
EXAMPLES = sorted((DOCS / "examples").glob("*.py"))
GALLERY = (DOCS / "gallery.md").read_text()


def _env() -> dict[str, str]:
    """The environment of a subprocess that imports this checkout's rpmap."""
    path = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{path}" if path else str(ROOT)}


def _generator():
    spec = importlib.util.spec_from_file_location("gen_reference", DOCS / "gen_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_site_builds_without_warnings(tmp_path):
    pytest.importorskip("mkdocs", reason="mkdocs is not installed (pip install -e '.[docs]')")
    pytest.importorskip("mkdocstrings", reason="mkdocstrings is not installed")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        env={**_env(), "NO_MKDOCS_2_WARNING": "1"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    page = (tmp_path / "site" / "reference" / "robot-file" / "index.html").read_text()
    for kind in LEG_KINDS:
        assert f"Leg kind <code>{kind}</code>" in page
    for name in ("map_planar_4rr", "online_distribution"):
        assert (tmp_path / "site" / "gallery" / f"{name}.png").is_file()
    api = (tmp_path / "site" / "api" / "rpmap.control" / "index.html").read_text()
    assert 'id="rpmap.control.ForceDistributor"' in api
    api = (tmp_path / "site" / "api" / "rpmap.design" / "index.html").read_text()
    for name in ("load_design", "evaluate_design", "design_robot", "DesignSpec"):
        assert f'id="rpmap.design.{name}"' in api, name


def test_gallery_shows_every_example_with_its_figure():
    assert 3 <= len(EXAMPLES) <= 8
    for script in EXAMPLES:
        assert f'--8<-- "docs/examples/{script.name}"' in GALLERY, script.name
        assert f"](gallery/{script.stem}.png)" in GALLERY, script.stem
        assert (DOCS / "gallery" / f"{script.stem}.png").stat().st_size < 250_000


@pytest.mark.parametrize("script", EXAMPLES, ids=[s.stem for s in EXAMPLES])
def test_example_script_runs_and_makes_its_figure(script, tmp_path):
    done = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        env={**_env(), "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    figure = tmp_path / f"{script.stem}.png"
    assert figure.is_file() and figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == [figure.name]  # nothing else written


# -- key tables against the loaders -----------------------------------------------------------

MINIMAL = {
    "platform": {"kind": "point2d"},
    "legs": [{"kind": "telescopic", "base": [0.0, 0.0]}, {"kind": "telescopic", "base": [1.0, 0]}]
    + [{"kind": "telescopic", "base": [0.0, 1.0]}],
    "workspace": {"x": [0.2, 0.4, 3], "y": [0.2, 0.4, 3]},
}


def _robot_error(data: dict) -> str:
    try:
        load_robot_text(yaml.safe_dump(data), "t")
    except RobotFileError as error:
        return error.message
    return ""


def _with(place: str, key: str, value: object = "not a value") -> dict:
    data = yaml.safe_load(yaml.safe_dump(MINIMAL))
    if place == "top":
        data[key] = value
    elif place == "platform":
        data["platform"][key] = value
    elif place == "drive":
        data["drives"] = {key: value}
    else:  # a leg kind, or "leg": the keys of every kind
        data["legs"][0] = {"kind": "telescopic" if place == "leg" else place, "base": [0.0, 0.0]}
        data["legs"][0][key] = value
    return data


def test_robot_key_tables_are_what_the_loader_accepts():
    keys = _generator().robot_keys()
    places = ["top", "platform", "drive", "leg", *LEG_KINDS]
    for place in places:
        assert keys[place], place
        for key in keys[place]:
            assert not _robot_error(_with(place, key)).startswith("unknown key"), (place, key)
        assert _robot_error(_with(place, "zz_not_a_key")).startswith("unknown key"), place
    assert set(keys["leg"]) >= {"kind", "base", "anchor", "links"}


def test_every_key_of_the_shipped_robots_is_in_the_reference():
    generator = _generator()
    text = generator.robot_keys_markdown()
    documented = {k for keys in generator.robot_keys().values() for k in keys}
    for path in sorted((ROOT / "robots").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        used = set(data) | set(data["platform"]) | set(data.get("drives", {}))
        used |= set(data["workspace"])
        for leg in data["legs"]:
            used |= set(leg)
        assert used <= documented, (path.name, used - documented)
        for key in used:
            assert f"`{key}`" in text, key


def test_every_key_of_the_shipped_cycles_is_in_the_reference():
    generator = _generator()
    text = generator.cycle_keys_markdown()
    for path in sorted((ROOT / "configs").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        if path.name.startswith("stiffness_"):
            continue  # a stiffness study's options, not a cycle
        used = set(data)
        for segment in data.get("segments", []):
            ((kind, spec),) = segment.items()
            used |= {kind, *spec}
            used |= set(spec.get("load", {}))
        used |= set(data.get("load", {})) | set(data.get("circle", {}))
        for key in used:
            assert f"`{key}`" in text or f"Segment `{key}`" in text, (path.name, key)


def test_cycle_key_tables_are_what_the_loader_accepts():
    keys = _generator().cycle_keys()

    def error(data: dict) -> str:
        try:
            parse_cycle(data, ("x", "y"), path="t")
        except RobotFileError as err:
            return err.message
        return ""

    samples = {
        "cycle": lambda k: {k: "bad"},
        "load": lambda k: {"circle": {}, "load": {k: "bad"}},
        "circle": lambda k: {"circle": {k: "bad"}},
    }
    for kind in ("line", "arc", "dwell"):
        samples[kind] = lambda k, kind=kind: {
            "time_step": 0.1,
            "start": {"x": 0, "y": 0},
            "segments": [{kind: {k: "bad"}}],
        }
    for place, make in samples.items():
        for key in keys[place]:
            assert not error(make(key)).startswith("unknown key"), (place, key)
        assert error(make("zz_not_a_key")).startswith("unknown key"), place


# -- the pages' examples -----------------------------------------------------------------------


def test_robot_file_example_is_a_valid_robot():
    page = (DOCS / "reference" / "robot-file.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", page, re.S).group(1)
    robot = load_robot_text(block, "docs example")
    assert robot.n == 5 and robot.m == 3
    assert robot.T_max.tolist() == [25, 20, 20, 20, 20]
    assert robot.fixed_signs.tolist() == [0, 0, 0, -1, 1]  # `sign: -1`, and the cable's +1
    kin = evaluate_kinematics(robot, np.array([[0.3, 0.3, 0.0]]))
    assert kin.reachable.all()
    documented = {k for keys in _generator().robot_keys().values() for k in keys}
    data = yaml.safe_load(block)
    used = set(data) | set(data["platform"]) | set(data["drives"])
    for leg in data["legs"]:
        used |= set(leg)
    assert used <= documented


def test_online_control_example_runs(monkeypatch):
    page = (DOCS / "library.md").read_text()
    section = page[page.index("## Online control") :]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(ROOT)
    scope: dict = {}
    exec(compile(block, "docs online control example", "exec"), scope)
    forces = scope["forces"]
    assert forces.ok and forces.T.shape == (8,) and forces.violation == 0.0
    robot, X = scope["robot"], np.array(scope["X"])
    J = evaluate_kinematics(robot, X[None]).jacobian[0]
    assert np.allclose(J.T @ forces.T, scope["F_X"], rtol=0, atol=1e-9)
    assert np.all(np.sign(forces.T) == sign_vector(scope["k"], robot.n))


def test_files_named_in_the_pages_exist():
    for page in DOCS.rglob("*.md"):
        text = page.read_text()
        for path in set(re.findall(r"\b((?:robots|configs)/[\w./-]+\.yaml)", text)):
            assert (ROOT / path).exists(), (page.name, path)
        for image in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text):
            assert (page.parent / image).resolve().is_file(), (page.name, image)


def test_readme_links_into_the_docs_exist():
    readme = (ROOT / "README.md").read_text()
    for link in re.findall(r"\]\((docs/[^)#]+)", readme):
        assert (ROOT / link).exists(), link
