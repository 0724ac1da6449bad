"""README claims that can be checked mechanically: the files it names exist, its test command is
the one CI runs, its xarray example works. (The robot file and online control examples are in the
documentation pages now; tests/test_docs.py runs them.)"""

from __future__ import annotations

import re

from tests.conftest import ROOT

README = (ROOT / "README.md").read_text()


def test_named_files_exist():
    for path in set(re.findall(r"\b((?:robots|configs|docs/img)/[\w./-]+\.(?:yaml|png))", README)):
        assert (ROOT / path).exists(), path


def test_ci_runs_the_readme_test_command():
    command = 'pip install -e ".[test]" && python -m pytest'
    assert command in README
    assert command in (ROOT / ".ci" / "run").read_text()


def test_xarray_example_runs_on_a_map(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from rpmap.cli import main

    block = next(
        b for b in re.findall(r"```python\n(.*?)```", README, re.S) if "open_datatree" in b
    )
    assert len(block.strip().splitlines()) == 3
    grid = ["--grid", "x=0.0:0.5:6", "--grid", "y=0.0:0.5:5"]
    out = tmp_path / "planar_4rr.areas.h5"
    robot = str(ROOT / "robots" / "planar_4rr.yaml")
    result = CliRunner().invoke(main, ["areas", robot, *grid, "-o", str(out), "-q", "-j", "1"])
    assert result.exit_code == 0, result.output
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(block, scope)
    reachable = scope["reachable"]
    assert reachable.dtype == bool and reachable.shape == ()
    assert float(reachable.x) == 0.2 and float(reachable.y) == 0.25  # the nearest grid pose
    assert scope["tree"].attrs["Conventions"] == "CF-1.10"


def test_library_example_runs_in_memory(monkeypatch, tmp_path):
    section = README[README.index("## Library"):]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert block.splitlines()[:3] == [
        "import rpmap",
        'robot = rpmap.load_robot("robots/planar_4rr.yaml")',
        "m = rpmap.map_areas(robot)                 # in memory; out_path=\"planar.areas.h5\" "
        "writes a file",
    ]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "robots").symlink_to(ROOT / "robots")
    scope: dict = {}
    exec(compile(block, "README library example", "exec"), scope)
    m = scope["m"]
    assert m.coverage.shape == (2**scope["robot"].n,) and 0 < m.coverage.max() <= 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robots"]  # the map wrote no file


def test_design_example_gives_the_stated_coverage(monkeypatch, capsys):
    section = README[README.index("## Design"):README.index("## Library")]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    stated = re.search(r"# (\d+\.\d%): coverage of the disc", block).group(1)
    assert f"**{stated[:-1]} %**" in section  # the figure the text gives
    monkeypatch.chdir(ROOT)
    exec(compile(block, "README design example", "exec"), {})
    assert capsys.readouterr().out.strip() == stated
