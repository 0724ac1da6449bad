"""Reduced dynamics F_D against independent oracles: power balance with the kinetic energy
computed from finite differences in time of the bodies' positions, and hand-derived cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.kinematics import evaluate_kinematics
from rpmap.kinematics.dynamics import kinetic_energy, reduced_dynamic_force
from rpmap.robot import load_robot, load_robot_text
from rpmap.robot.legs import LEG_KINDS
from rpmap.robot.platform import anchor_points, platform_rotation
from tests.conftest import ROBOTS
from tests.leg_kinds import KIND_TEST_DATA, kinds_in

DT = 1e-5


def fd_kinetic_energy(robot, X_of_t, t):
    """E_kin at time t from positions only (joints of the legs, platform pose), central FD in t."""

    def positions(tt):
        X = X_of_t(tt)[None]
        kin = evaluate_kinematics(robot, X, hessians=False)
        return X, kin

    (Xp, kp), (Xm, km) = positions(t + DT), positions(t - DT)
    E = 0.0
    body = robot.platform_body
    com = np.asarray(body.com, dtype=float)[None]
    cp, cm = (
        anchor_points(robot.platform, Xp, com)[0][0, 0],
        anchor_points(robot.platform, Xm, com)[0][0, 0],
    )
    v = (cp - cm) / (2 * DT)
    E += 0.5 * body.mass * v @ v
    Rp, Rm = platform_rotation(robot.platform, Xp)[0], platform_rotation(robot.platform, Xm)[0]
    R = 0.5 * (Rp + Rm)
    W = (Rp - Rm) / (2 * DT) @ R.T  # skew matrix of ω
    if robot.platform.dim == 2:
        omega = W[1, 0]
        E += 0.5 * float(body.inertia) * omega**2
    else:
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        E += 0.5 * omega @ (R @ body.inertia @ R.T) @ omega
    for k, leg in enumerate(robot.legs):
        jp = leg.joints(kp.phi[:, k], kp.points[:, k])
        jm = leg.joints(km.phi[:, k], km.points[:, k])
        for name, link in leg.links.items():
            joints = leg.link_joints[name]
            if len(joints) == 1:  # translates with its joint
                v = (jp[joints[0]] - jm[joints[0]])[0] / (2 * DT)
                E += 0.5 * link.mass * v @ v
                continue
            a, b = joints  # a slender link between two joints, centre of mass at the midpoint
            wp, wm = (jp[b] - jp[a])[0], (jm[b] - jm[a])[0]
            vc = ((jp[a] + jp[b]) - (jm[a] + jm[b]))[0] / 2 / (2 * DT)
            w = 0.5 * (wp + wm)
            wd = (wp - wm) / (2 * DT)
            if w.size == 2:
                omega2 = ((w[0] * wd[1] - w[1] * wd[0]) / (w @ w)) ** 2
            else:
                om = np.cross(w, wd) / (w @ w)
                omega2 = om @ om
            E += 0.5 * link.mass * vc @ vc + 0.5 * link.inertia * omega2
    return E


def check_power_balance(robot, X0, amplitude, freq):
    def X_of_t(t):
        return X0 + amplitude * np.sin(freq * t + 0.3)

    def Xd_of_t(t):
        return amplitude * freq * np.cos(freq * t + 0.3)

    def Xdd_of_t(t):
        return -amplitude * freq**2 * np.sin(freq * t + 0.3)

    t = 0.7
    h = 1e-4
    dE = (fd_kinetic_energy(robot, X_of_t, t + h) - fd_kinetic_energy(robot, X_of_t, t - h)) / (
        2 * h
    )
    F_D = reduced_dynamic_force(robot, X_of_t(t)[None], Xd_of_t(t)[None], Xdd_of_t(t)[None])[0]
    power = F_D @ Xd_of_t(t)
    # the same body model's own energy agrees with the finite-difference one
    E_model = kinetic_energy(robot, X_of_t(t)[None], Xd_of_t(t)[None])[0]
    np.testing.assert_allclose(E_model, fd_kinetic_energy(robot, X_of_t, t), rtol=1e-6)
    scale = max(abs(power), abs(dE), 1e-9)
    assert abs(power + dE) <= 2e-4 * scale, (power, dE)


def test_point_mass_platform_by_hand():
    robot = load_robot_text(
        "platform: {kind: point2d, mass: 2.0}\nlegs:\n"
        "  - {kind: telescopic, base: [0, 0]}\n  - {kind: telescopic, base: [1, 0]}\n"
        "  - {kind: telescopic, base: [0, 1]}\nworkspace: {x: [0.5, 0.5, 1], y: [0.5, 0.5, 1]}\n"
    )
    F = reduced_dynamic_force(
        robot, np.array([[0.3, 0.4]]), np.array([[1.0, -2.0]]), np.array([[3.0, 0.5]])
    )
    np.testing.assert_allclose(F, [[-6.0, -1.0]], atol=1e-14)


def test_planar_platform_off_centre_mass_by_hand():
    """A platform with its mass at r = (0.1, 0) spinning at ψ' = ω: centripetal −m r ω² ... by hand."""
    robot = load_robot_text(
        "platform: {kind: planar, mass: 2.0, com: [0.1, 0.0], inertia: 0.01}\nlegs:\n"
        + "".join(
            f"  - {{kind: telescopic, base: [{bx}, {by}], anchor: [0.05, 0.0]}}\n"
            for bx, by in [(1, 0), (0, 1), (-1, 0), (0, -1)]
        )
        + "workspace: {x: [0, 0, 1], y: [0, 0, 1], psi_deg: [0, 0, 1]}\n"
    )
    omega, alpha = 3.0, 2.0
    F = reduced_dynamic_force(
        robot,
        np.array([[0.0, 0.0, 0.0]]),
        np.array([[0.0, 0.0, omega]]),
        np.array([[0.0, 0.0, alpha]]),
    )[0]
    # com acceleration at psi = 0: tangential r α along y, centripetal −r ω² along x
    a = np.array([-0.1 * omega**2, 0.1 * alpha])
    force = -2.0 * a
    torque = -(0.01 * alpha) + (0.1 * force[1])  # r × (−m a) with r = (0.1, 0)
    np.testing.assert_allclose(F, [force[0], force[1], torque], atol=1e-12)


