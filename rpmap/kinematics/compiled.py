"""Compiled J⁺ for the area maps: the first-order kinematics of every platform and leg kind, per pose.

The maps need, per pose, only whether every leg closes, J⁺ = dΦ/dX and the conditioning
σ_min/σ_max of J⁺. :func:`rpmap.kinematics.evaluate_kinematics` computes them vectorised in numpy
(the tested reference); this module computes the same quantities with one numba loop over poses
(``nogil``, so map tasks run in threads), with the same formulas:

- anchor points p_k(X) and p_X of :func:`rpmap.robot.platform.anchor_points` (``second=False``);
- each leg's closed-form φ(p) and closure derivatives F_φ, F_p by its kind's kernel function
  (``kernel_code``, in the kind's file in :mod:`rpmap.robot.legs`), the singular-leg test
  ``|F_φ| > 2 · scale · LEG_SINGULARITY_TOLERANCE`` and J⁺_k = −F_p p_X / F_φ;
- the conditioning from the eigenvalues of J⁺ᵀJ⁺ (Householder tridiagonalisation and
  implicit QL here, LAPACK there), recomputed from
  the singular values where it is below ``CONDITIONING_SVD_BELOW``.

Results equal the reference to rounding (tests/test_compiled.py); a pose on the exact edge of a
stroke could in principle fall on the other side by one ulp. A robot with a leg kind that has no
kernel code is evaluated by the numpy reference instead (the same results, slower).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap._typing import FloatArray
from rpmap.kinematics import CONDITIONING_SVD_BELOW, evaluate_kinematics
from rpmap.robot.legs import LEG_SINGULARITY_TOLERANCE
from rpmap.robot.model import Robot

PLATFORM_CODES = {"point2d": 0, "planar": 1, "point3d": 2, "spatial": 3}

#: The kinematics kernel's singular-leg tolerance: ``|F_φ| > LEG_TOLERANCE_KERNEL · scale``.
LEG_TOLERANCE_KERNEL = 2.0 * LEG_SINGULARITY_TOLERANCE


@dataclass(frozen=True)
class CompiledRobot:
    """A robot's geometry as plain arrays for the compiled kernels.

    Attributes
    ----------
    platform : int — :data:`PLATFORM_CODES`.
    leg_kind : (n,) int — each leg's ``kernel_code`` (:data:`rpmap.robot.legs.LEG_KINDS`).
    base, anchor : (n, 3) m — zero-padded to 3 components.
    params : (n, K) — each leg's ``kernel_params()``, zero-padded to the longest.
    scale : (n,) — each leg's ``scale()`` (the singular-leg test).
    numpy_robot : the robot itself when one of its legs has no kernel code the kernel dispatches
        (None otherwise): :func:`compiled_kinematics` then evaluates it with the numpy kinematics.
    """

    platform: int
    leg_kind: np.ndarray
    base: FloatArray
    anchor: FloatArray
    params: FloatArray
    scale: FloatArray
    m: int
    dim: int
    numpy_robot: Robot | None = None

    @classmethod
    def of(cls, robot: Robot) -> CompiledRobot:
        from rpmap.kinematics._kernels import KERNEL_CODES  # numba: see compiled_kinematics

        n = robot.n
        base = np.zeros((n, 3))
        anchor = np.zeros((n, 3))
        rows = [leg.kernel_params() for leg in robot.legs]
        params = np.zeros((n, max(1, *(len(row) for row in rows))))
        scale = np.zeros(n)
        kinds = np.zeros(n, dtype=np.int64)
        compiled = True
        for k, leg in enumerate(robot.legs):
            if leg.kernel_code not in KERNEL_CODES:
                compiled = False
            else:
                kinds[k] = leg.kernel_code
            dim = leg.base.shape[0]
            base[k, :dim] = leg.base
            anchor[k, :dim] = robot.anchors[k]
            params[k, : len(rows[k])] = rows[k]
            scale[k] = leg.scale()
        return cls(
            platform=PLATFORM_CODES[robot.platform.name],
            leg_kind=kinds,
            base=base,
            anchor=anchor,
            params=params,
            scale=scale,
            m=robot.m,
            dim=robot.platform.dim,
            numpy_robot=None if compiled else robot,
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
    if robot.numpy_robot is not None:  # a leg kind without kernel code
        kin = evaluate_kinematics(robot.numpy_robot, poses, hessians=False)
        return kin.reachable, kin.jacobian, kin.conditioning
    from rpmap.kinematics._kernels import kinematics_kernel

    poses = np.ascontiguousarray(poses, dtype=np.float64)
    P = poses.shape[0]
    n = robot.leg_kind.shape[0]
    reachable = np.empty(P, dtype=np.bool_)
    jacobian = np.empty((P, n, robot.m))
    conditioning = np.empty(P)
    kinematics_kernel(
        poses, robot.platform, robot.dim, robot.leg_kind, robot.base, robot.anchor, robot.params,
        robot.scale, LEG_TOLERANCE_KERNEL, CONDITIONING_SVD_BELOW,
        reachable, jacobian, conditioning,
    )
    redo = np.flatnonzero(np.isnan(conditioning))  # small ratios: from the singular values
    if redo.size:
        sv = np.linalg.svd(jacobian[redo], compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            conditioning[redo] = np.where(sv[:, 0] > 0, sv[:, -1] / sv[:, 0], 0.0)
    return reachable, jacobian, conditioning
