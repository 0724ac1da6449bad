"""Anti-backlash test as one feasibility LP per pose and canonical sign vector (HiGHS via scipy).

Problem (scaled by ``max(T_max_eff)`` so that every force is <= 1 and HiGHS's absolute tolerances
are relative to the largest allowed force; equality rows normalised to unit length):

    find T_as:  (J⁺ᵀ D(s)) T_as = 0,   T_min <= T_as <= T_max_eff.

linprog status 0 with the point verified by us (``base.verify_point``) -> good; status 2
(infeasible) -> not good (linprog returns no infeasibility certificate to check); anything else
(1 iteration limit, 4 numerical difficulties, or a point failing verification) -> retried once with
the other HiGHS method -> still not decided -> undecided.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from rpmap.errors import SolverError
from rpmap.feasibility.base import (
    MAX_FORCE_RATIO,
    VERIFY_RTOL,
    DriveBounds,
    FeasibilityResult,
    FloatArray,
    check_jacobians,
    normalised_equality_rows,
    verify_point,
)
from rpmap.signs import sign_matrix

#: HiGHS primal feasibility tolerance on the scaled problem (forces <= 1). Must be well below
#: T_min / T_max_eff (>= 1 / MAX_FORCE_RATIO = 1e-6 by default).
LP_FEASIBILITY_TOL = 1e-10

LP_METHODS = ("highs", "highs-ds", "highs-ipm")

GOOD, NOT_GOOD, UNDECIDED = 1, 0, -1


def solve_lp_feasibility(
    A: FloatArray, lo: FloatArray, hi: FloatArray, method: str, options: Mapping | None = None
) -> int:
    """One feasibility LP: GOOD, NOT_GOOD or UNDECIDED.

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
    n = A.shape[1]
    res = linprog(
        np.zeros(n),
        A_eq=A,
        b_eq=np.zeros(A.shape[0]),
        bounds=np.column_stack([lo, hi]),
        method=method,
        options=opts,
    )
    if res.status == 2:
        return NOT_GOOD
    if res.status != 0 or res.x is None:
        return UNDECIDED
    return GOOD if verify_point(A, res.x, lo, hi) else UNDECIDED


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
        J = check_jacobians(jacobians, bounds)
        P, n, _ = J.shape
        scale = float(np.max(bounds.T_max_eff))
        lo, hi = bounds.T_min / scale, bounds.T_max_eff / scale
        signs = sign_matrix(n)[: 2 ** (n - 1)].astype(np.float64)
        A_all = normalised_equality_rows(J)
        outcome = np.empty((P, signs.shape[0]), dtype=np.int8)
        n_solves = n_retries = 0
        for p in range(P):
            for k, s in enumerate(signs):
                A = A_all[p] * s
                result = solve_lp_feasibility(A, lo, hi, self.method, self.options)
                n_solves += 1
                if result == UNDECIDED:
                    n_retries += 1
                    n_solves += 1
                    result = solve_lp_feasibility(A, lo, hi, self.retry_method, self.retry_options)
                outcome[p, k] = result
        return FeasibilityResult.from_canonical(
            outcome == GOOD,
            outcome == UNDECIDED,
            engine=self.name,
            solver=self.method,
            n_solves=n_solves,
            n_retries=n_retries,
        )