@pytest.mark.parametrize("name", ["crosshead", "octapod", "rus8"])  # rus8: spatial rotary legs
def test_power_balance_on_shipped_robots(name, rng):
    robot = load_robot(ROBOTS / f"{name}.yaml")
    text = robot.text
    if name == "octapod":  # give the legs masses too, to exercise the rod model in 3-D
        text = text.replace(
            "stroke: [0.3, 0.9]}", "stroke: [0.3, 0.9], links: {rod: {mass: 0.4, inertia: 0.01}}}"
        )
        robot = load_robot_text(text, "octapod-with-rods")
    centre = np.array([0.5 * (a.values[0] + a.values[-1]) for a in robot.workspace])
    span = np.array([0.2 * (a.values[-1] - a.values[0]) for a in robot.workspace])
    for _ in range(3):
        check_power_balance(robot, centre, span * rng.uniform(-1, 1, robot.m), rng.uniform(1, 4))


@st.composite
def massive_robot(draw):
    platform = draw(st.sampled_from(["point2d", "planar", "point3d", "spatial"]))
    dim = 2 if platform in ("point2d", "planar") else 3
    m = {"point2d": 2, "planar": 3, "point3d": 3, "spatial": 6}[platform]
    kinds = kinds_in(dim)  # every registered kind
    oriented = platform in ("planar", "spatial")
    legs = ""
    mass = st.floats(0.1, 2.0)
    for _ in range(m + 1):
        kind = draw(st.sampled_from(kinds))
        base = [round(draw(st.floats(-1, 1)), 3) for _ in range(dim)]
        legs += f"  - kind: {kind}\n    base: {base}\n"
        if oriented:
            legs += f"    anchor: {[round(draw(st.floats(-0.2, 0.2)), 3) for _ in range(dim)]}\n"
        links = ", ".join(
            f"{n}: {{mass: {draw(mass)}, inertia: {draw(mass) / 100}}}"
            for n in LEG_KINDS[kind].link_names
        )
        legs += f"    links: {{{links}}}\n"
        legs += KIND_TEST_DATA[kind].dynamics_keys(draw, dim)
    names = {
        "point2d": ["x", "y"],
        "planar": ["x", "y", "psi_deg"],
        "point3d": ["x", "y", "z"],
        "spatial": ["x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg"],
    }[platform]
    inertia = "0.02" if dim == 2 else "[[0.02, 0, 0], [0, 0.03, 0.001], [0, 0.001, 0.04]]"
    text = (
        f"platform: {{kind: {platform}, mass: {draw(mass)}, com: {[0.05] * dim}, inertia: {inertia}}}\n"
        f"legs:\n{legs}workspace:\n" + "".join(f"  {c}: [0, 0, 1]\n" for c in names)
    )
    return load_robot_text(text, "<random>")


@settings(max_examples=40, deadline=None)
@given(robot=massive_robot(), seed=st.integers(0, 2**32 - 1))
def test_power_balance_on_random_robots(robot, seed):
    rng = np.random.default_rng(seed)
    X0 = rng.uniform(-0.1, 0.1, robot.m)
    amplitude = rng.uniform(-0.05, 0.05, robot.m)
    t_grid = np.linspace(0.6, 0.8, 5)
    kin = evaluate_kinematics(robot, X0 + amplitude * np.sin(2.0 * t_grid[:, None] + 0.3))
    if not kin.reachable.all() or kin.conditioning.min() < 1e-2:
        return
    check_power_balance(robot, X0, amplitude, 2.0)
