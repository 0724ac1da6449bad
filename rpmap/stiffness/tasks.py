"""Control tasks for the workspace stiffness (thesis 4.1.2.1–4.1.2.5), pose by pose.

At every pose the drive forces T (n,) must produce the required load, J⁺ᵀ T = F_e (4.1.9,
condition A); each task adds conditions on K_X = Σ_k T_k H_k + J⁺ᵀ K_Φ J⁺ (4.1.6), whose entries
are affine in T. The tasks and the drives they need (m = DOF, n = drives):

- ``isotropic``: A; B: k_hh = k_11; C: k_ij = 0 for i < j (4.1.20–4.1.21);
  n ≥ m + (m/2+1)(m−1) (4.1.22).
- ``isotropic-k``: A, B, C; D: k_11 = k given (4.1.27); n ≥ m(m+3)/2 (4.1.26).
- ``max-isotropic``: max k_11 s.t. A, B, C, |T_k| ≤ T_max,k (LP, 4.1.28);
  n ≥ m + (m/2+1)(m−1) (4.1.29).
- ``max-k11``: max k_11 s.t. A, |T_k| ≤ T_max,k (LP; not in the thesis); n ≥ m + 1.
- ``max-directional``: max K_S(d) = dᵀK_X d/dᵀd s.t. A, |T_k| ≤ T_max,k (LP, 4.1.36); n ≥ m + 1.
- ``assign``: A; k_ij = K_target,ij for i ≤ j (4.1.38); n ≥ m(m+3)/2.

The thesis states equalities for the equality tasks (4.1.22, 4.1.26); with *more* drives than
equations this module picks, by a stated criterion (``CRITERIA``), the minimum-2-norm T (the
pseudo-inverse solution); if that leaves the T_max box, the T minimising max_k |T_k|/T_max,k (an LP)
instead; the pose is infeasible only if no T in the box satisfies the equations. With exactly as
many drives as equations, T is the unique solution and exceeding T_max makes the pose infeasible.

``max-k11`` exists because for n = m + (m/2+1)(m−1) (e.g. 4 drives, 2 DOF) the equalities of
``max-isotropic`` are already square: there is nothing left to maximise, and the result equals
``isotropic``. The thesis's Fig. 5.4 numbers (mean k_a11 ≈ 113 N/m) are close to what maximising
k_11 under equilibrium and the torque limits alone gives; this task computes that.

Per pose the outcome is a status (``STATUS_NAMES``): solved, infeasible (no T within T_max),
singular (J⁺ or the task's equation system rank-deficient), unreachable (NaN kinematics) or failed
(the LP solver stopped without a verdict — never read as infeasible).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rpmap.errors import PoseError, RpmapError
from rpmap.stiffness.matrices import (
    FloatArray,
    _as_stack,
    _unit_directions,
    active_stiffness,
    apply_gear_ratios,
    directional_stiffness,
    is_positive_definite,
    passive_stiffness,
    stiffness_eigenvalues,
)

#: A pose is kinematically singular when σ_min/σ_max of J⁺ is below this (default).
DEFAULT_SINGULAR_THRESHOLD = 1e-6
#: The task's equation matrix (rows scaled to unit length) is rank-deficient when
#: σ_min/σ_max is below this.
EQUATION_RCOND = 1e-10
#: Relative slack when checking |T_k| ≤ T_max,k for a solution of the equations.
BOUND_RTOL = 1e-9

STATUS_SOLVED = 0
STATUS_INFEASIBLE = 1
STATUS_SINGULAR = 2
STATUS_UNREACHABLE = 3
STATUS_FAILED = 4
#: Names of the status codes, indexed by code.
STATUS_NAMES = ("solved", "infeasible", "singular", "unreachable", "failed")


def status_counts(status: ArrayLike) -> dict[str, int]:
    """Number of poses per status name (:data:`STATUS_NAMES`) of the codes ``status``."""
    codes = np.asarray(status)
    return {name: int(np.sum(codes == code)) for code, name in enumerate(STATUS_NAMES)}


TASKS = ("isotropic", "isotropic-k", "max-isotropic", "max-k11", "max-directional", "assign")

#: How T is chosen in each task (stored with results).
CRITERIA = {
    "isotropic": "unique solution of A,B,C when n equals the equation count; otherwise the "
    "minimum-2-norm solution (pseudo-inverse), or if that exceeds T_max the solution minimising "
    "max|T_k|/T_max,k (LP)",
    "isotropic-k": "as isotropic, with D: k_11 = k added",
    "assign": "as isotropic, with k_ij = K_target,ij (i <= j) in place of B, C",
    "max-isotropic": "LP (HiGHS): maximise k_11 subject to A,B,C and |T_k| <= T_max,k",
    "max-k11": "LP (HiGHS): maximise k_11 subject to A and |T_k| <= T_max,k (no isotropy)",
    "max-directional": "LP (HiGHS): maximise K_S(d) subject to A and |T_k| <= T_max,k",
}


def isotropy_equation_count(m: int) -> int:
    """m + (m/2 + 1)(m − 1): equations A, B, C of the isotropic task (4.1.22): 4, 8, 13, 19, 26."""
    return m + (m + 2) * (m - 1) // 2


def required_drives(task: str, m: int) -> int:
    """Smallest number of drives n for which ``task`` is posed at all on an m-DOF robot."""
    if task in ("isotropic", "max-isotropic"):
        return isotropy_equation_count(m)
    if task in ("isotropic-k", "assign"):
        return m * (m + 3) // 2
    if task in ("max-k11", "max-directional"):
        return m + 1
    raise RpmapError(f"unknown stiffness task {task!r}; choose one of {', '.join(TASKS)}")


def check_drive_count(task: str, n: int, m: int) -> None:
    """Raise RpmapError when an n-drive, m-DOF robot has too few drives for ``task``."""
    needed = required_drives(task, m)
    if n < needed:
        why = {
            "isotropic": "m + (m/2+1)(m-1) equations A, B, C (4.1.22)",
            "max-isotropic": "m + (m/2+1)(m-1) equality constraints (4.1.29)",
            "isotropic-k": "m(m+3)/2 equations A-D (4.1.26)",
            "assign": "m(m+3)/2 equations: F_e and the m(m+1)/2 entries of K_X (4.1.38)",
            "max-k11": "m + 1 drives, else equilibrium fixes T and nothing is left to maximise",
            "max-directional": "m + 1 drives, else equilibrium fixes T and nothing is left "
            "to maximise (4.1.37)",
        }[task]
        raise RpmapError(
            f"task {task!r} needs n >= {needed} drives for m = {m} DOF ({why}); "
            f"this robot has n = {n}"
        )


@dataclass(frozen=True)
class StiffnessTaskResult:
    """Outcome of a stiffness control task at P poses.

    Attributes
    ----------
    task
        Task name (one of ``TASKS``).
    condition_on
        ``"total"`` or ``"active"``: which stiffness the conditions and ``objective`` concern.
    status
        (P,) int8 codes, see ``STATUS_NAMES``.
    T
        (P, n) drive (motor, with gears) forces, NaN where not solved; N or N·m.
    K_Xa
        (P, m, m) active stiffness for T (4.1.7a), NaN where not solved.
    K_Xp
        (P, m, m) passive stiffness (4.1.8; with gears J⁺ᵀ diag(i² k_Θ) J⁺), NaN where unreachable.
    objective
        (P,) the maximised/assigned quantity: k_11 (all tasks but max-directional) or K_S along
        ``direction``, of K_X (``condition_on="total"``) or of K_Xa (``"active"``); NaN where
        not solved.
    direction
        (P, m) unit directions of max-directional, else None.
    n_equations
        Number of equality rows (A plus the task's conditions).
    criterion
        How T is chosen (text of ``CRITERIA``).
    """

    task: str
    condition_on: str
    status: NDArray[np.int8]
    T: FloatArray
    K_Xa: FloatArray
    K_Xp: FloatArray
    objective: FloatArray
    direction: FloatArray | None
    n_equations: int
    criterion: str

    @property
    def K_X(self) -> FloatArray:
        """Total stiffness K_Xa + K_Xp, (P, m, m)."""
        return self.K_Xa + self.K_Xp

    @property
    def solved(self) -> NDArray[np.bool_]:
        """(P,) poses with status solved."""
        return self.status == STATUS_SOLVED

    def positive_definite(self) -> NDArray[np.bool_]:
        """(P,) whether K_X is positive definite (False where not solved)."""
        return is_positive_definite(self.K_X)

    def eigenvalues(self) -> FloatArray:
        """(P, m) eigenvalues of K_X, ascending."""
        return stiffness_eigenvalues(self.K_X)

    def status_counts(self) -> dict[str, int]:
        """Number of poses per status name."""
        return status_counts(self.status)


def _isotropy_rows(H: FloatArray, Kp: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Rows B (k_hh − k_11 = 0) and C (k_ij = 0, i < j): A (P, r, n), b (P, r)."""
    m = H.shape[2]
    rows, rhs = [], []
    for h in range(1, m):
        rows.append(H[:, :, h, h] - H[:, :, 0, 0])
        rhs.append(-(Kp[:, h, h] - Kp[:, 0, 0]))
    for i in range(m - 1):
        for j in range(i + 1, m):
            rows.append(H[:, :, i, j])
            rhs.append(-Kp[:, i, j])
    P, n = H.shape[:2]
    if not rows:
        return np.zeros((P, 0, n)), np.zeros((P, 0))
    return np.stack(rows, axis=1), np.stack(rhs, axis=1)


def _assign_rows(
    H: FloatArray, Kp: FloatArray, K_target: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Rows k_ij = K_target,ij for i ≤ j: A (P, m(m+1)/2, n), b (P, m(m+1)/2)."""
    m = H.shape[2]
    iu, ju = np.triu_indices(m)
    A = np.moveaxis(H[:, :, iu, ju], 2, 1)
    b = K_target[:, iu, ju] - Kp[:, iu, ju]
    return A, b


def _conditioning(J: FloatArray) -> FloatArray:
    """σ_min/σ_max of each J⁺ (P,), NaN where J⁺ has NaN."""
    out = np.full(J.shape[0], np.nan)
    finite = np.all(np.isfinite(J), axis=(1, 2))
    if np.any(finite):
        s = np.linalg.svd(J[finite], compute_uv=False)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[finite] = np.where(s[:, 0] > 0, s[:, -1] / s[:, 0], 0.0)
    return out


def _scale_rows(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Rows of A (P, r, n) scaled to unit length, b alike; also (P,) whether any row is zero."""
    norm = np.linalg.norm(A, axis=2)
    zero = np.any(norm == 0, axis=1)
    safe = np.where(norm == 0, 1.0, norm)
    return A / safe[:, :, None], b / safe, zero


def _linprog(c, A_eq, b_eq, bounds):
    """scipy's HiGHS LP; imported lazily (nothing happens at import time)."""
    from scipy.optimize import linprog

    return linprog(c, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")


def _sign_bounds(fixed: FloatArray) -> list[tuple[float | None, float | None]]:
    """Bounds of the variables T: ≥ 0 for a drive fixed to +1, ≤ 0 for −1, else free."""
    return [(0.0, None) if f > 0 else (None, 0.0) if f < 0 else (None, None) for f in fixed]


def _min_max_ratio(
    A: FloatArray, b: FloatArray, T_max: FloatArray, fixed: FloatArray
) -> tuple[int, FloatArray | None]:
    """Solve min t s.t. A T = b, |T_k| ≤ t T_max,k, sign(T_k) = fixed_k where fixed_k ≠ 0, for
    one pose; return (status, T)."""
    r, n = A.shape
    finite = np.isfinite(T_max)
    # variables [T (n), t]; −T_k − t T_max,k ≤ 0 and T_k − t T_max,k ≤ 0 for finite bounds
    c = np.zeros(n + 1)
    c[-1] = 1.0
    idx = np.flatnonzero(finite)
    A_ub = np.zeros((2 * idx.size, n + 1))
    A_ub[np.arange(idx.size), idx] = 1.0
    A_ub[idx.size + np.arange(idx.size), idx] = -1.0
    A_ub[:, -1] = -np.concatenate([T_max[idx], T_max[idx]])
    from scipy.optimize import linprog

    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.zeros(2 * idx.size),
        A_eq=np.hstack([A, np.zeros((r, 1))]),
        b_eq=b,
        bounds=_sign_bounds(fixed) + [(0, None)],
        method="highs",
    )
    if res.status != 0:
        return (STATUS_INFEASIBLE if res.status == 2 else STATUS_FAILED), None
    if res.x[-1] > 1.0 + BOUND_RTOL:
        return STATUS_INFEASIBLE, None
    return STATUS_SOLVED, res.x[:n]


def _solve_equalities(
    A: FloatArray, b: FloatArray, T_max: FloatArray, todo: NDArray[np.bool_], fixed: FloatArray
) -> tuple[NDArray[np.int8], FloatArray]:
    """Equality tasks: T with A T = b (see the module docstring for the criterion)."""
    P, r, n = A.shape
    status = np.full(P, STATUS_SINGULAR, dtype=np.int8)
    T = np.full((P, n), np.nan)
    idx = np.flatnonzero(todo)
    if idx.size == 0:
        return status, T
    As, bs, zero_row = _scale_rows(A[idx], b[idx])
    s = np.linalg.svd(As, compute_uv=False)
    full_rank = (~zero_row) & (s[:, -1] > EQUATION_RCOND * s[:, 0])
    good = idx[full_rank]
    if good.size:
        T_good = np.einsum("pnr,pr->pn", np.linalg.pinv(As[full_rank]), bs[full_rank])
        T[good] = T_good
        status[good] = STATUS_SOLVED
        over = np.any(np.abs(T_good) > T_max * (1.0 + BOUND_RTOL), axis=1)
        over |= np.any(T_good * fixed < 0, axis=1)  # a fixed drive sign is violated
        for p_local in np.flatnonzero(over):
            p = good[p_local]
            if r == n:
                status[p], T[p] = STATUS_INFEASIBLE, np.nan
                continue
            st, t = _min_max_ratio(A[p], b[p], T_max, fixed)
            status[p] = st
            T[p] = t if t is not None else np.nan
    return status, T


def _maximise(
    c: FloatArray,
    A: FloatArray,
    b: FloatArray,
    T_max: FloatArray,
    todo: NDArray[np.bool_],
    fixed: FloatArray,
) -> tuple[NDArray[np.int8], FloatArray]:
    """LP tasks: per pose maximise c·T s.t. A T = b, −T_max ≤ T ≤ T_max, and T_k ≥ 0 (≤ 0)
    where drive k's sign is fixed to +1 (−1) (HiGHS)."""
    P, r, n = A.shape
    status = np.full(P, STATUS_SINGULAR, dtype=np.int8)
    T = np.full((P, n), np.nan)
    bounds = np.column_stack([np.where(fixed > 0, 0.0, -T_max), np.where(fixed < 0, 0.0, T_max)])
    for p in np.flatnonzero(todo):
        As, bs, _ = _scale_rows(A[p : p + 1], b[p : p + 1])
        res = _linprog(-c[p], As[0], bs[0], bounds)
        if res.status == 0:
            status[p], T[p] = STATUS_SOLVED, res.x
        elif res.status == 2:
            status[p] = STATUS_INFEASIBLE
        else:
            status[p] = STATUS_FAILED
    return status, T


def solve_stiffness_task(
    task: str,
    jacobian: ArrayLike,
    hessian: ArrayLike,
    F_e: ArrayLike,
    *,
    k_phi: ArrayLike | None = None,
    T_max: ArrayLike | None = None,
    k: float | None = None,
    K_target: ArrayLike | None = None,
    direction: ArrayLike | None = None,
    gear_ratio: ArrayLike | None = None,
    singular_threshold: float = DEFAULT_SINGULAR_THRESHOLD,
    condition_on: str = "total",
    fixed_signs: ArrayLike | None = None,
) -> StiffnessTaskResult:
    """Solve a stiffness control task (module docstring) at every pose.

    Parameters
    ----------
    task
        One of ``TASKS``.
    jacobian, hessian
        (P, n, m) J⁺ = dΦ/dX and (P, n, m, m) ∂²Φ_k/∂X_i∂X_j; NaN rows = unreachable poses.
    F_e
        (m,) or (P, m): required load on the platform (N, N·m), J⁺ᵀ T = F_e.
    k_phi
        (n,) drive stiffnesses (N·m/rad or N/m; with gears the motors' k_Θ). Default 0.
    T_max
        (n,) or scalar: |T_k| ≤ T_max,k (motor side with gears); may be inf for the equality
        tasks, must be finite for the LP tasks. Default inf.
    k
        ``isotropic-k``: the prescribed k_11 = k (N/m).
    K_target
        ``assign``: (m, m) or (P, m, m) symmetric prescribed K_X.
    direction
        ``max-directional``: (m,) or (P, m) direction d of K_S (any length).
    gear_ratio
        (n,) or scalar, optional: per-drive ratios i_k (5.1.3–5.1.6); T, T_max, k_phi are then
        motor quantities.
    singular_threshold
        Poses with σ_min/σ_max(J⁺) below it get status singular (J⁺ uses the drives' units).
    condition_on
        ``"total"`` (default): the conditions and the objective concern K_X = K_Xa + K_Xp, as in
        (4.1.21)–(4.1.36). ``"active"``: they concern K_Xa alone (the 4.1.2.1 derivation with
        K_Φ = 0; the reading under which the Fig. 5.4 study is feasible with T_max = 10 N·m —
        cancelling the anisotropy of a 10⁴–10⁵ N/m K_Xp needs far larger torques). K_Xp is
        computed from ``k_phi`` and reported either way; ``objective`` is then k_a11 or K_Sa.
    fixed_signs
        (n,), optional: +1 / −1 where a drive's force has a fixed sign (a cable's +1), 0 where
        it is free. The LP tasks bound those forces to their sign; an equality task's solution
        that violates one is replaced by a sign-respecting solution of the same equations where
        one exists (min max |T_k|/T_max,k), else the pose is infeasible.

    Raises
    ------
    RpmapError
        Unknown task, too few drives (the message names the n needed), missing or inconsistent
        parameters. A pose whose LP stops without a verdict gets status failed (no exception).
    """
    if task not in TASKS:
        raise RpmapError(f"unknown stiffness task {task!r}; choose one of {', '.join(TASKS)}")
    J = _as_stack("jacobian", jacobian, 3)
    H = _as_stack("hessian", hessian, 4)
    P, n, m = J.shape
    if H.shape != (P, n, m, m):
        raise PoseError(f"hessian: expected shape {(P, n, m, m)}, got {H.shape}")
    check_drive_count(task, n, m)
    if gear_ratio is not None:
        J, H = apply_gear_ratios(J, H, gear_ratio)
    kp = np.zeros(n) if k_phi is None else np.asarray(k_phi, dtype=np.float64)
    fixed = np.zeros(n) if fixed_signs is None else np.asarray(fixed_signs, dtype=np.float64)
    if fixed.shape != (n,) or not np.all(np.isin(fixed, (-1.0, 0.0, 1.0))):
        raise PoseError(f"fixed_signs: expected ({n},) entries +1, -1 or 0, got {fixed_signs!r}")
    t_max = np.broadcast_to(
        np.asarray(np.inf if T_max is None else T_max, dtype=np.float64), (n,)
    ).copy()
    if np.any(t_max <= 0) or np.any(np.isnan(t_max)):
        raise RpmapError(f"T_max: every bound must be > 0, got {t_max.tolist()}")
    if task.startswith("max-") and not np.all(np.isfinite(t_max)):
        raise RpmapError(
            f"task {task!r} is an LP over the box |T_k| <= T_max,k: T_max must be "
            f"finite for every drive, got {t_max.tolist()}"
        )
    F = np.asarray(F_e, dtype=np.float64)
    F = np.broadcast_to(F, (P, m)) if F.shape == (m,) else F
    if F.shape != (P, m):
        raise PoseError(f"F_e: expected shape ({m},) or ({P}, {m}), got {np.shape(F_e)}")

    if condition_on not in ("total", "active"):
        raise RpmapError(f"condition_on must be 'total' or 'active', got {condition_on!r}")
    Kp = passive_stiffness(J, kp)
    # the part of K_X the task's conditions see: all of it, or K_Xa alone
    Kp_cond = Kp if condition_on == "total" else np.zeros_like(Kp)
    cond = _conditioning(J)
    reachable = (
        np.isfinite(cond) & np.all(np.isfinite(H), axis=(1, 2, 3)) & np.all(np.isfinite(F), axis=1)
    )
    todo = reachable & (cond >= singular_threshold)

    A_eq = np.swapaxes(J, 1, 2)  # condition A: J⁺ᵀ T = F_e, (P, m, n)
    b_eq = F
    directions = None
    objective_row = H[:, :, 0, 0]  # k_11 = H_11·T + Kp_cond_11
    objective_const = Kp_cond[:, 0, 0]
    if task in ("isotropic", "isotropic-k", "max-isotropic"):
        A_iso, b_iso = _isotropy_rows(H, Kp_cond)
        A_eq = np.concatenate([A_eq, A_iso], axis=1)
        b_eq = np.concatenate([b_eq, b_iso], axis=1)
    if task == "isotropic-k":
        if k is None:
            raise RpmapError("task 'isotropic-k' needs the prescribed stiffness k (N/m)")
        A_eq = np.concatenate([A_eq, H[:, None, :, 0, 0]], axis=1)
        b_eq = np.concatenate([b_eq, (float(k) - Kp_cond[:, 0, 0])[:, None]], axis=1)
    if task == "assign":
        if K_target is None:
            raise RpmapError("task 'assign' needs the prescribed stiffness matrix K_target (m×m)")
        Kt = _as_stack("K_target", K_target, 3)
        Kt = np.broadcast_to(Kt, (P, m, m)) if Kt.shape == (1, m, m) else Kt
        if Kt.shape != (P, m, m):
            raise PoseError(
                f"K_target: expected shape ({m}, {m}) or ({P}, {m}, {m}), got {Kt.shape}"
            )
        if not np.allclose(Kt, np.swapaxes(Kt, 1, 2), rtol=1e-12, atol=0.0):
            raise RpmapError("K_target must be symmetric (K_X is, for diagonal K_Φ)")
        A_as, b_as = _assign_rows(H, Kp_cond, Kt)
        A_eq = np.concatenate([A_eq, A_as], axis=1)
        b_eq = np.concatenate([b_eq, b_as], axis=1)
    if task == "max-directional":
        if direction is None:
            raise RpmapError("task 'max-directional' needs a direction d (m components)")
        d = np.asarray(direction, dtype=np.float64)
        d = np.broadcast_to(d, (P, m)) if d.shape == (m,) else d
        if d.shape != (P, m):
            raise PoseError(f"direction: expected shape ({m},) or ({P}, {m}), got {d.shape}")
        directions = _unit_directions(d, m)
        # K_S = Cᵀ T + c0 (4.1.35): C_k = dᵀ H_k d, c0 = dᵀ K_Xp d (d of unit length)
        objective_row = np.einsum("pi,pkij,pj->pk", directions, H, directions)
        objective_const = np.einsum("pi,pij,pj->p", directions, Kp_cond, directions)

    if task.startswith("max-"):
        status, T = _maximise(objective_row, A_eq, b_eq, t_max, todo, fixed)
    else:
        status, T = _solve_equalities(A_eq, b_eq, t_max, todo, fixed)
    status[~reachable] = STATUS_UNREACHABLE
    Kp_out = np.where(reachable[:, None, None], Kp, np.nan)
    K_Xa = np.full((P, m, m), np.nan)
    ok = status == STATUS_SOLVED
    if np.any(ok):
        K_Xa[ok] = active_stiffness(H[ok], T[ok])
    objective = np.full(P, np.nan)
    objective[ok] = np.einsum("pk,pk->p", objective_row[ok], T[ok]) + objective_const[ok]
    return StiffnessTaskResult(
        task=task,
        condition_on=condition_on,
        status=status,
        T=T,
        K_Xa=K_Xa,
        K_Xp=Kp_out,
        objective=objective,
        direction=directions,
        n_equations=int(A_eq.shape[1]),
        criterion=CRITERIA[task],
    )


def sweep_max_directional(
    jacobian: ArrayLike,
    hessian: ArrayLike,
    F_e: ArrayLike,
    directions: ArrayLike,
    *,
    T_max: ArrayLike,
    k_phi: ArrayLike | None = None,
    gear_ratio: ArrayLike | None = None,
    singular_threshold: float = DEFAULT_SINGULAR_THRESHOLD,
    condition_on: str = "total",
    fixed_signs: ArrayLike | None = None,
) -> FloatArray:
    """Maximised K_S for each pose and each of D directions (one LP each), shape (P, D).

    The surface of thesis Fig. 5.1 read as "maximised stiffness over position × direction of
    maximisation"; NaN where a pose/direction is not solved. ``directions`` (D, m).
    """
    J = _as_stack("jacobian", jacobian, 3)
    H = _as_stack("hessian", hessian, 4)
    d_all = _unit_directions(directions, J.shape[2])
    out = np.full((J.shape[0], d_all.shape[0]), np.nan)
    for j, d in enumerate(d_all):
        res = solve_stiffness_task(
            "max-directional",
            J,
            H,
            F_e,
            k_phi=k_phi,
            T_max=T_max,
            direction=d,
            gear_ratio=gear_ratio,
            singular_threshold=singular_threshold,
            condition_on=condition_on,
            fixed_signs=fixed_signs,
        )
        out[:, j] = res.objective
    return out


def directional_profile(result: StiffnessTaskResult, directions: ArrayLike) -> FloatArray:
    """K_S of each pose's resulting K_X along each of D directions, (P, D) (4.1.33)."""
    return directional_stiffness(result.K_X, directions)


__all__ = [
    "BOUND_RTOL",
    "CRITERIA",
    "DEFAULT_SINGULAR_THRESHOLD",
    "EQUATION_RCOND",
    "STATUS_NAMES",
    "TASKS",
    "StiffnessTaskResult",
    "check_drive_count",
    "directional_profile",
    "isotropy_equation_count",
    "required_drives",
    "solve_stiffness_task",
    "sweep_max_directional",
]
