"""Anti-backlash test as one feasibility LP per pose and canonical sign vector (HiGHS via scipy).

Problem (scaled by ``max(T_max_eff)`` so that every force is <= 1 and HiGHS's absolute tolerances
are relative to the largest allowed force; equality rows normalised to unit length):

    find T_as:  (J⁺ᵀ D(s)) T_as = 0,   T_min <= T_as <= T_max_eff.

HiGHS solves it in the always-feasible *phase-1 form* (elastic equality rows):

    min  sum(p + q)   s.t.   A T + p - q = 0,   lo <= T <= hi,   p, q >= 0,

so that both outcomes come with something we verify ourselves, never on HiGHS's word (the
certificate is checked first: it is exact, a point only holds within ``VERIFY_RTOL``):

- the point T (as returned, or polished by ``base.polish_point``) satisfies the constraints
  (``base.verify_point``) -> good;
- the duals y of the equality rows (``res.eqlin.marginals``) are a Farkas certificate
  (``base.verify_infeasibility``: Aᵀy has one strict sign of its product with every T of the
  box) -> not good; at an optimum with a positive objective they are one;
- anything else (status 1 iteration limit, 4 numerical difficulties, neither proof) -> retried
  once with the other HiGHS method -> still not decided -> undecided.

Why the polish: HiGHS meets ``LP_FEASIBILITY_TOL`` in absolute terms on the scaled problem, but
``verify_point`` asks for an equality residual below ``VERIFY_RTOL * min(lo)``; with
T_min / T_max = 5e-8 (crosshead) that is 5e-12, and HiGHS's optimal points (residual ~7e-11, or
from the interior-point retry a lower bound missed by 1.4e-4 relative) failed it on every method:
correct "good" answers ended undecided (78 crosshead poses). ``polish_point`` projects the point
onto null(A) and scales it onto the lower bounds (the test is homogeneous), which verifies
exactly. (The earlier form, ``min 0`` subject to A T = 0, also took linprog's status 2
"infeasible" as "not good" without a certificate: linprog returns none for it.)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from rpmap.errors import SolverError
from rpmap.feasibility.base import (
    FARKAS_RTOL,
    MAX_FORCE_RATIO,
    VERIFY_RTOL,
    DriveBounds,
    FeasibilityResult,
    FloatArray,
    decide_each_sign,
    polish_point,
    verify_infeasibility,
    verify_point,
)

#: HiGHS primal feasibility tolerance on the scaled problem (forces <= 1). Must be well below
#: T_min / T_max_eff (>= 1 / MAX_FORCE_RATIO = 1e-6 by default).
LP_FEASIBILITY_TOL = 1e-10

LP_METHODS = ("highs", "highs-ds", "highs-ipm")

GOOD, NOT_GOOD, UNDECIDED = 1, 0, -1


def solve_lp_feasibility(
    A: FloatArray, lo: FloatArray, hi: FloatArray, method: str, options: Mapping | None = None
) -> int:
    """One feasibility LP (phase-1 form, see the module docstring): GOOD, NOT_GOOD or UNDECIDED.

    Parameters
    ----------
    A
        Shape (m, n): equality matrix (J⁺ᵀ D(s), rows scaled), A T = 0.
    lo, hi
        Shape (n,): scaled bounds.
    method
        scipy.optimize.linprog method: "highs", "highs-ds" or "highs-ipm".
    options
        Extra linprog options (e.g. ``{"maxiter": 1}``).
    """
    from scipy.optimize import linprog

    opts = {"primal_feasibility_tolerance": LP_FEASIBILITY_TOL, **(options or {})}
    m, n = A.shape
    elastic = np.eye(m)
    res = linprog(
        np.r_[np.zeros(n), np.ones(2 * m)],
        A_eq=np.hstack([A, elastic, -elastic]),
        b_eq=np.zeros(m),
        bounds=np.vstack([np.column_stack([lo, hi]), np.tile([0.0, np.inf], (2 * m, 1))]),
        method=method,
        options=opts,
    )
    if res.status != 0 or res.x is None:
        return UNDECIDED
    duals = getattr(getattr(res, "eqlin", None), "marginals", None)
    if verify_infeasibility(A, duals, lo, hi):  # first: exact, a point holds within VERIFY_RTOL
        return NOT_GOOD
    T = res.x[:n]
    if verify_point(A, T, lo, hi) or verify_point(A, polish_point(A, T, lo, hi), lo, hi):
        return GOOD
    return UNDECIDED


class LPEngine:
    """Feasibility LP per pose and canonical sign vector, with one retry by another method.

    Parameters
    ----------
    solver
        linprog method of the first attempt: "highs" (default), "highs-ds" or "highs-ipm".
    options
        linprog options of the first attempt (e.g. ``{"maxiter": 1}`` in tests).
    retry_method
        Method of the retry; default "highs-ipm", or "highs-ds" when the first is "highs-ipm".
    retry_options
        linprog options of the retry.
    """

    name = "lp"

    def __init__(
        self,
        solver: str | None = None,
        options: Mapping | None = None,
        retry_method: str | None = None,
        retry_options: Mapping | None = None,
    ) -> None:
        self.method = solver or "highs"
        if self.method not in LP_METHODS:
            raise SolverError(
                f"engine 'lp': unknown linprog method {self.method!r}; choose one of {LP_METHODS}"
            )
        default_retry = "highs-ds" if self.method == "highs-ipm" else "highs-ipm"
        self.retry_method = retry_method or default_retry
        if self.retry_method not in LP_METHODS:
            raise SolverError(f"engine 'lp': unknown retry method {self.retry_method!r}")
        self.options = dict(options or {})
        self.retry_options = dict(retry_options or {})

    @property
    def solver(self) -> str:
        """linprog method of the first attempt."""
        return self.method

    @property
    def tolerances(self) -> dict[str, float]:
        """The named tolerances this engine decides with (for result-file metadata)."""
        return {
            "MAX_FORCE_RATIO": MAX_FORCE_RATIO,
            "LP_FEASIBILITY_TOL": LP_FEASIBILITY_TOL,
            "VERIFY_RTOL": VERIFY_RTOL,
            "FARKAS_RTOL": FARKAS_RTOL,
        }

    def test(self, jacobians: FloatArray, bounds: DriveBounds) -> FeasibilityResult:
        """Decide every sign vector at every pose; see :class:`FeasibilityResult`.

        Parameters
        ----------
        jacobians
            Shape (P, n, m): J⁺ = dΦ/dX at each pose, finite.
        bounds
            Drive bounds T_min, T_max (n,).
        """
        attempts = [
            lambda A, lo, hi: (solve_lp_feasibility(A, lo, hi, self.method, self.options), False),
            lambda A, lo, hi: (
                solve_lp_feasibility(A, lo, hi, self.retry_method, self.retry_options),
                False,
            ),
        ]
        outcome, n_solves, n_retries, _ = decide_each_sign(jacobians, bounds, attempts)
        return FeasibilityResult.from_canonical(
            outcome == GOOD,
            outcome == UNDECIDED,
            engine=self.name,
            solver=self.method,
            n_solves=n_solves,
            n_retries=n_retries,
        )
