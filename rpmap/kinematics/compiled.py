"""Compiled J⁺ for the area maps: the first-order kinematics of every platform and leg kind, per pose.

The maps need, per pose, only whether every leg closes, J⁺ = dΦ/dX and the conditioning
σ_min/σ_max of J⁺. :func:`rpmap.kinematics.evaluate_kinematics` computes them vectorised in numpy
(the tested reference); this module computes the same quantities with one numba loop over poses
(``nogil``, so map tasks run in threads), with the same formulas:

- anchor points p_k(X) and p_X of :func:`rpmap.robot.platform.anchor_points` (``second=False``);
- each leg's closed-form φ(p) and closure derivatives F_φ, F_p of :mod:`rpmap.robot.legs`, the
  singular-leg test ``|F_φ| > 2 · scale · LEG_SINGULARITY_TOLERANCE`` and J⁺_k = −F_p p_X / F_φ;
- the conditioning from the eigenvalues of J⁺ᵀJ⁺ (Householder tridiagonalisation and
  implicit QL here, LAPACK there), recomputed from
  the singular values where it is below ``CONDITIONING_SVD_BELOW``.

Results equal the reference to rounding (tests/test_compiled.py); a pose on the exact edge of a
stroke could in principle fall on the other side by one ulp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap.kinematics import CONDITIONING_SVD_BELOW
from rpmap.robot.legs import LEG_SINGULARITY_TOLERANCE, RotaryLeg, SliderLeg, TelescopicLeg
from rpmap.robot.model import Robot

FloatArray = np.ndarray

PLATFORM_CODES = {"point2d": 0, "planar": 1, "point3d": 2, "spatial": 3}
LEG_CODES = {RotaryLeg: 0, SliderLeg: 1, TelescopicLeg: 2}


@dataclass(frozen=True)
class CompiledRobot:
    """A robot's geometry as plain arrays for the compiled kernels.

    Attributes
    ----------
    platform : int — :data:`PLATFORM_CODES`.
    leg_kind : (n,) int — :data:`LEG_CODES`.
    base, anchor, direction : (n, 3) m, m, 1 — zero-padded to 3 components.
    params : (n, 6) — l1 [m], l2 or rod length [m], branch, stroke min, stroke max [m], scale.
    """

    platform: int
    leg_kind: np.ndarray
    base: FloatArray
    anchor: FloatArray
    direction: FloatArray
    params: FloatArray
    m: int
    dim: int

    @classmethod
    def of(cls, robot: Robot) -> CompiledRobot:
        n = robot.n
        base = np.zeros((n, 3))
        anchor = np.zeros((n, 3))
        direction = np.zeros((n, 3))
        params = np.zeros((n, 6))
        kinds = np.zeros(n, dtype=np.int64)
        for k, leg in enumerate(robot.legs):
            kinds[k] = LEG_CODES[type(leg)]
            dim = leg.base.shape[0]
            base[k, :dim] = leg.base
            anchor[k, :dim] = robot.anchors[k]
            stroke = (-np.inf, np.inf)
            if isinstance(leg, RotaryLeg):
                params[k, :3] = (leg.l1, leg.l2, leg.branch)
            elif isinstance(leg, SliderLeg):
                direction[k, :dim] = leg.direction
                params[k, 1:3] = (leg.length, leg.branch)
                stroke = leg.stroke
            else:
                stroke = leg.stroke
            params[k, 3:5] = stroke
            params[k, 5] = leg.scale()
        return cls(
            platform=PLATFORM_CODES[robot.platform.name],
            leg_kind=kinds,
            base=base,
            anchor=anchor,
            direction=direction,
            params=params,
            m=robot.m,
            dim=robot.platform.dim,
        )


def compiled_kinematics(
    robot: CompiledRobot, poses: FloatArray
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """reachable (P,) bool, J⁺ (P, n, m) (NaN rows where a leg does not close), conditioning (P,).

    Parameters
    ----------
    poses
        (P, m) platform coordinates, m and rad, finite.
    """
    from rpmap.kinematics._kernels import kinematics_kernel

    poses = np.ascontiguousarray(poses, dtype=np.float64)
    P = poses.shape[0]
    n = robot.leg_kind.shape[0]
    reachable = np.empty(P, dtype=np.bool_)
    jacobian = np.empty((P, n, robot.m))
    conditioning = np.empty(P)
    kinematics_kernel(
        poses, robot.platform, robot.dim, robot.leg_kind, robot.base, robot.anchor,
        robot.direction, robot.params, 2.0 * LEG_SINGULARITY_TOLERANCE, CONDITIONING_SVD_BELOW,
        reachable, jacobian, conditioning,
    )
    redo = np.flatnonzero(np.isnan(conditioning))  # small ratios: from the singular values
    if redo.size:
        sv = np.linalg.svd(jacobian[redo], compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            conditioning[redo] = np.where(sv[:, 0] > 0, sv[:, -1] / sv[:, 0], 0.0)
    return reachable, jacobian, conditioning
