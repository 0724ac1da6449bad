"""Anti-backlash test as one feasibility LP per pose and canonical sign vector (HiGHS).

Problem, in the variables x = T_as / T_min (:func:`scale_to_lower_bounds`: every lower bound is 1,
so HiGHS's absolute tolerances are small against it; the rows of J⁺ᵀ D(s) D(T_min) normalised to
unit length; the test is homogeneous, only the ratio T_max / T_min matters):

    find x:  (J⁺ᵀ D(s) D(T_min)) x = 0,   1 <= x <= T_max_eff / T_min.

HiGHS solves it in the always-feasible *phase-1 form* (elastic equality rows):

    min  sum(p + q)   s.t.   A T + p - q = 0,   lo <= T <= hi,   p, q >= 0,

so that both outcomes come with something we verify ourselves, never on HiGHS's word (the
certificate is checked first: it is exact, a point only holds within ``VERIFY_RTOL``):

- the point T (as returned, or polished by ``base.polish_point``) satisfies the constraints
  (``base.verify_point``) -> good;
- the duals y of the equality rows (``res.eqlin.marginals``) are a Farkas certificate
  (:func:`certify_infeasibility`: Aᵀy has one strict sign of its product with every T of the
  box, checked in floats with a rounding allowance, else in exact rational arithmetic) -> not
  good; at an optimum with a positive objective they are one;
- anything else (status 1 iteration limit, 4 numerical difficulties, neither proof) -> retried
  once with the other HiGHS method -> still not decided -> undecided.

How it is solved: first through highspy directly, the sign vectors of one pose together as
block-diagonal LPs (:class:`BlockLP`, ``LP_BLOCK_COLUMNS`` columns each: HiGHS's fixed cost per
``run``, ~60 µs, is shared by 10-70 tests), every point and certificate verified afterwards in one
numpy batch (``base.classify_solutions``). A block holds tests of one pose only and its model is
passed anew, so an answer does not depend on the other poses of the call (nor on the number of
workers). A test left open is solved alone by ``scipy.optimize.linprog`` with the same method,
then with the retry method (the per-test path of earlier versions); still open -> undecided.

Why the polish: HiGHS meets ``LP_FEASIBILITY_TOL`` in absolute terms on the scaled problem, but
``verify_point`` asks for an equality residual below ``VERIFY_RTOL * min(lo)``; in the earlier
scaling by max(T_max) with T_min / T_max = 5e-8 (crosshead) that was 5e-12, and HiGHS's optimal points (residual ~7e-11, or
from the interior-point retry a lower bound missed by 1.4e-4 relative) failed it on every method:
correct "good" answers ended undecided (78 crosshead poses). ``polish_point`` projects the point
onto null(A) and scales it onto the lower bounds (the test is homogeneous), which verifies
exactly. (The earlier form, ``min 0`` subject to A T = 0, also took linprog's status 2
"infeasible" as "not good" without a certificate: linprog returns none for it.)
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from fractions import Fraction

import numpy as np

from rpmap._typing import JsonValue
from rpmap.errors import SolverError
from rpmap.feasibility.base import (
    FARKAS_RTOL,
    GOOD,
    MAX_FORCE_RATIO,
    NOT_GOOD,
    UNDECIDED,
    VERIFY_RTOL,
    BoolArray,
    DriveBounds,
    FeasibilityResult,
    FloatArray,
    OneSolvePerSign,
    ScaledTests,
    canonical_tests,
    classify_solutions,
    polish_point,
    retry_each_undecided,
    verify_infeasibility,
    verify_point,
)

#: HiGHS primal feasibility tolerance on the scaled problem (lower bounds 1, see
#: :func:`scale_to_lower_bounds`): well below the lower bounds at any force ratio.
LP_FEASIBILITY_TOL = 1e-10

LP_METHODS = ("highs", "highs-ds", "highs-ipm")
#: Seconds per LP (one pose, one canonical sign vector) on the reference machine
#: (benchmarks/RESULTS.md), rounded up: estimates, not promises.
SECONDS_PER_LP = 1.5e-4

__all__ = ["GOOD", "NOT_GOOD", "UNDECIDED", "LPEngine", "BlockLP", "solve_lp_feasibility"]

#: Columns (drives and elastic variables) of one block LP of :func:`solve_lp_block`: a pose's sign
#: vectors are solved together, ``max(1, LP_BLOCK_COLUMNS // (n + 2m))`` per LP. Measured (HiGHS
#: 1.13, dual simplex): one LP per test costs ~60 µs of fixed overhead per ``run``; blocks of
#: ~500 columns cost 13-20 µs per test on the 3-4-drive robots and ~50 µs on the octapod, bigger
#: blocks cost more (the simplex iterations grow faster than the blocks).
LP_BLOCK_COLUMNS = 512

#: Tests verified in one batch (bounds the (tests, m, n) arrays).
VERIFY_BLOCK_TESTS = 4096

#: HiGHS options of the block LPs (besides the tolerance): no presolve (nothing to remove), no
#: scaling (rows are unit already, bounds <= 1; measured 20 % faster), silent.
LP_BLOCK_OPTIONS: dict[str, bool | float | str] = {"presolve": "off", "simplex_scale_strategy": 0, "output_flag": False}

#: linprog option names and the HiGHS options they are (for ``LPEngine(options=...)``).
LINPROG_TO_HIGHS = {
    "maxiter": "simplex_iteration_limit",
    "time_limit": "time_limit",
    "disp": "output_flag",
    "primal_feasibility_tolerance": "primal_feasibility_tolerance",
    "dual_feasibility_tolerance": "dual_feasibility_tolerance",
    "ipm_optimality_tolerance": "ipm_optimality_tolerance",
}

#: linprog method -> HiGHS ``solver`` option.
HIGHS_SOLVER_OF_METHOD = {"highs": "choose", "highs-ds": "simplex", "highs-ipm": "ipm"}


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
    if certify_infeasibility(A, duals, lo, hi):  # first: exact, a point holds within VERIFY_RTOL
        return NOT_GOOD
    T = res.x[:n]
    if verify_point(A, T, lo, hi) or verify_point(A, polish_point(A, T, lo, hi), lo, hi):
        return GOOD
    return UNDECIDED


def scale_to_lower_bounds(tests: ScaledTests) -> ScaledTests:
    """The same tests in the variables x = T / T_min: bounds 1 <= x <= T_max_eff / T_min.

    The rows of ``A D(T_min)`` are scaled to unit length again. HiGHS's absolute tolerances
    (:data:`LP_FEASIBILITY_TOL`) are then small against the lower bound, the one that decides
    (the test is homogeneous: only the force ratio T_max / T_min matters, not the scale). In the
    scaling by ``max(T_max_eff)`` a lower bound of T_min / T_max = 1e-15 (T_min 1e-9, T_max 1e6)
    lies below the tolerances, and a quarter of planar_4rr's tests ended undecided.

    Parameters
    ----------
    tests
        Shape (P, m, n) rows with bounds ``lo``, ``hi`` (n,), any common scale.
    """
    return ScaledTests(
        _unit_rows(tests.A * tests.lo), tests.signs, np.ones_like(tests.lo), tests.hi / tests.lo
    )


def _unit_rows(A: FloatArray) -> FloatArray:
    """A (..., m, n) with every row scaled to unit length (zero rows kept)."""
    norms = np.linalg.norm(A, axis=-1, keepdims=True)
    return A / np.where(norms > 0, norms, 1.0)


def decide_by_lp(A: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[int, bool]:
    """One test by this engine's HiGHS LP: the last attempt of the qp engine's retry chain.

    Scaled to lower bounds 1 as in :func:`scale_to_lower_bounds`, solved by dual simplex, then
    by interior point; every answer verified (a point, or a certificate checked exactly).

    Parameters
    ----------
    A
        Shape (m, n): J⁺ᵀ D(s) with unit rows.
    lo, hi
        Shape (n,): bounds in any common scale, 0 < lo <= hi.

    Returns
    -------
    outcome, unconfirmed
        GOOD, NOT_GOOD or UNDECIDED, and False (no unverified claim is ever counted here): the
        ``base.Attempt`` signature.
    """
    A_x, hi_x = _unit_rows(A * lo), hi / lo
    for method in ("highs-ds", "highs-ipm"):
        outcome = solve_lp_feasibility(A_x, np.ones_like(lo), hi_x, method)
        if outcome != UNDECIDED:
            return outcome, False
    return UNDECIDED, False


def certify_infeasibility(
    A: FloatArray, y: FloatArray | None, lo: FloatArray, hi: FloatArray
) -> bool | BoolArray:
    """``base.verify_infeasibility``, and where it fails, the same Farkas test in exact arithmetic.

    With a wide box (T_max / T_min = 1e15) a simplex certificate has c = Aᵀy exactly 0 at its
    basic columns; the float check must take such an entry at its worst rounding, which costs
    ``FARKAS_RTOL (|A|ᵀ|y|)_i hi_i`` and exceeds the proof. In rational arithmetic (the floats of
    A, y, lo, hi taken exactly) ``sum_i min(c_i lo_i, c_i hi_i) > 0`` for c or -c is a proof
    with no rounding at all. Same arguments and shapes as ``verify_infeasibility``.
    """
    proved = verify_infeasibility(A, y, lo, hi)
    if y is None or np.ndim(A) == 2:
        return bool(proved) or _certifies_exactly(A, y, lo, hi)
    proved = np.broadcast_to(np.asarray(proved, dtype=bool), (np.shape(A)[0],)).copy()
    for k in np.flatnonzero(~proved):
        proved[k] = _certifies_exactly(A[k], y[k], lo, hi)
    return proved


def _certifies_exactly(A: FloatArray, y: FloatArray | None, lo: FloatArray, hi: FloatArray) -> bool:
    """The Farkas test of one certificate y (m,) for A (m, n) in rational arithmetic."""
    if y is None or np.shape(y) != (A.shape[0],) or not np.all(np.isfinite(y)):
        return False
    y_exact = [Fraction(float(v)) for v in y]
    c = [
        sum((Fraction(float(a)) * v for a, v in zip(column, y_exact)), Fraction(0))
        for column in A.T
    ]
    bounds = [(Fraction(float(low)), Fraction(float(high))) for low, high in zip(lo, hi)]
    for sign in (1, -1):
        bottom = sum(
            (min(sign * ci * low, sign * ci * high) for ci, (low, high) in zip(c, bounds)),
            Fraction(0),
        )
        if bottom > 0:
            return True
    return False


@contextmanager
def _stdout_silenced() -> Iterator[None]:
    """File descriptor 1 to /dev/null for the block: HiGHS (1.16) prints its banner from the
    constructor, before ``output_flag`` can be set, into the user's output (``rpmap areas …
    > summary.txt``)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no usable fd 1 (closed, or a stream without one)
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class BlockLP:
    """The phase-1 LPs of up to K tests of one pose as one block-diagonal LP, on one HiGHS.

    Block i is the LP of the module docstring for A D(s_i) (with its own p, q columns): the
    objective is the sum of the blocks' objectives, with no shared variable or row, so an optimum
    of the whole is an optimum of every block, and block i's row duals are its Farkas certificate
    when its part of the objective is positive. Nothing is trusted here: the caller verifies every
    point and certificate. The model is passed anew (``clearSolver`` first) for every block, so a
    block's result depends on its pose and sign vectors only, not on what was solved before.

    Parameters
    ----------
    method
        linprog method name ("highs", "highs-ds", "highs-ipm"): HiGHS's ``solver`` option.
    options
        linprog-style options (see ``LINPROG_TO_HIGHS``; other names are HiGHS options).
    n, m
        Drives and equality rows.
    lo, hi
        Shape (n,): scaled bounds.
    """

    def __init__(
        self, method: str, options: Mapping, n: int, m: int, lo: FloatArray, hi: FloatArray
    ) -> None:
        import highspy

        with _stdout_silenced():
            self.highs = highspy.Highs()
        settings: dict[str, bool | float | str] = {
            **LP_BLOCK_OPTIONS,
            "primal_feasibility_tolerance": LP_FEASIBILITY_TOL,
            "solver": HIGHS_SOLVER_OF_METHOD[method],
        }
        for key, value in options.items():
            if key == "presolve":
                value = "on" if value else "off"
            elif key == "maxiter":
                settings["ipm_iteration_limit"] = int(value)
            elif key == "disp":
                value = bool(value)
            settings[LINPROG_TO_HIGHS.get(key, key)] = value
        for key, value in settings.items():
            self.highs.setOptionValue(key, value)
        self.highs.HandleKeyboardInterrupt = False
        self.n, self.m, self.lo, self.hi = n, m, lo, hi
        self._layouts: dict[int, tuple] = {}

    def _layout(self, K: int) -> tuple:
        """Index arrays, costs and bounds of a K-block LP (the same for every pose)."""
        if K not in self._layouts:
            import highspy

            n, m = self.n, self.m
            rows = np.concatenate([np.tile(np.arange(m), n), np.arange(m), np.arange(m)])
            rows = (rows[None, :] + m * np.arange(K)[:, None]).reshape(-1).astype(np.int32)
            per_column = np.r_[np.full(n, m), np.ones(2 * m, dtype=np.int64)]
            starts = np.r_[0, np.cumsum(np.tile(per_column, K))].astype(np.int32)
            cost = np.tile(np.r_[np.zeros(n), np.ones(2 * m)], K)
            lower = np.tile(np.r_[self.lo, np.zeros(2 * m)], K)
            upper = np.tile(np.r_[self.hi, np.full(2 * m, highspy.kHighsInf)], K)
            elastic = np.tile(np.r_[np.ones(m), -np.ones(m)], (K, 1))
            self._layouts[K] = (rows, starts, cost, lower, upper, elastic, np.zeros(K * m))
        return self._layouts[K]

    def solve(self, A: FloatArray, signs: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Points (K, n) and row duals (K, m) of the tests A D(signs[i]); NaN where HiGHS gave
        no valid solution.

        Parameters
        ----------
        A
            Shape (m, n): J⁺ᵀ with unit rows.
        signs
            Shape (K, n): the sign vectors of the blocks.
        """
        import highspy

        K, n = signs.shape
        m = self.m
        rows, starts, cost, lower, upper, elastic, zeros = self._layout(K)
        drive = (A.T[None, :, :] * signs[:, :, None]).reshape(K, n * m)  # columns of A D(s)
        lp = highspy.HighsLp()
        lp.num_col_ = K * (n + 2 * m)
        lp.num_row_ = K * m
        lp.col_cost_ = cost
        lp.col_lower_ = lower
        lp.col_upper_ = upper
        lp.row_lower_ = zeros
        lp.row_upper_ = zeros
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = starts
        lp.a_matrix_.index_ = rows
        lp.a_matrix_.value_ = np.concatenate([drive, elastic], axis=1).reshape(-1)
        T = np.full((K, n), np.nan)
        y = np.full((K, m), np.nan)
        self.highs.clearSolver()
        if self.highs.passModel(lp) == highspy.HighsStatus.kError:
            return T, y
        self.highs.run()
        solution = self.highs.getSolution()
        if solution.value_valid:
            T = np.asarray(solution.col_value).reshape(K, n + 2 * m)[:, :n]
        if solution.dual_valid:
            y = np.asarray(solution.row_dual).reshape(K, m)
        return T, y


class LPEngine(OneSolvePerSign):
    """Feasibility LP per pose and canonical sign vector, with one retry by another method.

    Parameters
    ----------
    solver
        Method of the first attempt (linprog's names): "highs" (default: HiGHS chooses, dual
        simplex here), "highs-ds" or "highs-ipm".
    options
        Options of the first attempt, linprog names (e.g. ``{"maxiter": 1}`` in tests; mapped to
        HiGHS's by ``LINPROG_TO_HIGHS`` for the block LPs, other names passed to HiGHS as is).
    retry_method
        Method of the retry; default "highs-ipm", or "highs-ds" when the first is "highs-ipm".
    retry_options
        linprog options of the retry.
    """

    seconds_per_solve = SECONDS_PER_LP

    name = "lp"
    max_force_ratio = MAX_FORCE_RATIO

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
        self._block_lps: dict = {}  # HiGHS instances by (n, m, bounds): not pickled

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_block_lps"] = {}
        return state

    @property
    def solver(self) -> str:
        """linprog method of the first attempt."""
        return self.method

    def settings(self) -> dict[str, JsonValue]:
        """The named tolerances, the retry method and the linprog options this engine decides
        with (map provenance)."""
        out: dict[str, JsonValue] = {
            "MAX_FORCE_RATIO": MAX_FORCE_RATIO,
            "LP_FEASIBILITY_TOL": LP_FEASIBILITY_TOL,
            "VERIFY_RTOL": VERIFY_RTOL,
            "FARKAS_RTOL": FARKAS_RTOL,
            "retry_method": self.retry_method,
        }
        for key, options in (("options", self.options), ("retry_options", self.retry_options)):
            if options:
                out[key] = {str(k): v for k, v in sorted(options.items())}
        return out

    def test(
        self, jacobians: FloatArray, bounds: DriveBounds, admissible: BoolArray | None = None
    ) -> FeasibilityResult:
        """Decide every sign vector at every pose; see :class:`FeasibilityResult`.

        Parameters
        ----------
        jacobians
            Shape (P, n, m): J⁺ = dΦ/dX at each pose, finite.
        bounds
            Drive bounds T_min, T_max (n,).
        admissible
            Shape (2**n,) bool, or None for all: the sign vectors wanted. A block LP none of
            whose tests is wanted (:func:`rpmap.signs.admissible_canonical`) is not solved, and
            the tests not wanted are reported not good and never retried. The blocks solved are
            the same LPs as without it (a block's HiGHS solution may depend on the other tests
            in it, so they are not repacked), hence the same answers, bit for bit; the saving is
            the blocks skipped, ``LP_BLOCK_COLUMNS // (n + 2m)`` canonical sign vectors each
            (for 8 cables on 6 DOF, 1 block LP of 6 when only the all-pull vector is wanted).
        """
        tests = scale_to_lower_bounds(ScaledTests.build(jacobians, bounds))
        P, S = tests.shape
        n, m = tests.signs.shape[1], tests.A.shape[1]
        needed = canonical_tests(admissible, n)
        per_lp = max(1, LP_BLOCK_COLUMNS // (n + 2 * m))
        key = (n, m, tests.lo.tobytes(), tests.hi.tobytes())
        lp = self._block_lps.get(key)
        if lp is None:
            self._block_lps.clear()
            lp = self._block_lps[key] = BlockLP(self.method, self.options, n, m, tests.lo, tests.hi)
        T = np.full((P, S, n), np.nan)
        y = np.full((P, S, m), np.nan)
        n_first = 0
        blocks = [(a, min(S, a + per_lp)) for a in range(0, S, per_lp)]
        blocks = [(a, b) for a, b in blocks if needed[a:b].any()]
        for p in range(P):
            for a, b in blocks:  # blocks of one pose only (see BlockLP)
                T[p, a:b], y[p, a:b] = lp.solve(tests.A[p], tests.signs[a:b])
                n_first += 1
        solved = np.zeros(S, dtype=bool)  # the canonical sign vectors of the blocks solved
        for a, b in blocks:
            solved[a:b] = True
        signs = tests.signs[solved]
        S_solved = signs.shape[0]
        outcome = np.full((P, S), NOT_GOOD, dtype=np.int8)
        per_batch = max(1, VERIFY_BLOCK_TESTS // max(1, S_solved))
        for a in range(0, P, per_batch):
            b = min(P, a + per_batch)
            A = (tests.A[a:b, None, :, :] * signs[None, :, None, :]).reshape(-1, m, n)
            outcome[a:b, solved] = classify_solutions(
                A,
                T[a:b][:, solved].reshape(-1, n),
                y[a:b][:, solved].reshape(-1, m),
                tests.lo,
                tests.hi,
                certify_infeasibility,
            ).reshape(b - a, S_solved)
        outcome[:, ~needed] = NOT_GOOD  # not wanted (solved with a wanted one): never retried
        # a test left open: the same method alone, then the retry method (linprog, per test)
        attempts = [
            lambda A, lo, hi: (solve_lp_feasibility(A, lo, hi, self.method, self.options), False),
            lambda A, lo, hi: (
                solve_lp_feasibility(A, lo, hi, self.retry_method, self.retry_options),
                False,
            ),
        ]
        n_retries, _ = retry_each_undecided(tests, outcome, attempts)
        return FeasibilityResult.from_canonical(
            outcome == GOOD,
            outcome == UNDECIDED,
            engine=self.name,
            solver=self.method,
            n_solves=n_first + n_retries,
            n_retries=n_retries,
        )
