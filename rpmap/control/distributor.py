"""Real-time drive-force distribution (thesis 4.2.9, 4.2.22–23): one control period at a time.

At every control period the drive forces are the QP

    min TᵀT   s.t.   J⁺ᵀ T = F_X,   T_min ≤ D(s) T ≤ T_max          (T_max may be inf)

for the sign vector s in use. :class:`ForceDistributor` solves it exactly and fast, one call per
control period (or a batch of points in one call), with the kinematics included when a pose is
given.

Method (compiled, :mod:`rpmap.control._kernels`)
-----------------------------------------------
*Nullspace parametrisation.* A Householder QR of J⁺ (n x m) gives the minimum-norm particular
solution ``T_p = J⁺(J⁺ᵀJ⁺)⁻¹F_X`` and an orthonormal basis N (n x r, r = n − m) of null(J⁺ᵀ).
Every T in equilibrium is ``T = T_p + N z`` and, T_p being orthogonal to range(N),
``TᵀT = T_pᵀT_p + zᵀz``: the QP becomes the projection of the origin onto a polytope of R^r
bounded by 2n half-spaces — equilibrium holds exactly for any z, only r unknowns remain.

*Dual active set (Goldfarb–Idnani).* The projection is solved by the dual method: it starts from
the unconstrained minimum z = 0 (or from the previous call's working set), adds the most violated
bound and drops bounds whose multiplier would turn negative. Every iterate keeps the multipliers
≥ 0 (dual feasibility), so the method ends at a KKT point — feasible to a tolerance below the
``ok`` check's, multipliers ≥ 0, complementary — which for a strictly convex QP is *the* optimum:
the answer is exact, not a solver's approximation. Chosen over a primal active-set method because
it needs no feasible starting point and it proves infeasibility itself (a violated bound that no
step can satisfy). Warm start: consecutive control periods are close, so the previous working set
is usually the optimal one; it is re-solved on the new J⁺ (multipliers of a dropped bound < 0 are
removed first) and the method continues from there — the same answer as a cold start, usually
with no iteration at all.

*Infeasible requests.* When no T meets the bounds, the least max bound violation
``t* = min_z max_i max(T_min,i − s_iT_i, s_iT_i − T_max,i)`` is a small LP in (z, t), solved
exactly by a dense simplex with Bland's rule; then the QP is solved again with every bound
widened by t* (a hair more, ``RELAX_RTOL``): the least-norm forces among the least violating
ones. Equilibrium still holds exactly; ``ok`` is False and ``violation`` ≈ t*. Nothing raises
inside the loop: a singular J⁺ (rank < m), an unreachable pose or non-finite input give NaN
forces, ``ok`` False and ``violation`` inf.

``sign=None`` gives the minimum-norm distribution ``T = J⁺(J⁺ᵀJ⁺)⁻¹F_X`` (4.2.12): no sign
constraints and no bounds at all (T_max is not applied either), ``ok`` means equilibrium only.

Units: forces in drive units (N for linear drives, N·m for rotary ones), F_X in N and N·m, poses
in m and rad. The violation is a max over drives in drive units.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rpmap._typing import BoolArray, FloatArray
from rpmap.errors import PoseError
from rpmap.forces.distribution import BOUND_TOL as _BOUND_TOL
from rpmap.forces.distribution import EQUILIBRIUM_TOL as _EQUILIBRIUM_TOL
from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics
from rpmap.robot.model import Robot
from rpmap.signs import parse_sign, sign_index, sign_vector

#: ``ok`` uses the verification of :mod:`rpmap.forces.distribution`: drive by drive
#: ``T_min − BOUND_TOL (1 + T_min) ≤ D(s)T ≤ T_max + BOUND_TOL (1 + T_max)`` and the relative
#: equilibrium residual ``‖J⁺ᵀT − F_X‖∞ / scale ≤ EQUILIBRIUM_TOL`` (scale: max of |F_X| and
#: Σ_i |J⁺_ik T_i|).
BOUND_TOL = _BOUND_TOL
EQUILIBRIUM_TOL = _EQUILIBRIUM_TOL

MODE_MIN_NORM = 0
MODE_QP = 1


@dataclass(frozen=True)
class Distribution:
    """Drive forces of one call (scalars, T (n,)) or of a batch (leading axis P).

    Attributes
    ----------
    T
        Shape (n,) or (P, n): drive forces T_a (N or N·m per drive); NaN where J⁺ was singular,
        the pose unreachable or the input not finite.
    ok
        bool or (P,) bool: J⁺ᵀT = F_X and T_min ≤ D(s)T ≤ T_max hold to tolerance
        (:data:`BOUND_TOL`, :data:`EQUILIBRIUM_TOL`).
    violation
        float or (P,): 0 where ``ok``; else the least achievable max bound violation (drive units),
        inf where T is NaN.
    """

    T: FloatArray
    ok: bool | BoolArray
    violation: float | FloatArray


_KERNELS: dict = {}


def _kernel(name: str = "distribute_kernel"):
    """A compiled kernel of :mod:`rpmap.control._kernels` (imported on first use: numba compiles or
    loads its cache)."""
    if name not in _KERNELS:
        from rpmap.control import _kernels

        _KERNELS[name] = getattr(_kernels, name)
    return _KERNELS[name]


def _work(n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    from rpmap.control._kernels import work_sizes

    floats, ints = work_sizes(n, m)
    return np.zeros(floats), np.zeros(ints, dtype=np.int64)


def _as_sign(sign: str | Sequence[int] | int | None, n: int) -> npt.NDArray[np.float64] | None:
    if sign is None:
        return None
    if isinstance(sign, str):
        return sign_vector(parse_sign(sign, n), n).astype(np.float64)
    if isinstance(sign, int | np.integer):
        if not 0 <= int(sign) < 2**n:
            raise PoseError(f"sign index {sign} out of range [0, {2**n}) for {n} drives")
        return sign_vector(int(sign), n).astype(np.float64)
    s = np.asarray(sign, dtype=np.float64)
    if s.shape != (n,) or not np.all(np.abs(s) == 1):
        raise PoseError(f"sign vector must have {n} entries ±1, got {np.asarray(sign).tolist()}")
    return s


def _as_bounds(value: npt.ArrayLike, n: int, name: str) -> FloatArray:
    try:
        out = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
    except ValueError as e:
        raise PoseError(f"{name} must be a number or {n} numbers, got {value!r}") from e
    return out


class ForceDistributor:
    """The QP (4.2.9) for one robot and one sign vector, solved exactly at every control period.

    Parameters
    ----------
    robot
        The robot (its compiled kinematics are used when a pose is given).
    sign
        Sign vector s: a string (``'+-+-'``, any form :func:`rpmap.signs.parse_sign` reads), n
        entries ±1, or a sign index (:mod:`rpmap.signs`); None for the minimum-norm distribution
        ``T = J⁺(J⁺ᵀJ⁺)⁻¹F_X`` without sign constraints or bounds.
    T_min, T_max
        Scalar or shape (n,): bounds on D(s)T (N or N·m); default the robot's. T_min finite ≥ 0,
        T_max ≥ T_min, inf allowed. Not used when ``sign`` is None.

    Notes
    -----
    The distributor keeps the working set of its last solved point to warm-start the next call
    (:meth:`reset` forgets it); the answer does not depend on it (up to rounding), only the
    time does. One distributor is not meant for several threads at once.

    A call at a pose is one compiled call (kinematics, then the distribution); from the second
    call on, one pose (or one J⁺) with one load takes the shortest way in (benchmarks/RESULTS.md,
    "Online control": ≈ 9 µs a call on the octapod with the pose).
    """

    def __init__(
        self,
        robot: Robot,
        sign: str | Sequence[int] | int | None,
        *,
        T_min: npt.ArrayLike | None = None,
        T_max: npt.ArrayLike | None = None,
    ) -> None:
        n = robot.n
        self.robot = robot
        self._sign = _as_sign(sign, n)
        lo = _as_bounds(robot.T_min if T_min is None else T_min, n, "T_min")
        hi = _as_bounds(robot.T_max if T_max is None else T_max, n, "T_max")
        if not (np.all(np.isfinite(lo)) and np.all(lo >= 0)):
            raise PoseError(f"T_min must be finite and ≥ 0 for every drive, got {lo.tolist()}")
        if np.any(np.isnan(hi)) or np.any(hi < lo):
            raise PoseError(
                f"T_max must be ≥ T_min for every drive (inf allowed), got {hi.tolist()}"
            )
        self.T_min = lo
        self.T_max = hi
        self._mode = MODE_MIN_NORM if self._sign is None else MODE_QP
        self._params = np.stack([np.ones(n) if self._sign is None else self._sign, lo, hi])
        self._work: tuple[np.ndarray, np.ndarray] | None = None  # (float, int) kernel work
        self._compiled: CompiledRobot | None = None  # the robot's arrays for the kinematics
        self._J = np.empty((0, n, robot.m))  # J⁺ of the last call at poses (kernel output)
        self._n = n
        self._shape_m = (robot.m,)
        # after the first call at a pose: the kernel call of one pose with everything but the
        # pose, the load and the output bound (a control period's Python cost is most of its time)
        self._one_pose: Callable[[FloatArray, FloatArray, FloatArray], None] | None = None

    @property
    def sign(self) -> npt.NDArray[np.int8] | None:
        """Shape (n,) int8: the sign vector s, or None for the minimum-norm distribution."""
        return None if self._sign is None else self._sign.astype(np.int8)

    @property
    def sign_index(self) -> int | None:
        """Index of s (:mod:`rpmap.signs`), or None."""
        return None if self._sign is None else int(sign_index(self._sign))

    def reset(self) -> None:
        """Forget the warm-start working set (the next call starts cold)."""
        if self._work is not None:
            self._work[1][2 * self.robot.n] = 0

    def jacobian_at(self, pose: npt.ArrayLike) -> FloatArray:
        """J⁺ at ``pose`` (m,) or poses (P, m) through the compiled kinematics: (n, m) or (P, n, m),
        NaN rows where a leg does not close."""
        X = self._as_poses(pose)
        J = self._kinematics(X)
        return J[0] if np.ndim(pose) == 1 else J

    def _as_poses(self, pose: npt.ArrayLike) -> FloatArray:
        X = np.asarray(pose, dtype=np.float64)
        m = self.robot.m
        if X.ndim not in (1, 2) or X.shape[-1] != m:
            raise PoseError(
                f"pose must have {m} coordinates ({', '.join(self.robot.coordinates)}), "
                f"got shape {X.shape}"
            )
        return np.ascontiguousarray(X.reshape(-1, m))

    def _compiled_robot(self) -> CompiledRobot:
        if self._compiled is None:
            self._compiled = CompiledRobot.of(self.robot)
        return self._compiled

    def _kinematics(self, X: FloatArray) -> FloatArray:
        """J⁺ (P, n, m) at poses X (P, m): :func:`rpmap.kinematics.compiled.compiled_kinematics`."""
        return compiled_kinematics(self._compiled_robot(), X)[1]

    def distribute(
        self,
        F_X: npt.ArrayLike,
        *,
        pose: npt.ArrayLike | None = None,
        jacobian: npt.ArrayLike | None = None,
    ) -> Distribution:
        """Drive forces for the load ``F_X`` at one point (or a batch of points).

        Parameters
        ----------
        F_X
            Shape (m,) or (P, m): resulting load F_X = F_e + F_D on the platform (N, N·m); (m,)
            with a batch of poses or Jacobians applies to every point.
        pose
            Shape (m,) or (P, m): platform pose(s), m and rad; J⁺ from the compiled kinematics.
        jacobian
            Shape (n, m) or (P, n, m): J⁺ directly (exactly one of ``pose``, ``jacobian``).

        Returns
        -------
        Distribution
            Scalars and T (n,) for one point; arrays with a leading P for a batch (F_X, pose or
            jacobian batched). A batch is solved in order, each point warm-started from the one
            before.

        Raises
        ------
        PoseError
            Shapes that do not fit the robot (never for an infeasible or singular request).
        """
        # the control loop's call, one point and one load: the shortest way in
        if self._one_pose is not None and pose is not None and jacobian is None:
            X = np.asarray(pose, dtype=np.float64)
            F = np.asarray(F_X, dtype=np.float64)
            if X.shape == F.shape == self._shape_m:
                n = self._n
                out = np.empty((1, n + 2))
                self._one_pose(np.ascontiguousarray(X), np.ascontiguousarray(F), out)
                return _result(out, n, False)
        elif self._work is not None and jacobian is not None and pose is None:
            J = np.asarray(jacobian, dtype=np.float64)
            F = np.asarray(F_X, dtype=np.float64)
            if F.shape == self._shape_m and J.shape == (self._n, *self._shape_m):
                n = self._n
                out = np.empty((1, n + 2))
                _kernel()(
                    np.ascontiguousarray(J)[None], np.ascontiguousarray(F)[None], self._params,
                    self._mode, self._work[1], self._work[0], out,
                )
                return _result(out, n, False)
        n, m = self.robot.n, self.robot.m
        if (pose is None) == (jacobian is None):
            raise PoseError("give exactly one of pose= and jacobian=")
        F = np.asarray(F_X, dtype=np.float64)
        if F.ndim not in (1, 2) or F.shape[-1] != m:
            raise PoseError(f"F_X must be ({m},) or (P, {m}), got shape {F.shape}")
        if pose is not None:
            batched = F.ndim == 2 or np.ndim(pose) == 2
            X = self._as_poses(pose)
            robot = self._compiled_robot()
            if robot.numpy_robot is None:  # kinematics and distribution in one compiled call
                return self._at_poses(robot, X, F, batched)
            J = compiled_kinematics(robot, X)[1]
        else:
            J = np.asarray(jacobian, dtype=np.float64)
            if J.ndim not in (2, 3) or J.shape[-2:] != (n, m):
                raise PoseError(f"jacobian must be ({n}, {m}) or (P, {n}, {m}), got {J.shape}")
            batched = J.ndim == 3 or F.ndim == 2
            J = np.ascontiguousarray(J.reshape(-1, n, m))
        J, F2, P = _paired(J, F.reshape(-1, m))
        if self._work is None:
            self._work = _work(n, m)
        out = np.empty((P, n + 2))
        _kernel()(J, F2, self._params, self._mode, self._work[1], self._work[0], out)
        return _result(out, n, batched)

    def _at_poses(
        self, robot: CompiledRobot, X: FloatArray, F: FloatArray, batched: bool
    ) -> Distribution:
        """:func:`rpmap.control._kernels.distribute_poses_kernel` at poses X (P, m)."""
        n, m = self.robot.n, self.robot.m
        X, F2, P = _paired(X, F.reshape(-1, m))
        if self._work is None:
            self._work = _work(n, m)
        if self._J.shape[0] != P:
            self._J = np.empty((P, n, m))
        out = np.empty((P, n + 2))
        kernel = _kernel("distribute_poses_kernel")
        head = (robot.platform, robot.dim, robot.leg_kind, robot.base, robot.anchor, robot.params,
                robot.scale)
        tail = (self._params, self._mode, self._work[1], self._work[0])
        kernel(X, *head, F2, *tail, self._J, out)
        if self._one_pose is None:
            J1 = np.empty((1, n, m))

            def one_pose(X1: FloatArray, F1: FloatArray, out1: FloatArray) -> None:
                kernel(X1.reshape(1, -1), *head, F1.reshape(1, -1), *tail, J1, out1)

            self._one_pose = one_pose
        return _result(out, n, batched)


def _paired(A: FloatArray, F2: FloatArray) -> tuple[FloatArray, FloatArray, int]:
    """Poses (P, m) or Jacobians (P, n, m) and loads (P, m), either P may be 1, broadcast to
    one length P, both C-contiguous.

    Raises
    ------
    PoseError
        Their lengths differ and neither is 1.
    """
    P = max(A.shape[0], F2.shape[0])
    if A.shape[0] != P or F2.shape[0] != P:
        if A.shape[0] not in (1, P) or F2.shape[0] not in (1, P):
            raise PoseError(
                f"F_X and the poses/Jacobians disagree in length: {F2.shape[0]} and {A.shape[0]}"
            )
        A = np.broadcast_to(A, (P, *A.shape[1:]))
        F2 = np.broadcast_to(F2, (P, F2.shape[1]))
    return np.ascontiguousarray(A), np.ascontiguousarray(F2), P


def _result(out: FloatArray, n: int, batched: bool) -> Distribution:
    """The kernel's rows (T, ok, violation) as a :class:`Distribution`."""
    if batched:
        return Distribution(
            T=out[:, :n].copy(), ok=out[:, n] == 1.0, violation=out[:, n + 1].copy()
        )
    return Distribution(T=out[0, :n], ok=bool(out[0, n] == 1.0), violation=float(out[0, n + 1]))


