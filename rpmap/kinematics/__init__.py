"""Vectorised inverse kinematics: Φ(X), J⁺ = dΦ/dX and the Hessians ∂²Φ_k/∂X∂X over many poses.

Every leg closes with one equation F(φ, p) = 0 between its drive coordinate φ and its platform
point p(X). Implicit differentiation gives, per leg,

    φ_p  = −F_p / F_φ
    φ_pp = −(F_pp + F_φp φ_pᵀ + φ_p F_φpᵀ + F_φφ φ_p φ_pᵀ) / F_φ

and the chain rule through the platform, ``J⁺_k = φ_p · p_X`` and
``H_k = p_Xᵀ φ_pp p_X + Σ_d φ_p[d] p_XX[d]`` (p_XX has only its angular block) — exact, no finite differences, the same code for every
leg kind and platform kind. The Python loop runs over legs (n ≤ a few dozen), never over poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap._typing import BoolArray, FloatArray
from rpmap.errors import PoseError
from rpmap.robot.legs import LEG_SINGULARITY_TOLERANCE
from rpmap.robot.model import Robot
from rpmap.robot.platform import anchor_points


@dataclass(frozen=True)
class KinematicsResult:
    """Inverse kinematics at P poses; NaN wherever a pose is unreachable.

    Attributes
    ----------
    reachable : (P,) bool — every leg closes, none at a leg singularity.
    leg_reachable : (P, n) bool — per leg.
    phi : (P, n) — drive coordinates, rad (rotary) or m (linear).
    jacobian : (P, n, m) — J⁺ = dΦ/dX, per m or per rad of X.
    hessian : (P, n, m, m) or None — ∂²Φ_k/∂X_i∂X_j (None when not asked for).
    conditioning : (P,) — σ_min/σ_max of J⁺ (0 where unreachable): near 0 is a singular pose.
    points : (P, n, dim) — the legs' platform points in the base frame, m.
    """

    reachable: BoolArray
    leg_reachable: BoolArray
    phi: FloatArray
    jacobian: FloatArray
    hessian: FloatArray | None
    conditioning: FloatArray
    points: FloatArray

    @property
    def hessians(self) -> FloatArray:
        """``hessian``, which must have been evaluated (``evaluate_kinematics(..., hessians=True)``,
        the default); ValueError otherwise."""
        if self.hessian is None:
            raise ValueError("the Hessians were not evaluated (hessians=False)")
        return self.hessian

    def first_failing_leg(self) -> np.ndarray:
        """(P,) index of the first leg that does not close, −1 where the pose is reachable."""
        failing = ~self.leg_reachable
        return np.where(failing.any(axis=1), failing.argmax(axis=1), -1)


def as_poses(robot: Robot, poses: FloatArray) -> FloatArray:
    """Check and convert an array of poses to float (P, m)."""
    poses = np.asarray(poses, dtype=float)
    if poses.ndim == 1:
        poses = poses[None, :]
    if poses.ndim != 2 or poses.shape[1] != robot.m:
        raise PoseError(
            f"poses must have {robot.m} coordinates ({', '.join(robot.coordinates)}), "
            f"got an array of shape {poses.shape}"
        )
    if not np.all(np.isfinite(poses)):
        raise PoseError("poses must be finite numbers")
    return poses


#: :func:`jacobian_conditioning` takes σ_min/σ_max from the eigenvalues of J⁺ᵀJ⁺ (relative error
#: ~1e-16 / conditioning²) and recomputes it by an SVD where it is below this (error <= ~1e-8).
CONDITIONING_SVD_BELOW = 1e-4


def jacobian_conditioning(jacobian: FloatArray) -> FloatArray:
    """σ_min/σ_max of J⁺ at every pose, shape (P,) from ``jacobian`` (P, n, m), finite.

    The eigenvalues of the m x m Gram matrix J⁺ᵀJ⁺ are σ²; they cost half an SVD. Their
    rounding error is ~1e-16 σ_max², so where the ratio comes out below
    ``CONDITIONING_SVD_BELOW`` it is recomputed from the singular values.
    """
    gram = np.matmul(np.swapaxes(jacobian, 1, 2), jacobian)
    eig = np.linalg.eigvalsh(gram)  # ascending
    largest = eig[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.sqrt(np.clip(eig[:, 0], 0.0, None) / largest)
    ratio = np.where(largest > 0, ratio, 0.0)
    redo = np.flatnonzero(ratio < CONDITIONING_SVD_BELOW)
    if redo.size:
        sv = np.linalg.svd(jacobian[redo], compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio[redo] = np.where(sv[:, 0] > 0, sv[:, -1] / sv[:, 0], 0.0)
    return ratio


def evaluate_kinematics(robot: Robot, poses: FloatArray, hessians: bool = True) -> KinematicsResult:
    """Inverse kinematics of ``robot`` at every pose, vectorised.

    Parameters
    ----------
    poses
        (P, m) platform coordinates, lengths in m, angles in rad.
    hessians
        Compute the Hessians (the area maps need only J⁺; without them ``hessian`` is None).
    """
    poses = as_poses(robot, poses)
    # absurd poses (1e300 m) overflow to inf/NaN, which the closure tests read as unreachable
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _evaluate(robot, poses, hessians)


def _evaluate(robot: Robot, poses: FloatArray, hessians: bool) -> KinematicsResult:
    P, m, n = poses.shape[0], robot.m, robot.n
    p, p_X, p_AA = anchor_points(robot.platform, poses, robot.anchors, second=hessians)
    angular = np.flatnonzero(robot.angular)
    phi = np.empty((P, n))
    jacobian = np.empty((P, n, m))
    hessian = np.empty((P, n, m, m)) if hessians else None
    leg_ok = np.zeros((P, n), dtype=bool)
    for k, leg in enumerate(robot.legs):
        pk = p[:, k]
        phi_k, ok = leg.solve(pk)
        c = leg.constraint(np.where(ok, phi_k, 0.0), pk)
        ok &= np.abs(c.F_phi) > 2 * leg.scale() * LEG_SINGULARITY_TOLERANCE
        F_phi = np.where(ok, c.F_phi, 1.0)
        phi_p = -c.F_p / F_phi[:, None]
        pX_k = p_X[:, k]
        J_k = np.matmul(phi_p[:, None, :], pX_k)[:, 0]
        leg_ok[:, k] = ok
        phi[:, k] = phi_k
        jacobian[:, k] = J_k
        if hessian is None or p_AA is None:  # not asked for
            continue
        cross = c.F_phip[:, :, None] * phi_p[:, None, :]
        phi_pp = (
            -(
                c.F_pp
                + cross
                + cross.transpose(0, 2, 1)
                + c.F_phiphi[:, None, None] * phi_p[:, :, None] * phi_p[:, None, :]
            )
            / F_phi[:, None, None]
        )
        H_k = np.matmul(pX_k.transpose(0, 2, 1), np.matmul(phi_pp, pX_k))
        if len(angular):
            a = len(angular)
            H_k[:, angular[:, None], angular[None, :]] += np.matmul(
                phi_p[:, None, :], p_AA[:, k].reshape(P, -1, a * a)
            ).reshape(P, a, a)
        hessian[:, k] = H_k
    reachable: BoolArray = np.all(leg_ok, axis=1)
    # NaN out what does not exist, once, rather than per leg with masks
    phi[~leg_ok] = np.nan
    jacobian[~leg_ok] = np.nan
    if hessian is not None:
        hessian[~leg_ok] = np.nan
    conditioning = np.zeros(P)
    if reachable.any():
        conditioning[reachable] = jacobian_conditioning(jacobian[reachable])
    return KinematicsResult(
        reachable=reachable,
        leg_reachable=leg_ok,
        phi=phi,
        jacobian=jacobian,
        hessian=hessian,
        conditioning=conditioning,
        points=p,
    )


__all__ = ["KinematicsResult", "as_poses", "evaluate_kinematics", "jacobian_conditioning"]
