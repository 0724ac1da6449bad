"""Drive-force distribution along a cycle: the QP (4.2.9) with a fixed sign vector, per point.

At each point p of a discretised cycle the thesis solves (4.2.9)::

    min  T_aᵀ T_a   s.t.   J⁺ᵀ T_a = F_X,   T_min ≤ D(s) T_a ≤ T_max,

with one sign vector ``s`` for the whole cycle. We solve it in the variable ``T_as = D(s) T_a``
(positive by construction, (4.2.15)): ``min T_asᵀT_as`` s.t. ``J⁺ᵀ D(s) T_as = F_X``,
``T_min ≤ T_as ≤ T_max`` — the same problem, with plain box bounds (4.2.22–4.2.23).

Outcome per point (a third outcome, never folded into "no"):

- ``SOLVED``: a solution was found *and verified by us*: relative equilibrium residual
  ``≤ EQUILIBRIUM_TOL`` and every ``D(s) T_a`` within ``[T_min, T_max]`` up to ``BOUND_TOL``;
- ``INFEASIBLE``: the LP feasibility problem (same constraints, HiGHS through
  :func:`scipy.optimize.linprog`) reports *infeasible* — the QP solvers are never trusted for "no";
- ``UNDECIDED``: the LP says feasible (or stops early) but no QP solver produced a verified
  solution (iteration limit, numerical trouble). Every installed fallback solver is tried first.

Fast path (issue 5): for small redundancy r = n − m the QP is first solved exactly at every point
at once by enumerating its active sets (:func:`rpmap.forces.vertex.solve_qp_enumeration`: the
feasible KKT point, verified like any solver's answer; solver name "enumeration"); the QP solvers
below then handle only the points it did not solve, so the statuses are unchanged and the forces
agree with the solvers' to their tolerance (the enumeration is the exact minimiser).

After a QP solve the solution is *polished*: drives at a bound (within ``ACTIVE_TOL``) are fixed
there and the free drives get the exact minimum-norm solution of the remaining equality
(``numpy.linalg.lstsq``), which brings the equilibrium residual to rounding level; the polished
vector is kept only if it still satisfies the bounds.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linprog

from rpmap._typing import FloatArray
from rpmap.errors import PoseError, SolverError
from rpmap.forces.vertex import solve_qp_enumeration

STATUS_SOLVED = 0
STATUS_INFEASIBLE = 1
STATUS_UNDECIDED = 2
STATUS_NAMES: dict[int, str] = {
    STATUS_SOLVED: "solved",
    STATUS_INFEASIBLE: "infeasible",
    STATUS_UNDECIDED: "undecided",
}

#: Verified equilibrium: ``‖J⁺ᵀT − F_X‖∞ ≤ EQUILIBRIUM_TOL · scale`` with
#: ``scale = max(‖F_X‖∞, max_k Σ_i |J⁺_ik T_i|, 1e-300)`` (relative to the forces in play).
EQUILIBRIUM_TOL = 1e-9
#: Verified bounds: ``T_min − BOUND_TOL·(1+T_min) ≤ D(s)T ≤ T_max + BOUND_TOL·(1+T_max)``.
BOUND_TOL = 1e-9
#: A drive counts as "at its bound" for polishing when within ``ACTIVE_TOL · (1 + |bound|)``.
ACTIVE_TOL = 1e-6
#: ``J⁺ᵀJ⁺`` with a larger condition number counts as singular in :func:`minimum_norm_forces`.
SINGULAR_GRAM_COND = 1e14
#: Default QP solver and the order in which the installed others are tried after an undecided solve.
DEFAULT_SOLVER = "piqp"
FALLBACK_SOLVERS: tuple[str, ...] = ("piqp", "clarabel", "daqp", "highs", "osqp")
#: Solver name recorded for points solved by the vectorised active-set enumeration.
ENUMERATION_SOLVER = "enumeration"


@dataclass(frozen=True)
class DistributionResult:
    """Drive forces along a cycle for one sign vector.

    Attributes
    ----------
    T
        Shape (P, n): drive forces T_a (N or N·m), NaN where not ``SOLVED``.
    status
        Shape (P,) int8: ``STATUS_SOLVED`` / ``STATUS_INFEASIBLE`` / ``STATUS_UNDECIDED``
        (names in :data:`STATUS_NAMES`).
    residual
        Shape (P,): relative equilibrium residual of ``T`` (NaN where not solved).
    solver
        Shape (P,) object: name of the QP solver that produced the verified solution ("" if none).
    sign
        Shape (n,) int8: the sign vector s used.
    """

    T: FloatArray
    status: npt.NDArray[np.int8]
    residual: FloatArray
    solver: npt.NDArray[np.object_]
    sign: npt.NDArray[np.int8]

    @property
    def all_solved(self) -> bool:
        """True when every point was solved and verified."""
        return bool(np.all(self.status == STATUS_SOLVED))

    def status_names(self) -> list[str]:
        """Status of every point as a word."""
        return [STATUS_NAMES[int(k)] for k in self.status]


def _as_inputs(jacobians: npt.ArrayLike, F_X: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    J = np.asarray(jacobians, dtype=float)
    F = np.asarray(F_X, dtype=float)
    if J.ndim == 2:
        J = J[None]
    if F.ndim == 1:
        F = np.broadcast_to(F, (J.shape[0], F.shape[0]))
    if J.ndim != 3 or F.ndim != 2 or F.shape != (J.shape[0], J.shape[2]):
        raise PoseError(f"jacobians must be (P, n, m) and F_X (P, m); got {J.shape} and {F.shape}")
    return J, F


def _as_bounds(T_min: npt.ArrayLike, T_max: npt.ArrayLike, n: int) -> tuple[FloatArray, FloatArray]:
    lo = np.broadcast_to(np.asarray(T_min, dtype=float), (n,)).copy()
    hi = np.broadcast_to(np.asarray(T_max, dtype=float), (n,)).copy()
    if np.any(~np.isfinite(lo)) or np.any(lo <= 0):
        raise PoseError(f"T_min must be finite and > 0 for every drive, got {lo}")
    if np.any(np.isnan(hi)):
        raise PoseError(f"T_max must be a number for every drive (inf for no bound), got {hi}")
    if np.any(hi < lo):
        raise PoseError(f"T_max must be ≥ T_min for every drive, got T_max={hi}, T_min={lo}")
    return lo, hi


def _as_sign(sign: npt.ArrayLike, n: int) -> npt.NDArray[np.int8]:
    s = np.asarray(sign)
    if s.shape != (n,) or not np.all(np.abs(s) == 1):
        raise PoseError(f"sign vector must have {n} entries ±1, got {s}")
    return s.astype(np.int8)


def equilibrium_residual(J: FloatArray, T: FloatArray, F: FloatArray) -> float:
    """Relative equilibrium residual ``‖J⁺ᵀT − F‖∞ / scale`` (see :data:`EQUILIBRIUM_TOL`).

    Parameters
    ----------
    J
        Shape (n, m): J⁺ at the point.
    T
        Shape (n,): drive forces.
    F
        Shape (m,): load F_X.
    """
    scale = max(
        float(np.max(np.abs(F), initial=0.0)), float(np.max(np.abs(J.T) @ np.abs(T))), 1e-300
    )
    return float(np.max(np.abs(J.T @ T - F), initial=0.0)) / scale


def _bounds_ok(T_as: FloatArray, lo: FloatArray, hi: FloatArray) -> bool:
    finite = np.isfinite(hi)
    hi_f = np.where(finite, hi, 0.0)
    upper = np.where(finite, hi_f + BOUND_TOL * (1 + np.abs(hi_f)), np.inf)
    return bool(np.all(T_as >= lo - BOUND_TOL * (1 + lo)) and np.all(T_as <= upper))


def _polish(
    A: FloatArray, F: FloatArray, T_as: FloatArray, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """Fix drives at their active bound, exact minimum-norm solve for the free ones."""
    at_lo = T_as <= lo + ACTIVE_TOL * (1 + lo)
    finite = np.isfinite(hi)
    hi_f = np.where(finite, hi, 0.0)
    at_hi = finite & (T_as >= hi_f - ACTIVE_TOL * (1 + np.abs(hi_f))) & ~at_lo
    free = ~(at_lo | at_hi)
    x = T_as.copy()
    x[at_lo] = lo[at_lo]
    x[at_hi] = hi[at_hi]
    if np.any(free):
        rhs = F - A[:, ~free] @ x[~free]
        x[free] = np.linalg.lstsq(A[:, free], rhs, rcond=None)[0]
    return x


def lp_feasible(A: FloatArray, F: FloatArray, lo: FloatArray, hi: FloatArray) -> bool | None:
    """Is ``{T_as : A T_as = F, lo ≤ T_as ≤ hi}`` non-empty? HiGHS LP; None when undecided.

    Parameters
    ----------
    A
        Shape (m, n): ``J⁺ᵀ D(s)``.
    F
        Shape (m,).
    lo, hi
        Shape (n,): bounds on T_as (hi may be inf).
    """
    n = A.shape[1]
    res = linprog(
        np.zeros(n),
        A_eq=A,
        b_eq=F,
        bounds=[
            (float(a), float(b) if np.isfinite(b) else None) for a, b in zip(lo, hi, strict=True)
        ],
        method="highs",
    )
    if res.status == 0:
        return True
    if res.status == 2:
        return False
    return None


def _installed_solvers(first: str) -> list[str]:
    import qpsolvers  # deferred: solver probing happens at qpsolvers import

    available = set(qpsolvers.available_solvers)
    if first not in available:
        raise SolverError(
            f"QP solver {first!r} is not installed (installed: {sorted(available)}); "
            f"`pip install {first}` or choose another with solver=…"
        )
    order = [first] + [s for s in FALLBACK_SOLVERS if s in available and s != first]
    return order


def _solve_qp(
    A: FloatArray, F: FloatArray, lo: FloatArray, hi: FloatArray, solver: str
) -> FloatArray | None:
    from qpsolvers import Problem, solve_problem
    from scipy import sparse

    n = A.shape[1]
    P = np.eye(n)
    Aeq = A
    if solver in ("osqp", "clarabel", "highs", "scs"):
        P = sparse.csc_matrix(P)
        Aeq = sparse.csc_matrix(A)
    problem = Problem(P, np.zeros(n), None, None, Aeq, F, lo, hi)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sol = solve_problem(problem, solver=solver)
        except Exception:  # noqa: BLE001 - any solver crash is an undecided solve
            return None
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return None
    return np.asarray(sol.x, dtype=float)


def solve_point(
    J: FloatArray,
    F: FloatArray,
    sign: npt.NDArray[np.int8],
    lo: FloatArray,
    hi: FloatArray,
    solvers: list[str],
) -> tuple[int, FloatArray, float, str]:
    """QP (4.2.9) at one point. Returns (status, T (n,), residual, solver name)."""
    n = J.shape[0]
    A = J.T * sign[None, :]  # J⁺ᵀ D(s), shape (m, n)
    nan = np.full(n, np.nan)
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(F))):
        return STATUS_UNDECIDED, nan, np.nan, ""
    for name in solvers:
        x = _solve_qp(A, F, lo, hi, name)
        if x is None:
            continue
        for cand in (_polish(A, F, x, lo, hi), x):
            T = sign * cand
            r = equilibrium_residual(J, T, F)
            if r <= EQUILIBRIUM_TOL and _bounds_ok(cand, lo, hi):
                return STATUS_SOLVED, T, r, name
    feasible = lp_feasible(A, F, lo, hi)
    if feasible is False:
        return STATUS_INFEASIBLE, nan, np.nan, ""
    return STATUS_UNDECIDED, nan, np.nan, ""


def distribute_forces(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    sign: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    solver: str = DEFAULT_SOLVER,
    fast: bool = True,
) -> DistributionResult:
    """Solve the QP (4.2.9) at every point of a cycle for one sign vector.

    Parameters
    ----------
    jacobians
        Shape (P, n, m): J⁺ = dΦ/dX at each point (row k is drive k).
    F_X
        Shape (P, m) or (m,): resulting load F_X = F_e + F_D (N, N·m for angles).
    sign
        Shape (n,): sign vector s, entries ±1.
    T_min
        Shape (n,) or scalar: reserve T_min > 0 (N or N·m), ``D(s)T ≥ T_min``.
    T_max
        Shape (n,) or scalar: ``D(s)T ≤ T_max``; ``inf`` allowed (no upper bound).
    solver
        qpsolvers name tried first; the other installed solvers follow after an undecided solve.
    fast
        First solve every point exactly by enumerating active sets
        (:func:`rpmap.forces.vertex.solve_qp_enumeration`, vectorised, for small n − m; solver
        name :data:`ENUMERATION_SOLVER`); the QP solvers then handle only the points it left.

    Returns
    -------
    DistributionResult
    """
    return distribute_forces_many(
        jacobians, F_X, np.asarray(sign)[None], T_min, T_max, solver, fast
    )[0]


def distribute_forces_many(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    signs: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    solver: str = DEFAULT_SOLVER,
    fast: bool = True,
) -> list[DistributionResult]:
    """:func:`distribute_forces` for several sign vectors (K, n) at once (shared algebra).

    Returns
    -------
    list of DistributionResult
        One per sign vector, in the given order.
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, _ = J.shape
    lo, hi = _as_bounds(T_min, T_max, n)
    S = [_as_sign(s, n) for s in np.asarray(signs).reshape(-1, n)]
    solvers = _installed_solvers(solver)
    K = len(S)
    if fast and K:
        T_fast, done_all = solve_qp_enumeration(J, F, np.array(S), lo, hi, BOUND_TOL)
    else:
        T_fast, done_all = np.full((K, P, n), np.nan), np.zeros((K, P), dtype=bool)
    out = []
    for k, s in enumerate(S):
        done = done_all[k]
        T = np.where(done[:, None], T_fast[k], np.nan)
        status = np.full(P, STATUS_SOLVED, dtype=np.int8)
        residual = np.full(P, np.nan)
        names = np.full(P, "", dtype=object)
        if np.any(done):
            residual[done] = equilibrium_residuals(J[done], T[done], F[done])
            names[done] = ENUMERATION_SOLVER
        for p in np.flatnonzero(~done):
            status[p], T[p], residual[p], names[p] = solve_point(J[p], F[p], s, lo, hi, solvers)
        out.append(DistributionResult(T=T, status=status, residual=residual, solver=names, sign=s))
    return out


