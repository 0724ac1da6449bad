"""J⁺ and Hessians against central finite differences, closure residuals, shipped grids."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot, load_robot_text
from rpmap.robot.platform import anchor_points
from tests.leg_kinds import KIND_TEST_DATA, kinds_in

# Richardson-extrapolated central differences (steps h and h/2): truncation error O(h⁴), rounding
# ~ eps/h ≈ 1e-11, so the oracle itself is far below the tolerance it checks (a plain central
# difference with h = 1e-6 is only good to ~1e-6 on ill-scaled random chains).
FD_STEP = 2e-5
FD_TOLERANCE = 1e-6  # relative, as the issue asks


def grid_poses(robot):
    axes = [a.values for a in robot.workspace]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, robot.m)


def wrap(a):
    return np.angle(np.exp(1j * a))


def _central(robot, poses, i, h):
    """Central differences of φ and J⁺ along coordinate i with step h, and where both ends exist."""
    step = np.zeros(robot.m)
    step[i] = h
    plus = evaluate_kinematics(robot, poses + step)
    minus = evaluate_kinematics(robot, poses - step)
    dphi = wrap(plus.phi - minus.phi) / (2 * h)
    djac = (plus.jacobian - minus.jacobian) / (2 * h)
    return dphi, djac, plus.reachable & minus.reachable


def fd_errors(robot, poses):
    """Largest relative errors of J⁺ against FD of Φ and of the Hessians against FD of J⁺."""
    kin = evaluate_kinematics(robot, poses)
    ok = kin.reachable
    jac_err = hes_err = 0.0
    for i in range(robot.m):
        dphi_h, djac_h, ok_h = _central(robot, poses, i, FD_STEP)
        dphi_2, djac_2, ok_2 = _central(robot, poses, i, FD_STEP / 2)
        both = ok & ok_h & ok_2
        dphi = (4 * dphi_2 - dphi_h) / 3
        djac = (4 * djac_2 - djac_h) / 3
        jscale = np.abs(kin.jacobian[both]).max(initial=1e-300)
        hscale = np.abs(kin.hessian[both]).max(initial=1e-300)
        jac_err = max(
            jac_err, np.abs(dphi[both] - kin.jacobian[both][:, :, i]).max(initial=0) / jscale
        )
        hes_err = max(
            hes_err, np.abs(djac[both] - kin.hessian[both][:, :, :, i]).max(initial=0) / hscale
        )
    return jac_err, hes_err, int(ok.sum())


def closure_residual(robot, poses):
    """max |F(φ, p)| normalised by the leg's length scale, computed from the geometry directly."""
    kin = evaluate_kinematics(robot, poses)
    worst = 0.0
    for k, leg in enumerate(robot.legs):
        ok = kin.leg_reachable[:, k]
        r = KIND_TEST_DATA[leg.kind].residual(leg, kin.phi[ok, k], kin.points[ok, k])
        worst = max(worst, r.max(initial=0.0))
    return worst


def test_shipped_robots_jacobians_match_finite_differences(shipped_robot_path, rng):
    robot = load_robot(shipped_robot_path)
    poses = grid_poses(robot)
    poses = poses[rng.choice(len(poses), size=min(200, len(poses)), replace=False)]
    jac_err, hes_err, reached = fd_errors(robot, poses)
    assert reached > 100
    assert jac_err < FD_TOLERANCE
    assert hes_err < FD_TOLERANCE


def test_shipped_robots_mostly_reachable_and_regular(shipped_robot_path):
    robot = load_robot(shipped_robot_path)
    kin = evaluate_kinematics(robot, grid_poses(robot))
    usable = kin.reachable & (kin.conditioning > 1e-3)
    assert usable.mean() > 0.75


def test_closure_residuals_of_shipped_robots(shipped_robot_path):
    robot = load_robot(shipped_robot_path)
    assert closure_residual(robot, grid_poses(robot)) <= 1e-12


# --- random geometries ------------------------------------------------------------------------

coord = st.floats(-1.0, 1.0, allow_nan=False)


def leg_yaml(kind: str, dim: int, draw, with_anchor: bool) -> str:
    base = [draw(coord) for _ in range(dim)]
    text = f"  - kind: {kind}\n    base: {base}\n"
    if with_anchor:
        text += f"    anchor: {[draw(st.floats(-0.2, 0.2)) for _ in range(dim)]}\n"
    return text + KIND_TEST_DATA[kind].keys(draw, dim)


