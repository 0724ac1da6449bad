"""rpmap.stiffness.study: pose sets and the control study, against direct library calls."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from rpmap.errors import PoseError, RpmapError
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.stiffness import directional_stiffness, sample_directions, solve_stiffness_task
from rpmap.stiffness.study import (
    circle_poses,
    grid_poses,
    listed_poses,
    run_control_study,
    stiffness_at_poses,
)

ROOT = Path(__file__).resolve().parent.parent
PLANAR_3RR = load_robot(ROOT / "robots" / "planar_3rr.yaml")
PLANAR_4RR = load_robot(ROOT / "robots" / "planar_4rr.yaml")
CROSSHEAD = load_robot(ROOT / "robots" / "crosshead.yaml")


def test_circle_poses_lie_on_the_circle_evenly_spaced():
    ps = circle_poses(PLANAR_4RR, np.array([0.1, -0.05, 0.2, 8]))
    offset = ps.poses - [0.1, -0.05]
    np.testing.assert_allclose(np.hypot(*offset.T), 0.2, atol=1e-15)
    np.testing.assert_allclose(np.arctan2(offset[:, 1], offset[:, 0]) % (2 * np.pi), ps.angle)
    np.testing.assert_allclose(np.diff(ps.angle), np.pi / 4)
    assert ps.angle[0] == 0.0 and ps.axes is None


def test_circle_poses_refuse_bad_circles_and_robots():
    with pytest.raises(PoseError, match="point2d"):
        circle_poses(CROSSHEAD, np.array([0, 0, 0.1, 4]))
    for bad in ([0, 0, 0.0, 4], [0, 0, 0.1, 2.5], [0, 0, 0.1, 0]):
        with pytest.raises(PoseError, match="R > 0"):
            circle_poses(PLANAR_4RR, np.array(bad, dtype=float))


def test_grid_poses_are_the_c_order_flattening_of_the_grid():
    ps = grid_poses(PLANAR_4RR, ["x=0:0.5:3", "y=-0.1:0.1:2"])
    expected = list(itertools.product([0.0, 0.25, 0.5], [-0.1, 0.1]))
    np.testing.assert_allclose(ps.poses, expected, atol=1e-15)
    assert [a.name for a in ps.axes] == ["x", "y"]


def test_control_study_is_the_task_solved_at_every_pose():
    poses = np.array([[0.1, 0.1], [0.25, 0.2], [0.3, 0.35]])
    study = run_control_study(
        PLANAR_4RR, "max-k11", listed_poses(poses), load=np.array([4.0, 4.0]), n_directions=5
    )
    kin = evaluate_kinematics(PLANAR_4RR, poses)
    direct = solve_stiffness_task(
        "max-k11",
        kin.jacobian,
        kin.hessian,
        np.tile([4.0, 4.0], (3, 1)),
        k_phi=PLANAR_4RR.k_phi,
        T_max=PLANAR_4RR.T_max,
    )
    np.testing.assert_array_equal(study.result.status, direct.status)
    np.testing.assert_array_equal(study.result.T, direct.T)
    np.testing.assert_array_equal(study.F_e, np.tile([4.0, 4.0], (3, 1)))
    d = sample_directions(2, 5)
    np.testing.assert_allclose(study.directions, d)
    np.testing.assert_allclose(study.K_S, np.einsum("di,pij,dj->pd", d, direct.K_X, d))


def test_control_study_circle_load_is_the_outward_normal():
    ps = circle_poses(PLANAR_4RR, np.array([0.25, 0.25, 0.05, 6]))
    study = run_control_study(
        PLANAR_4RR, "max-directional", ps, circle_load=-50.0, normal_to_circle=True
    )
    outward = (ps.poses - [0.25, 0.25]) / 0.05
    np.testing.assert_allclose(study.F_e, -50.0 * outward, atol=1e-12)
    np.testing.assert_allclose(study.result.direction, outward, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({}, "exactly one of --load and --circle-load"),
        ({"load": np.ones(2), "circle_load": 1.0}, "exactly one of --load and --circle-load"),
        ({"circle_load": 1.0}, "--circle-load needs --circle"),
        ({"load": np.ones(2), "direction": np.ones(2)}, "belong to max-directional"),
        ({"load": np.ones(2), "n_directions": 3, "n_sweep": 3}, "not both"),
        ({"load": np.ones(2), "n_sweep": 3}, "--sweep belongs to max-directional"),
    ],
)
def test_control_study_refuses_contradictory_targets(kwargs, message):
    with pytest.raises(PoseError, match=message):
        run_control_study(PLANAR_4RR, "max-k11", listed_poses([[0.2, 0.2]]), **kwargs)


def test_control_study_refuses_too_few_drives_and_unbounded_lp():
    with pytest.raises(RpmapError, match="n >= 5"):
        run_control_study(PLANAR_4RR, "assign", listed_poses([[0.2, 0.2]]), load=np.ones(2))
    with pytest.raises(RpmapError, match="needs T_max"):
        run_control_study(
            PLANAR_4RR, "max-k11", listed_poses([[0.2, 0.2]]), load=np.ones(2), no_T_max=True
        )


def test_stiffness_at_poses_load_is_the_transposed_jacobian_times_T():
    poses = np.array([[0.0, 0.0], [0.1, 0.05]])
    T = np.array([1.0, 2.0, 3.0])
    records = stiffness_at_poses(PLANAR_3RR, poses, T, directions=[np.array([1.0, 0.0])])
    kin = evaluate_kinematics(PLANAR_3RR, poses)
    for p, rec in enumerate(records):
        np.testing.assert_allclose(rec["F_e"], kin.jacobian[p].T @ T, atol=1e-12)
        np.testing.assert_allclose(rec["K_S"], [rec["K_X"][0, 0]], rtol=1e-12)
        assert rec["K_S"][0] == pytest.approx(
            directional_stiffness(rec["K_X"], np.array([[1.0, 0.0]]))[0]
        )
