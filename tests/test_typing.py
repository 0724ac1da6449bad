"""The type checker is clean on rpmap/ (configuration in pyproject.toml, ``[tool.mypy]``)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import ROOT

pytest.importorskip("mypy")


@pytest.mark.slow
def test_mypy_is_clean_on_rpmap():
    # mypy's default cache, .mypy_cache/ (git-ignored): ~25 s CPU cold, a few seconds warm
    run = subprocess.run(
        [sys.executable, "-m", "mypy", "rpmap"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Success: no issues found" in run.stdout
