"""Velocity data of moving bodies, the pieces legs build their links' motion from (thesis App. A).

A body b has, exactly from the kinematics at P states (X, Ẋ),

    v_b = A_b Ẋ,   a_b = A_b Ẍ + α_b          (centre of mass, base frame)
    ω_b = B_b Ẋ,   ω̇_b = B_b Ẍ + β_b          (angular velocity: scalar planar, 3-vector spatial)

:mod:`rpmap.kinematics.dynamics` sums the bodies' inertial forces; each leg kind says how its links
move (:meth:`rpmap.robot.legs.Leg.link_motions`) from these primitives: a point moving with the
chain (:class:`PointMotion`), a slender rod between two such points (:func:`rod_motion`), a body
that only translates (:func:`translating_motion`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap._typing import FloatArray


@dataclass(frozen=True)
class PointMotion:
    """A point moving with the mechanism at P states: position (P, d) m, A = ∂position/∂X
    (P, d, m) and α (P, d) m/s², so that its acceleration is A Ẍ + α."""

    position: FloatArray
    A: FloatArray
    alpha: FloatArray


@dataclass(frozen=True)
class DriveMotion:
    """A leg's drive coordinate at P states: φ (P,) rad or m, φ_X = J⁺_k (P, m), the rate
    φ̇ = J⁺_k Ẋ (P,) and the bias ẊᵀH_kẊ (P,), so that φ̈ = J⁺_k Ẍ + bias."""

    phi: FloatArray
    phi_X: FloatArray
    rate: FloatArray
    bias: FloatArray


@dataclass(frozen=True)
class BodyMotion:
    """Velocity data of one body at P poses (see the module docstring)."""

    mass: float
    inertia: FloatArray  # (P,) planar, or (P, 3, 3) spatial, base frame, kg m²
    A: FloatArray  # (P, dim, m)
    alpha: FloatArray  # (P, dim)
    B: FloatArray  # (P, r, m), r = 1 (planar) or 3 (spatial)
    beta: FloatArray  # (P, r)


def cross(w: FloatArray, v: FloatArray) -> FloatArray:
    """w × v: scalar (P, 1) for 2-D vectors, (P, 3) for 3-D."""
    if w.shape[-1] == 2:
        return (w[..., 0] * v[..., 1] - w[..., 1] * v[..., 0])[..., None]
    return np.cross(w, v)


def _cross_matrix(w: FloatArray, A: FloatArray) -> FloatArray:
    """w × (columns of A): (P, r, m)."""
    return np.stack([cross(w, A[:, :, j]) for j in range(A.shape[2])], axis=-1)


def fixed_point(position: FloatArray, P: int, m: int) -> PointMotion:
    """A point fixed in the base frame (position (d,) m), at P states of m coordinates."""
    dim = position.shape[0]
    return PointMotion(
        np.broadcast_to(position, (P, dim)), np.zeros((P, dim, m)), np.zeros((P, dim))
    )


def rod_motion(
    mass: float, inertia: float, start: PointMotion, end: PointMotion, Xd: FloatArray
) -> BodyMotion:
    """A slender rod between two moving points: centre of mass at the midpoint, ``inertia``
    (kg m²) about axes perpendicular to the rod (planar: about z); Ẋ (P, m)."""
    s, A_s, a_s = start.position, start.A, start.alpha
    e, A_e, a_e = end.position, end.A, end.alpha
    w = e - s
    A_w = A_e - A_s
    alpha_w = a_e - a_s
    wd = np.einsum("pdm,pm->pd", A_w, Xd)
    w2 = np.einsum("pd,pd->p", w, w)[:, None]
    B = _cross_matrix(w, A_w) / w2[:, :, None]
    beta = cross(w, alpha_w) / w2 - 2 * np.einsum("pd,pd->p", w, wd)[:, None] * cross(w, wd) / w2**2
    P, dim = w.shape
    if dim == 2:
        I = np.full(P, inertia)
    else:
        u = w / np.sqrt(w2)
        I = inertia * (np.eye(3) - u[:, :, None] * u[:, None, :])
    return BodyMotion(mass, I, 0.5 * (A_s + A_e), 0.5 * (a_s + a_e), B, beta)


def translating_motion(mass: float, point: PointMotion) -> BodyMotion:
    """A body of ``mass`` (kg) that translates with ``point`` and never turns."""
    P, dim, m = point.A.shape
    r = 1 if dim == 2 else 3
    inertia = np.full(P, 0.0) if dim == 2 else np.zeros((P, 3, 3))
    return BodyMotion(mass, inertia, point.A, point.alpha, np.zeros((P, r, m)), np.zeros((P, r)))
