"""Rigid-body dynamics reduced to the platform coordinates (thesis Appendix A).

Each moving body b (the platform and the legs' links) has, exactly from the kinematics,

    v_b = A_b Ẋ,   a_b = A_b Ẍ + α_b          (centre of mass, base frame)
    ω_b = B_b Ẋ,   ω̇_b = B_b Ẍ + β_b          (angular velocity: scalar planar, 3-vector spatial)

where α_b, β_b are J̇_f Ẋ of (A.5); they come from the Hessians of Φ and of the anchor points, so
no finite differences in time are taken. The reduced dynamic force (A.7) is

    F_D = −Σ_b [ A_bᵀ m_b a_b + B_bᵀ (I_b ω̇_b + ω_b × I_b ω_b) ]   (= −J_fᵀ M (J̇_f Ẋ + J_f Ẍ)).

The bodies' velocity data are :class:`rpmap.robot.motion.BodyMotion`; each leg kind gives those
of its links (``Leg.link_motions``, in the kind's file in :mod:`rpmap.robot.legs`) from its drive's
motion and its platform point's. The shipped kinds: a crank is a rigid link turning with φ about
its drive, centre of mass at l1/2; a rod (rotary, slider and telescopic legs) is a slender link
whose centre of mass is its midpoint and whose ``inertia`` is about axes perpendicular to it; a
slider translates along its guide. A telescopic leg's two tubes are lumped into one such rod (its
inertia held constant as it extends).
"""

from __future__ import annotations

import numpy as np

from rpmap._typing import FloatArray
from rpmap.errors import PoseError
from rpmap.kinematics import as_poses, evaluate_kinematics
from rpmap.robot.model import Robot
from rpmap.robot.motion import BodyMotion, DriveMotion, PointMotion
from rpmap.robot.platform import anchor_points, platform_rotation


