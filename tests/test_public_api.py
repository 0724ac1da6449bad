"""The front door: ``import rpmap`` is cheap and every public name resolves."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import rpmap

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numba", "matplotlib", "click", "h5py", "scipy", "joblib", "qpsolvers")


def test_import_rpmap_loads_no_heavy_module():
    code = (
        "import json, sys; import rpmap; "
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert json.loads(out.stdout) == []


def test_every_public_name_resolves_and_dir_lists_it():
    assert len(set(rpmap.__all__)) == len(rpmap.__all__)
    for name in rpmap.__all__:
        assert getattr(rpmap, name) is not None, name
    assert set(rpmap.__all__) <= set(dir(rpmap))


def test_public_names_are_the_defining_modules_objects():
    from rpmap.control import ForceDistributor
    from rpmap.design import design_robot, load_design
    from rpmap.io.design import DesignFile
    from rpmap.io.results import read_result
    from rpmap.jobs import map_areas
    from rpmap.robot import load_robot

    assert rpmap.load_robot is load_robot
    assert rpmap.map_areas is map_areas
    assert rpmap.read_result is read_result
    assert rpmap.ForceDistributor is ForceDistributor
    assert rpmap.design_robot is design_robot and rpmap.load_design is load_design
    assert rpmap.DesignFile is DesignFile
    assert issubclass(rpmap.ResultFileError, rpmap.RpmapError)


def test_unknown_attribute_is_an_attribute_error():
    try:
        rpmap.no_such_name  # noqa: B018
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("rpmap.no_such_name resolved")


def test_package_ships_py_typed():
    assert (ROOT / "rpmap" / "py.typed").is_file()
    assert 'rpmap = ["py.typed"]' in (ROOT / "pyproject.toml").read_text()