def min_norm_forces(jacobian: npt.ArrayLike, F_X: npt.ArrayLike) -> FloatArray:
    """Minimum-norm drive forces ``T = J⁺(J⁺ᵀJ⁺)⁻¹F_X`` (4.2.12), compiled (no bounds).

    Parameters
    ----------
    jacobian
        Shape (n, m) or (P, n, m): J⁺.
    F_X
        Shape (m,) or (P, m): load (N, N·m).

    Returns
    -------
    numpy.ndarray
        Shape (n,) or (P, n): the T of least Euclidean norm with J⁺ᵀT = F_X; NaN where J⁺ is
        singular (rank < m) or the input is not finite.
    """
    J = np.asarray(jacobian, dtype=np.float64)
    F = np.asarray(F_X, dtype=np.float64)
    if J.ndim not in (2, 3) or F.ndim not in (1, 2) or F.shape[-1] != J.shape[-1]:
        raise PoseError(f"jacobian must be (n, m) or (P, n, m) and F_X (m,) or (P, m); "
                        f"got {J.shape} and {F.shape}")
    batched = J.ndim == 3 or F.ndim == 2
    n, m = J.shape[-2:]
    J3 = J.reshape(-1, n, m)
    F2 = F.reshape(-1, m)
    P = max(J3.shape[0], F2.shape[0])
    if J3.shape[0] not in (1, P) or F2.shape[0] not in (1, P):
        raise PoseError(f"F_X and jacobian disagree in length: {F2.shape[0]} and {J3.shape[0]}")
    J3 = np.ascontiguousarray(np.broadcast_to(J3, (P, n, m)))
    F2 = np.ascontiguousarray(np.broadcast_to(F2, (P, m)))
    out = np.empty((P, n + 2))
    params = np.stack([np.ones(n), np.zeros(n), np.full(n, np.inf)])
    work, iwork = _work(n, m)
    _kernel()(J3, F2, params, MODE_MIN_NORM, iwork, work, out)
    return out[:, :n] if batched else out[0, :n]