def body_motions(robot: Robot, X: FloatArray, Xd: FloatArray) -> list[BodyMotion]:
    """Velocity data of every body with mass or inertia, at P states (X, Ẋ) in m, rad, per s."""
    X = as_poses(robot, X)
    Xd = np.asarray(Xd, dtype=float).reshape(X.shape)
    kin = evaluate_kinematics(robot, X)
    if not kin.reachable.all():
        bad = int(np.flatnonzero(~kin.reachable)[0])
        raise PoseError(
            f"state {bad} is unreachable (leg {int(kin.first_failing_leg()[bad]) + 1} does not close)"
        )
    angular = np.flatnonzero(robot.angular)
    Ad = Xd[:, angular]

    def point(anchors: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, p_X, p_AA = anchor_points(robot.platform, X, anchors)
        assert p_AA is not None  # second derivatives asked for (the default)
        bias = np.einsum("pndij,pi,pj->pnd", p_AA, Ad, Ad)
        return p, p_X, bias

    bodies: list[BodyMotion] = []
    body = robot.platform_body
    if body.mass > 0 or np.any(np.asarray(body.inertia) != 0):
        c, c_X, c_bias = point(np.asarray(body.com, dtype=float)[None])
        B, beta, I = _platform_rotation_rates(robot, X, Xd)
        bodies.append(BodyMotion(body.mass, I, c_X[:, 0], c_bias[:, 0], B, beta))
    p, p_X, p_bias = point(robot.anchors)
    phid = np.einsum("pnm,pm->pn", kin.jacobian, Xd)
    phidd_bias = np.einsum("pnij,pi,pj->pn", kin.hessians, Xd, Xd)
    for k, leg in enumerate(robot.legs):
        if not leg.links:
            continue
        drive = DriveMotion(kin.phi[:, k], kin.jacobian[:, k], phid[:, k], phidd_bias[:, k])
        platform_point = PointMotion(p[:, k], p_X[:, k], p_bias[:, k])
        bodies.extend(leg.link_motions(drive, platform_point, Xd))
    return bodies


def _platform_rotation_rates(robot: Robot, X: FloatArray, Xd: FloatArray):
    """B, β (ω = B Ẋ, ω̇ = B Ẍ + β) and the platform inertia in the base frame."""
    P, m = X.shape
    body = robot.platform_body
    if robot.platform.name in ("point2d", "point3d"):
        r = 1 if robot.platform.dim == 2 else 3
        I = np.zeros(P) if r == 1 else np.zeros((P, 3, 3))
        return np.zeros((P, r, m)), np.zeros((P, r)), I
    if robot.platform.name == "planar":
        B = np.zeros((P, 1, m))
        B[:, 0, 2] = 1.0
        return B, np.zeros((P, 1)), np.full(P, float(body.inertia))
    # spatial, R = Rz(yaw) Ry(pitch) Rx(roll): ω = Rz Ry x̂ roll' + Rz ŷ pitch' + ẑ yaw'
    pitch, yaw = X[:, 4], X[:, 5]
    rd, pd, yd = Xd[:, 3], Xd[:, 4], Xd[:, 5]
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    zero, one = np.zeros(P), np.ones(P)
    e_roll = np.stack([cy * cp, sy * cp, -sp], -1)
    e_pitch = np.stack([-sy, cy, zero], -1)
    e_yaw = np.stack([zero, zero, one], -1)
    B = np.zeros((P, 3, m))
    B[:, :, 3], B[:, :, 4], B[:, :, 5] = e_roll, e_pitch, e_yaw
    de_roll = (
        np.stack([-cy * sp, -sy * sp, -cp], -1) * pd[:, None]
        + np.stack([-sy * cp, cy * cp, zero], -1) * yd[:, None]
    )
    de_pitch = np.stack([-cy, -sy, zero], -1) * yd[:, None]
    beta = de_roll * rd[:, None] + de_pitch * pd[:, None]
    R = platform_rotation(robot.platform, X)
    I = R @ np.asarray(body.inertia, dtype=float) @ R.transpose(0, 2, 1)
    return B, beta, I


def reduced_dynamic_force(
    robot: Robot, X: FloatArray, Xd: FloatArray, Xdd: FloatArray
) -> FloatArray:
    """F_D (P, m) of (A.7): N for lengths, N·m for angles; X, Ẋ, Ẍ in m, rad and per s, per s²."""
    X = as_poses(robot, X)
    Xd = np.asarray(Xd, dtype=float).reshape(X.shape)
    Xdd = np.asarray(Xdd, dtype=float).reshape(X.shape)
    F = np.zeros_like(X)
    for b in body_motions(robot, X, Xd):
        a = np.einsum("pdm,pm->pd", b.A, Xdd) + b.alpha
        F -= b.mass * np.einsum("pdm,pd->pm", b.A, a)
        omega = np.einsum("prm,pm->pr", b.B, Xd)
        omega_dot = np.einsum("prm,pm->pr", b.B, Xdd) + b.beta
        if omega.shape[1] == 1:
            torque = b.inertia[:, None] * omega_dot
        else:
            I_omega = np.einsum("pij,pj->pi", b.inertia, omega)
            torque = np.einsum("pij,pj->pi", b.inertia, omega_dot) + np.cross(omega, I_omega)
        F -= np.einsum("prm,pr->pm", b.B, torque)
    return F


def kinetic_energy(robot: Robot, X: FloatArray, Xd: FloatArray) -> FloatArray:
    """E_kin (P,) in J, from the same body model."""
    E = np.zeros(len(np.atleast_2d(X)))
    for b in body_motions(robot, X, Xd):
        v = np.einsum("pdm,pm->pd", b.A, Xd)
        omega = np.einsum("prm,pm->pr", b.B, Xd)
        rot = (
            b.inertia * omega[:, 0] ** 2
            if omega.shape[1] == 1
            else np.einsum("pi,pij,pj->p", omega, b.inertia, omega)
        )
        E += 0.5 * b.mass * np.einsum("pd,pd->p", v, v) + 0.5 * rot
    return E
