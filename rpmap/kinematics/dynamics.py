"""Rigid-body dynamics reduced to the platform coordinates (thesis Appendix A).

Each moving body b (the platform and the legs' links) has, exactly from the kinematics,

    v_b = A_b Ẋ,   a_b = A_b Ẍ + α_b          (centre of mass, base frame)
    ω_b = B_b Ẋ,   ω̇_b = B_b Ẍ + β_b          (angular velocity: scalar planar, 3-vector spatial)

where α_b, β_b are J̇_f Ẋ of (A.5); they come from the Hessians of Φ and of the anchor points, so
no finite differences in time are taken. The reduced dynamic force (A.7) is

    F_D = −Σ_b [ A_bᵀ m_b a_b + B_bᵀ (I_b ω̇_b + ω_b × I_b ω_b) ]   (= −J_fᵀ M (J̇_f Ẋ + J_f Ẍ)).

Link models: a crank is a rigid link turning with φ about its drive, centre of mass at l1/2; a rod
(rotary, slider and telescopic legs) is a slender link whose centre of mass is its midpoint and
whose ``inertia`` is about axes perpendicular to it; a slider translates along its guide. A
telescopic leg's two tubes are lumped into one such rod (its inertia held constant as it extends).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap.kinematics import as_poses, evaluate_kinematics
from rpmap.robot.model import Robot
from rpmap.robot.platform import anchor_points, platform_rotation

FloatArray = np.ndarray


@dataclass(frozen=True)
class BodyMotion:
    """Velocity data of one body at P poses (see the module docstring)."""

    mass: float
    inertia: FloatArray  # (P,) planar, or (P, 3, 3) spatial, base frame, kg m²
    A: FloatArray  # (P, dim, m)
    alpha: FloatArray  # (P, dim)
    B: FloatArray  # (P, r, m), r = 1 (planar) or 3 (spatial)
    beta: FloatArray  # (P, r)


def _cross(w: FloatArray, v: FloatArray) -> FloatArray:
    """w × v: scalar (P, 1) for 2-D vectors, (P, 3) for 3-D."""
    if w.shape[-1] == 2:
        return (w[..., 0] * v[..., 1] - w[..., 1] * v[..., 0])[..., None]
    return np.cross(w, v)


def _cross_matrix(w: FloatArray, A: FloatArray) -> FloatArray:
    """w × (columns of A): (P, r, m)."""
    return np.stack([_cross(w, A[:, :, j]) for j in range(A.shape[2])], axis=-1)


def _rod(mass: float, inertia: float, start: tuple, end: tuple, Xd: FloatArray) -> BodyMotion:
    """A slender rod between two moving points, each given as (position, A, alpha)."""
    (s, A_s, a_s), (e, A_e, a_e) = start, end
    w = e - s
    A_w = A_e - A_s
    alpha_w = a_e - a_s
    wd = np.einsum("pdm,pm->pd", A_w, Xd)
    w2 = np.einsum("pd,pd->p", w, w)[:, None]
    B = _cross_matrix(w, A_w) / w2[:, :, None]
    beta = (
        _cross(w, alpha_w) / w2 - 2 * np.einsum("pd,pd->p", w, wd)[:, None] * _cross(w, wd) / w2**2
    )
    P, dim = w.shape
    if dim == 2:
        I = np.full(P, inertia)
    else:
        u = w / np.sqrt(w2)
        I = inertia * (np.eye(3) - u[:, :, None] * u[:, None, :])
    return BodyMotion(mass, I, 0.5 * (A_s + A_e), 0.5 * (a_s + a_e), B, beta)


def _on_crank(base, r, e, de, J_k, rate, bias_phi) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(position, A, alpha) of the point at distance r along a crank turning with φ."""
    return (
        base + r * e,
        r * de[:, :, None] * J_k[:, None, :],
        r * (de * bias_phi[:, None] - e * rate[:, None] ** 2),
    )


def body_motions(robot: Robot, X: FloatArray, Xd: FloatArray) -> list[BodyMotion]:
    """Velocity data of every body with mass or inertia, at P states (X, Ẋ) in m, rad, per s."""
    X = as_poses(robot, X)
    Xd = np.asarray(Xd, dtype=float).reshape(X.shape)
    P, m = X.shape
    dim = robot.platform.dim
    kin = evaluate_kinematics(robot, X)
    if not kin.reachable.all():
        from rpmap.errors import PoseError

        bad = int(np.flatnonzero(~kin.reachable)[0])
        raise PoseError(
            f"state {bad} is unreachable (leg {int(kin.first_failing_leg()[bad]) + 1} does not close)"
        )
    angular = np.flatnonzero(robot.angular)
    Ad = Xd[:, angular]

    def point(anchors: FloatArray):
        p, p_X, p_AA = anchor_points(robot.platform, X, anchors)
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
    phidd_bias = np.einsum("pnij,pi,pj->pn", kin.hessian, Xd, Xd)
    for k, leg in enumerate(robot.legs):
        if not leg.links:
            continue
        J_k, phi, rate, bias_phi = kin.jacobian[:, k], kin.phi[:, k], phid[:, k], phidd_bias[:, k]
        platform_end = (p[:, k], p_X[:, k], p_bias[:, k])
        if leg.kind == "rotary":
            e = np.stack([np.cos(phi), np.sin(phi)], -1)
            de = np.stack([-np.sin(phi), np.cos(phi)], -1)

            if (crank := leg.links.get("crank")) is not None:
                _, A, alpha = _on_crank(leg.base, 0.5 * leg.l1, e, de, J_k, rate, bias_phi)
                bodies.append(
                    BodyMotion(
                        crank.mass,
                        np.full(P, crank.inertia),
                        A,
                        alpha,
                        J_k[:, None, :],
                        bias_phi[:, None],
                    )
                )
            if (rod := leg.links.get("rod")) is not None:
                bodies.append(
                    _rod(
                        rod.mass,
                        rod.inertia,
                        _on_crank(leg.base, leg.l1, e, de, J_k, rate, bias_phi),
                        platform_end,
                        Xd,
                    )
                )
        elif leg.kind == "slider":
            g = leg.direction
            slider_end = (
                leg.base + phi[:, None] * g,
                g[None, :, None] * J_k[:, None, :],
                g[None, :] * bias_phi[:, None],
            )
            if (slider := leg.links.get("slider")) is not None:
                r = 1 if dim == 2 else 3
                bodies.append(
                    BodyMotion(
                        slider.mass,
                        np.full(P, 0.0) if dim == 2 else np.zeros((P, 3, 3)),
                        slider_end[1],
                        slider_end[2],
                        np.zeros((P, r, m)),
                        np.zeros((P, r)),
                    )
                )
            if (rod := leg.links.get("rod")) is not None:
                bodies.append(_rod(rod.mass, rod.inertia, slider_end, platform_end, Xd))
        elif (rod := leg.links.get("rod")) is not None:
            fixed = (np.broadcast_to(leg.base, (P, dim)), np.zeros((P, dim, m)), np.zeros((P, dim)))
            bodies.append(_rod(rod.mass, rod.inertia, fixed, platform_end, Xd))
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
