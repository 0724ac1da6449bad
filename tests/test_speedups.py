"""The speed-ups of issue 6 against the straightforward code they replace."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rpmap.feasibility import DriveBounds, NullspaceEngine
from rpmap.grid import build_axes
from rpmap.io.areas import _bit_counts
from rpmap.jobs.areas import evaluate_chunk, evaluate_chunks
from rpmap.jobs.runner import task_groups
from rpmap.kinematics import evaluate_kinematics, jacobian_conditioning
from rpmap.robot import load_robot
from rpmap.robot.platform import PLATFORM_KINDS, anchor_points

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def test_conditioning_equals_svd_ratio(rng):
    J = rng.normal(size=(200, 8, 6))
    # near-singular ones too: two columns parallel up to 10^-12 ... 10^-1
    J[:100, :, 1] = J[:100, :, 0] + np.logspace(-12, -1, 100)[:, None] * rng.normal(size=(100, 8))
    J[0] = 0.0
    sv = np.linalg.svd(J, compute_uv=False)
    with np.errstate(invalid="ignore"):
        expected = np.where(sv[:, 0] > 0, sv[:, -1] / sv[:, 0], 0.0)
    got = jacobian_conditioning(J)
    assert got[0] == 0.0
    assert np.allclose(got, expected, rtol=1e-7, atol=0.0)


def test_spatial_first_order_anchor_points(rng):
    """The elementwise path (second=False) equals the batched-rotation path (second=True)."""
    poses = rng.normal(size=(50, 6))
    anchors = rng.normal(size=(8, 3))
    p1, pX1, none = anchor_points(PLATFORM_KINDS["spatial"], poses, anchors, second=False)
    p2, pX2, _ = anchor_points(PLATFORM_KINDS["spatial"], poses, anchors, second=True)
    assert none is None
    assert np.allclose(p1, p2, atol=1e-14) and np.allclose(pX1, pX2, atol=1e-14)


def test_tasks_of_several_chunks_equal_single_chunks():
    robot = load_robot(ROBOTS / "octapod.yaml")
    grids = ["x=-0.1:0.1:4", "y=-0.1:0.1:3", "z=0.4:0.6:3", "roll=-10:10:3", "pitch=-10:10:3",
             "yaw=0:0:1"]
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, grids)
    engine, bounds = NullspaceEngine(), DriveBounds(robot.T_min, robot.T_max)
    chunks = [0, 1, 2, 4, 5]  # 324 poses in 6 chunks of 60: two runs of consecutive chunks
    together = evaluate_chunks(robot, axes, 60, chunks, engine, bounds, 1e-3)
    assert [c.index for c in together] == chunks
    for c in together:
        alone = evaluate_chunk(robot, axes, 60, c.index, engine, bounds, 1e-3)
        for name in ("reachable", "conditioning", "singular", "good", "undecided"):
            assert np.array_equal(getattr(c, name), getattr(alone, name)), name
        # and the engine's full result packed the straightforward way
        from rpmap.grid import poses_of_chunk

        kin = evaluate_kinematics(robot, poses_of_chunk(axes, 60, c.index), hessians=False)
        tested = kin.reachable & (kin.conditioning >= 1e-3)
        good = np.zeros((tested.size, 256), bool)
        good[tested] = engine.test(kin.jacobian[tested], bounds).good
        assert np.array_equal(c.good, np.packbits(good, axis=-1, bitorder="little"))


def test_task_groups():
    pending = list(range(100))
    assert task_groups(pending, 1024, 1) == [[k] for k in pending]
    groups = task_groups(pending, 1024, 2)
    assert sum(groups, []) == pending and all(len(g) <= 32 for g in groups)
    assert len(task_groups(list(range(6)), 1024, 2)) == 6  # every worker gets work


def test_bit_counts(rng):
    packed = rng.integers(0, 256, size=(1000, 3), dtype=np.uint8)
    packed[:, 1] = 0
    expected = np.unpackbits(packed, axis=1, bitorder="little").sum(axis=0)
    assert np.array_equal(_bit_counts(packed, 24), expected)
    assert np.array_equal(_bit_counts(packed[:, :1], 4), expected[:4])