def equilibrium_residuals(J: FloatArray, T: FloatArray, F: FloatArray) -> FloatArray:
    """:func:`equilibrium_residual` at every point: J (P, n, m), T (P, n), F (P, m) → (P,)."""
    load = np.einsum("pkm,pk->pm", np.abs(J), np.abs(T))
    scale = np.maximum(np.maximum(np.max(np.abs(F), axis=1), np.max(load, axis=1)), 1e-300)
    err = np.max(np.abs(np.einsum("pkm,pk->pm", J, T) - F), axis=1)
    return err / scale


def minimum_norm_forces(jacobians: npt.ArrayLike, F_X: npt.ArrayLike) -> FloatArray:
    """Minimum-norm drive forces (4.2.12): ``T = J⁺ (J⁺ᵀJ⁺)⁻¹ F_X``, vectorised.

    Parameters
    ----------
    jacobians
        Shape (P, n, m): J⁺ at each point.
    F_X
        Shape (P, m) or (m,): load (N, N·m).

    Returns
    -------
    numpy.ndarray
        Shape (P, n): the T_a of least Euclidean norm with ``J⁺ᵀ T_a = F_X``; NaN rows where
        ``J⁺ᵀJ⁺`` is singular (rank of J⁺ < m) or the input is not finite.
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, m = J.shape
    T = np.full((P, n), np.nan)
    finite = np.all(np.isfinite(J), axis=(1, 2)) & np.all(np.isfinite(F), axis=1)
    if not np.any(finite):
        return T
    Jf = J[finite]
    G = np.einsum("pki,pkj->pij", Jf, Jf)
    cond = np.linalg.cond(G)
    ok = np.isfinite(cond) & (cond < SINGULAR_GRAM_COND)
    idx = np.flatnonzero(finite)[ok]
    if idx.size:
        y = np.linalg.solve(G[ok], F[idx][..., None])[..., 0]
        T[idx] = np.einsum("pkj,pj->pk", Jf[ok], y)
    return T
