"""Shared fixtures: the shipped robots and a seeded generator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "robots"
SHIPPED = sorted(p.stem for p in ROBOTS.glob("*.yaml"))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


@pytest.fixture(params=SHIPPED)
def shipped_robot_path(request) -> Path:
    return ROBOTS / f"{request.param}.yaml"