@st.composite
def random_robot(draw):
    platform = draw(st.sampled_from(["point2d", "planar", "point3d", "spatial"]))
    dim = 2 if platform in ("point2d", "planar") else 3
    m = {"point2d": 2, "planar": 3, "point3d": 3, "spatial": 6}[platform]
    kinds = kinds_in(dim)  # every registered kind
    n = draw(st.integers(m + 1, m + 3))
    oriented = platform in ("planar", "spatial")
    legs = "".join(leg_yaml(draw(st.sampled_from(kinds)), dim, draw, oriented) for _ in range(n))
    names = {
        "point2d": ["x", "y"],
        "planar": ["x", "y", "psi_deg"],
        "point3d": ["x", "y", "z"],
        "spatial": ["x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg"],
    }[platform]
    workspace = "".join(f"  {c}: [0, 0, 1]\n" for c in names)
    text = f"platform: {{kind: {platform}}}\nlegs:\n{legs}workspace:\n{workspace}"
    return load_robot_text(text, "<random>")


@settings(max_examples=60, deadline=None)
@given(robot=random_robot(), seed=st.integers(0, 2**32 - 1))
def test_random_robots_jacobians_and_hessians_match_finite_differences(robot, seed):
    rng = np.random.default_rng(seed)
    poses = rng.uniform(-0.3, 0.3, size=(40, robot.m))
    kin = evaluate_kinematics(robot, poses)
    # away from leg singularities FD is accurate; near them it is not a fair oracle
    keep = kin.reachable & (kin.conditioning > 1e-2)
    for k, leg in enumerate(robot.legs):
        c = leg.constraint(np.nan_to_num(kin.phi[:, k]), kin.points[:, k])
        keep &= np.abs(c.F_phi) > 0.05 * 2 * leg.scale()
    if not keep.any():
        return
    jac_err, hes_err, _ = fd_errors(robot, poses[keep])
    assert jac_err < FD_TOLERANCE
    assert hes_err < 1e-5  # second differences of random, possibly ill-scaled chains
    assert closure_residual(robot, poses[keep]) <= 1e-12


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_anchor_point_derivatives_match_finite_differences(kind, rng):
    from rpmap.robot.platform import PLATFORM_KINDS

    platform = PLATFORM_KINDS[kind]
    poses = rng.normal(size=(10, platform.m))
    anchors = rng.normal(size=(4, platform.dim))
    _, p_X, p_AA = anchor_points(platform, poses, anchors)
    angular = np.flatnonzero(platform.angular)
    for i in range(platform.m):
        step = np.zeros(platform.m)
        step[i] = FD_STEP
        pp, ppX, _ = anchor_points(platform, poses + step, anchors)
        pm, pmX, _ = anchor_points(platform, poses - step, anchors)
        np.testing.assert_allclose((pp - pm) / (2 * FD_STEP), p_X[..., i], atol=1e-8)
        second = (ppX - pmX) / (2 * FD_STEP)
        if i in angular:
            a = list(angular).index(i)
            np.testing.assert_allclose(second[..., angular], p_AA[..., :, a], atol=1e-8)
        else:
            np.testing.assert_allclose(second, 0.0, atol=1e-8)


def test_spatial_rotation_convention_is_z_y_x():
    """R = Rz(yaw) Ry(pitch) Rx(roll): roll 90° maps platform y to base z."""
    from rpmap.robot.platform import PLATFORM_KINDS, platform_rotation

    R = platform_rotation(PLATFORM_KINDS["spatial"], np.array([[0, 0, 0, np.pi / 2, 0, 0]]))[0]
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    R = platform_rotation(
        PLATFORM_KINDS["spatial"], np.array([[0, 0, 0, np.pi / 2, 0, np.pi / 2]])
    )[0]
    # roll first (y → z), then yaw about base z leaves z alone and turns x → y
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_unreachable_pose_names_the_failing_leg():
    robot = load_robot_text(
        "platform: {kind: point2d}\nlegs:\n"
        "  - {kind: rotary, base: [0, 0], l1: 0.5, l2: 0.5}\n"
        "  - {kind: rotary, base: [3, 0], l1: 0.5, l2: 0.5}\n"
        "  - {kind: telescopic, base: [0, 1]}\n"
        "workspace: {x: [0, 0, 1], y: [0, 0, 1]}\n"
    )
    kin = evaluate_kinematics(robot, np.array([[0.5, 0.0], [2.6, 0.0]]))
    assert kin.reachable.tolist() == [False, False]
    assert kin.first_failing_leg().tolist() == [1, 0]
    assert np.isnan(kin.jacobian[0, 1]).all() and np.isfinite(kin.jacobian[0, 0]).all()


def test_octapod_home_pose_is_symmetric():
    """At the home pose, the octapod's legs have equal lengths (a degenerate, symmetric pose)."""
    from tests.conftest import ROBOTS

    robot = load_robot(ROBOTS / "octapod.yaml")
    kin = evaluate_kinematics(robot, np.array([[0, 0, 0.5, 0, 0, 0]]))
    assert np.ptp(kin.phi) < 1e-11
