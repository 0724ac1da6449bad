"""``map_areas(robot)`` and ``map_capacity(robot)`` without a path: a result in memory, no file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rpmap
from rpmap.grid import make_axis
from rpmap.io.base import MEMORY_DIR

ROOT = Path(__file__).resolve().parent.parent
AXES = (
    make_axis("x", np.linspace(-0.05, 0.05, 7), False),
    make_axis("y", np.linspace(-0.05, 0.05, 6), False),
)


@pytest.fixture
def robot():
    return rpmap.load_robot(ROOT / "robots" / "planar_4rr.yaml")


def _tree(path: Path) -> list[str]:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


def test_map_areas_without_path_is_in_memory_and_equals_the_file(robot, tmp_path, monkeypatch):
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    mem = rpmap.map_areas(robot, AXES, chunk_size=11, n_jobs=1)
    assert _tree(work) == []  # nothing written where we stand
    assert mem.path.parent == MEMORY_DIR and not mem.path.exists()
    disk = rpmap.map_areas(robot, AXES, chunk_size=11, n_jobs=1, out_path=tmp_path / "m.areas.h5")
    assert _tree(work) == []
    # the lazily read per-pose data and the labels come from memory, equal to the file's
    np.testing.assert_array_equal(mem.good_bits, disk.good_bits)
    np.testing.assert_array_equal(mem.undecided_bits, disk.undecided_bits)
    np.testing.assert_array_equal(mem.reachable, disk.reachable)
    np.testing.assert_array_equal(mem.coverage, disk.coverage)
    for k in range(mem.n_signs):
        np.testing.assert_array_equal(mem.labels(k), disk.labels(k))
    assert mem.area_table().keys() == disk.area_table().keys()
    assert mem.n_reachable == disk.n_reachable > 0


def test_map_areas_refuses_resume_without_a_path(robot):
    with pytest.raises(ValueError, match="resume needs out_path"):
        rpmap.map_areas(robot, AXES, resume=True)


def test_map_capacity_without_path_is_in_memory_and_equals_the_file(robot, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mem = rpmap.map_capacity(robot, AXES, n_jobs=1)
    assert _tree(tmp_path) == []
    assert mem.path.parent == MEMORY_DIR
    disk = rpmap.map_capacity(robot, AXES, tmp_path / "c.capacity.h5", n_jobs=1)
    np.testing.assert_array_equal(mem.best_margin, disk.best_margin)
    for k in range(len(mem.sign_strings)):
        np.testing.assert_array_equal(mem.margin(k), disk.margin(k))


def test_read_result_picks_the_reader_by_format(robot, tmp_path):
    rpmap.map_areas(robot, AXES, n_jobs=1, out_path=tmp_path / "a.h5")
    rpmap.map_capacity(robot, AXES, tmp_path / "c.h5", n_jobs=1)
    assert isinstance(rpmap.read_result(tmp_path / "a.h5"), rpmap.MapFile)
    assert isinstance(rpmap.read_result(tmp_path / "c.h5"), rpmap.CapacityFile)
    (tmp_path / "empty.h5").write_bytes(b"")
    with pytest.raises(rpmap.ResultFileError, match="empty file"):
        rpmap.read_result(tmp_path / "empty.h5")
