"""pyproject.toml: one version source, and the README's first command installs every package the
design names (the base dependencies)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import rpmap

ROOT = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
DESIGN_PACKAGES = [
    "numpy",
    "scipy",
    "qpsolvers",
    "osqp",
    "piqp",
    "click",
    "h5py",
    "matplotlib",
    "joblib",
]


def names(requirements: list[str]) -> set[str]:
    return {re.match(r"[A-Za-z0-9_.-]+", r).group(0).lower() for r in requirements}


def test_base_dependencies_hold_every_package_the_design_names():
    assert set(DESIGN_PACKAGES) <= names(PROJECT["dependencies"])
    assert "pip install -e . && rpmap areas robots/octapod.yaml" in (ROOT / "README.md").read_text()


def test_version_has_one_source():
    assert "version" not in PROJECT and PROJECT["dynamic"] == ["version"]
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["dynamic"]
    assert config["version"] == {"attr": "rpmap._version.__version__"}
    assert re.fullmatch(r"\d+\.\d+\.\d+", rpmap.__version__)


def test_extras_are_installed_by_the_test_extra():
    extras = PROJECT["optional-dependencies"]
    assert names(extras["solvers"]) <= names(extras["test"])
    assert any(
        c.startswith("Programming Language :: Python :: 3.11") for c in PROJECT["classifiers"]
    )
