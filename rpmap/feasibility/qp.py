"""Anti-backlash test by the thesis's QP (4.2.18 with the bounds of 4.2.21), through qpsolvers.

Per pose and canonical sign vector s:

    min T_asᵀ T_as   s.t.   (J⁺ᵀ D(s)) T_as = 0,   T_min <= T_as <= T_max_eff.

The problem is scaled by ``max(T_max_eff)`` (every force <= 1) and the equality rows are normalised
to unit length. (Scaling by T_min instead, bounds up to 1e6, makes piqp and clarabel report false
primal infeasibility on feasible sign vectors that need force ratios ~1e5.)

Classification of one solve, both outcomes verified by us, never taken on the solver's word
(the certificate is checked first: it is exact, a point only holds within ``VERIFY_RTOL``):
- the returned T, or the same T polished (``base.polish_point``: projected onto null(J⁺ᵀ D(s))
  and scaled homogeneously onto the lower bounds, for solvers whose absolute tolerance is above
  ``VERIFY_RTOL * T_min / max(T_max_eff)``), satisfies the constraints (``base.verify_point``:
  equality residual and bounds within ``VERIFY_RTOL``) -> good;
- the returned equality dual y is a Farkas certificate of primal infeasibility
  (``base.verify_infeasibility``, which allows for the rounding of Aᵀy entry by entry) -> not
  good. Interior-point solvers usually return one even when they stop at their iteration limit;
  a solver *status* of primal infeasibility without a valid certificate is not trusted (piqp
  reports false infeasibility on feasible sign vectors needing force ratios ~1e5 when the problem
  is scaled by T_min; such claims are counted in ``stats["unconfirmed_infeasible"]``);
- anything else (iteration limit, numerical trouble, an inaccurate "solved") -> retried along a
  chain: piqp (when it was not the first solver), the fallback solver (clarabel), then the lp
  engine's HiGHS test (``lp.decide_by_lp``, also verified) -> still not decided -> undecided.
The statuses read for the count: piqp ``PIQP_PRIMAL_INFEASIBLE``, osqp ``OSQP_PRIMAL_INFEASIBLE``,
clarabel ``PrimalInfeasible``; qpsolvers does not expose the status of highs and daqp.

The default solver, piqp, is called through its own API (``piqp.DenseSolver``), not qpsolvers:
one solver workspace per call of :meth:`QPEngine.test`, set up once and then only updated
(``update(A=J⁺ᵀD(s))``, the rest of the problem is the same for every test) and re-solved. Passing
A with every update makes piqp rebuild its preconditioner, so each solve returns bit for bit what a
fresh setup (and qpsolvers, which passes the same arrays) returns: the answers do not depend on
which other tests share the workspace, hence not on the number of workers. The first pass runs at
most ``PIQP_FIRST_PASS_MAX_ITER`` iterations: piqp does not detect the infeasibility of these
problems and runs to its iteration limit (250), but its dual is a Farkas certificate after a few
iterations, and a feasible test is solved in ~5-10. The points and certificates of all tests are
then verified at once in numpy (``base.classify_solutions``, same rules as above). A test left
open is solved again per test, by piqp with its full iteration budget, then by the fallback solver
through qpsolvers, then by the lp engine's HiGHS test; what is still open is undecided. A solver
stopped early is therefore never read as "no": an iteration limit only costs a retry.

History (why the polish and the per-entry Farkas rule): with T_min / T_max_eff far below the
solvers' absolute tolerances the engine left correct answers undecided, and maps (which keep
only the good bits) showed the good ones among them as "not good". Good sign vectors: the
solvers' points missed the equality residual ``VERIFY_RTOL * lo`` (5e-12 on the crosshead at
psi = 80 deg, where they need a force ratio of 2.8e4 with lo = 5e-8; 5e-14 on the octapod,
lo = 5e-10). Not good ones: the old Farkas rule, ``bound > 1e-9 * sum |c_i| hi_i``, refused every
valid certificate when lo / hi < 1e-9 (the octapod), so ~94 % of its tests went to the fallback
and stayed undecided.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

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
    Attempt,
    BoolArray,
    DriveBounds,
    FeasibilityResult,
    FloatArray,
    OneSolvePerSign,
    ScaledTests,
    canonical_tests,
    classify_solutions,
    decide_each_sign,
    polish_point,
    retry_each_undecided,
    verify_infeasibility,
    verify_point,
)
from rpmap.feasibility.lp import decide_by_lp

DEFAULT_QP_SOLVER = "piqp"
#: Seconds per QP (one pose, one canonical sign vector) on the reference machine
#: (benchmarks/RESULTS.md), rounded up: estimates, not promises.
SECONDS_PER_QP = 1e-4

#: pip package that provides each qpsolvers backend (for the "not installed" message).
SOLVER_PACKAGES = {
    "clarabel": "clarabel",
    "cvxopt": "cvxopt",
    "daqp": "daqp",
    "ecos": "ecos",
    "highs": "highspy",
    "osqp": "osqp",
    "piqp": "piqp",
    "proxqp": "proxsuite",
    "qpalm": "qpalm",
    "quadprog": "quadprog",
    "scs": "scs",
}

#: Seconds one HiGHS QP solve may take before it counts as undecided.
HIGHS_TIME_LIMIT = 10.0

#: Tests verified in one batch by the native piqp path (bounds the (tests, m, n) arrays).
VERIFY_BLOCK_TESTS = 4096

#: Iteration limit of piqp's first pass over the tests (piqp's own default, 250, applies to the
#: per-test retry). Measured on the shipped robots: a feasible test takes ~5-10 iterations, and
#: after 10-20 the dual of an infeasible one verifies as a Farkas certificate; what does not is
#: retried.
PIQP_FIRST_PASS_MAX_ITER = 20


def _check_installed(solver: str) -> None:
    import qpsolvers

    if solver not in qpsolvers.available_solvers:
        package = SOLVER_PACKAGES.get(solver, solver)
        raise SolverError(
            f"QP solver {solver!r} is not installed (installed: "
            f"{', '.join(sorted(qpsolvers.available_solvers)) or 'none'}); "
            f"pip install {package}"
        )


def _status_says_infeasible(solver: str, solution: object) -> bool:
    """True when the solver's own status claims the QP is primal infeasible (not a proof)."""
    extras = getattr(solution, "extras", None) or {}
    if solver == "piqp":
        import piqp

        info = extras.get("info")
        return info is not None and info.status == piqp.PIQP_PRIMAL_INFEASIBLE
    if solver == "osqp":
        from osqp import SolverStatus

        info = extras.get("info")
        return info is not None and info.status_val == SolverStatus.OSQP_PRIMAL_INFEASIBLE
    if solver == "clarabel":
        import clarabel

        return extras.get("status") == clarabel.SolverStatus.PrimalInfeasible
    return False


def solve_qp_feasibility(
    A: FloatArray, lo: FloatArray, hi: FloatArray, solver: str, settings: Mapping | None = None
) -> tuple[int, bool]:
    """One minimum-norm QP, classified as in the module docstring.

    Parameters
    ----------
    A
        Shape (m, n): equality matrix J⁺ᵀ D(s), rows scaled.
    lo, hi
        Shape (n,): scaled bounds.
    solver
        qpsolvers backend name.
    settings
        Keyword settings passed to the solver (e.g. ``{"max_iter": 1}`` for osqp).

    Returns
    -------
    outcome, unconfirmed
        ``outcome`` GOOD, NOT_GOOD or UNDECIDED; ``unconfirmed`` True when the solver's status
        claimed infeasibility that its dual did not prove.
    """
    from qpsolvers import Problem, solve_problem
    from qpsolvers.exceptions import QPError

    n = A.shape[1]
    problem = Problem(np.eye(n), np.zeros(n), None, None, A, np.zeros(A.shape[0]), lo, hi)
    with warnings.catch_warnings():
        # osqp and clarabel warn on every non-optimal exit, qpsolvers on dense matrices for
        # sparse solvers; the outcome is checked below
        warnings.simplefilter("ignore")
        try:
            solution = solve_problem(problem, solver=solver, **dict(settings or {}))
        except QPError:  # the backend refused or failed on this problem: undecided, not "no"
            return UNDECIDED, False
    # the certificate first: it is an exact proof, the point only holds within VERIFY_RTOL (a
    # solver stopped at its iteration limit may return both on a test infeasible by ~1e-4)
    if verify_infeasibility(A, getattr(solution, "y", None), lo, hi):
        return NOT_GOOD, False
    x = getattr(solution, "x", None)
    if verify_point(A, x, lo, hi) or verify_point(A, polish_point(A, x, lo, hi), lo, hi):
        return GOOD, False
    return UNDECIDED, _status_says_infeasible(solver, solution)


#: Status code recorded by :meth:`PiqpWorkspace.solve_all` for a solve that raised.
PIQP_RAISED = -1000


class PiqpWorkspace:
    """One piqp.DenseSolver for every test with the same n, m, bounds and settings.

    The problem is the one :func:`solve_qp_feasibility` gives piqp through qpsolvers (same arrays:
    P = I, c = 0, A = J⁺ᵀD(s), b = 0, no inequality rows, box [lo, hi]); the solver is set up once
    and then only ``update(A=...)``-ed. Passing A makes piqp redo its preconditioning, so every
    solve returns bit for bit what a fresh setup returns (tests/test_solver_reuse.py checks it):
    an answer depends on its test only, not on what the workspace solved before.

    Parameters
    ----------
    n, m
        Drives and equality rows.
    lo, hi
        Shape (n,): scaled bounds.
    settings
        piqp settings (attribute names of ``piqp.DenseSolver().settings``).
    """

    def __init__(self, n: int, m: int, lo: FloatArray, hi: FloatArray, settings: Mapping) -> None:
        self.n, self.m, self.lo, self.hi = n, m, lo, hi
        self.settings = dict(settings)
        self._solver = None

    def _fresh(self):
        import piqp

        solver = piqp.DenseSolver()
        solver.settings.verbose = False
        for key, value in self.settings.items():
            setattr(solver.settings, key, value)
        return solver

    def solve_all(
        self, A: FloatArray, signs: FloatArray
    ) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """Solve the tests A[p] D(signs[k]) for every pose p and sign k; raw, not verified.

        Parameters
        ----------
        A
            Shape (P, m, n): J⁺ᵀ with unit rows.
        signs
            Shape (S, n): sign vectors.

        Returns
        -------
        T, y, status
            For the K = P * S tests in C order (pose-major): (K, n) points, (K, m) equality duals
            (NaN rows where the solver raised), (K,) int piqp status codes (``PIQP_RAISED``
            where it raised).
        """
        P, S = A.shape[0], signs.shape[0]
        n, m = self.n, self.m
        K = P * S
        T = np.full((K, n), np.nan)
        y = np.full((K, m), np.nan)
        status = np.full(K, PIQP_RAISED, dtype=np.int64)
        solver = self._solver
        for i in range(K):
            A_s = np.asfortranarray(A[i // S] * signs[i % S])
            try:
                if solver is None:
                    solver = self._fresh()
                    solver.setup(
                        np.eye(n),
                        np.zeros(n),
                        A_s,
                        np.zeros(m),
                        np.zeros((0, n)),
                        None,
                        np.zeros(0),
                        self.lo,
                        self.hi,
                    )
                else:
                    solver.update(A=A_s)
                status[i] = int(solver.solve())
            except (ValueError, RuntimeError):  # refused or failed: undecided, not "no"
                solver = None
                continue
            result = solver.result
            T[i] = result.x
            y[i] = result.y
        self._solver = solver
        return T, y, status


class QPEngine(OneSolvePerSign):
    """The thesis's minimum-norm QP per pose and canonical sign vector, via qpsolvers.

    Parameters
    ----------
    solver
        qpsolvers backend of the first attempt (default "piqp").
    settings
        Solver settings of the first attempt.
    fallback
        Backend of the only retry. Default: the chain piqp (unless it is the first solver),
        "clarabel" (or "piqp" when the first is "clarabel"), then the lp engine's HiGHS test.
    fallback_settings
        Solver settings of the retry.

    Raises
    ------
    SolverError
        A named solver is not installed (the message says which ``pip install`` fixes it).
    """

    seconds_per_solve = SECONDS_PER_QP

    name = "qp"
    max_force_ratio = MAX_FORCE_RATIO

    def __init__(
        self,
        solver: str | None = None,
        settings: Mapping | None = None,
        fallback: str | None = None,
        fallback_settings: Mapping | None = None,
    ) -> None:
        self.solver = solver or DEFAULT_QP_SOLVER
        self.fallback = fallback or ("piqp" if self.solver == "clarabel" else "clarabel")
        self._chain = fallback is None  # a named fallback is the only retry (see _retry_chain)
        _check_installed(self.solver)
        _check_installed(self.fallback)
        self.solver_settings = dict(settings or {})
        if solver == "highs":
            # HiGHS's QP solver can run without end on some degenerate problems: a time limit
            # turns that into an undecided answer (then retried with the fallback solver).
            self.solver_settings.setdefault("time_limit", HIGHS_TIME_LIMIT)
        self.fallback_settings = dict(fallback_settings or {})
        self._workspaces: dict = {}  # piqp workspaces by (n, m, bounds, max_iter): not pickled

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_workspaces"] = {}
        return state

    def settings(self) -> dict[str, JsonValue]:
        """The named tolerances, the retries (the fallback solver; ``retry_chain``: the default
        chain of :meth:`_retry_chain`) and the solver settings this engine decides with (map
        provenance)."""
        out: dict[str, JsonValue] = {
            "MAX_FORCE_RATIO": MAX_FORCE_RATIO,
            "VERIFY_RTOL": VERIFY_RTOL,
            "FARKAS_RTOL": FARKAS_RTOL,
            "fallback": self.fallback,
            "retry_chain": self._chain,
        }
        for key, options in (
            ("settings", self.solver_settings), ("fallback_settings", self.fallback_settings)
        ):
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
            Shape (2**n,) bool, or None for all: only the canonical tests of these sign vectors
            (:func:`rpmap.signs.admissible_canonical`) are solved, the others are reported not
            good. Every test is solved on its own (a fresh solve, or piqp's workspace, which
            answers bit for bit as a fresh setup), so the answers of the admissible ones are
            the same as without it.
        """
        if self.solver == "piqp":
            return self._test_piqp(jacobians, bounds, admissible)
        attempts = [
            lambda A, lo, hi: solve_qp_feasibility(A, lo, hi, self.solver, self.solver_settings),
            *self._retry_chain(),
        ]
        outcome, n_solves, n_retries, unconfirmed = decide_each_sign(
            jacobians, bounds, attempts, admissible
        )
        return self._result(outcome, n_solves, n_retries, unconfirmed)

    def _test_piqp(
        self, jacobians: FloatArray, bounds: DriveBounds, admissible: BoolArray | None = None
    ) -> FeasibilityResult:
        """piqp through its own API: first pass with a reused workspace and a capped iteration
        count, verified in one batch; per-test retries (see the module docstring). Only the
        canonical tests of the ``admissible`` sign vectors are solved (the others: not good)."""
        import piqp

        tests = ScaledTests.build(jacobians, bounds)
        P, S = tests.shape
        needed = canonical_tests(admissible, tests.signs.shape[1])
        signs = tests.signs[needed]  # the canonical sign vectors solved, in index order
        S_solved = signs.shape[0]
        first = dict(self.solver_settings)
        full_budget = first.get("max_iter", piqp.DenseSolver().settings.max_iter)
        first["max_iter"] = min(int(full_budget), PIQP_FIRST_PASS_MAX_ITER)
        outcome = np.full((P, S), NOT_GOOD, dtype=np.int8)
        n_unconfirmed = 0
        n, m = tests.signs.shape[1], tests.A.shape[1]
        key = (n, m, tests.lo.tobytes(), tests.hi.tobytes(), first["max_iter"])
        workspace = self._workspaces.get(key)
        if workspace is None:
            self._workspaces.clear()
            workspace = self._workspaces[key] = PiqpWorkspace(n, m, tests.lo, tests.hi, first)
        # blocks of poses: the batched verification needs (tests, m, n) arrays
        per_block = max(1, VERIFY_BLOCK_TESTS // max(1, S_solved))
        for a in range(0, P, per_block):
            b = min(P, a + per_block)
            T, y, status = workspace.solve_all(tests.A[a:b], signs)
            A = (tests.A[a:b, None, :, :] * signs[None, :, None, :]).reshape(-1, m, n)
            decided = classify_solutions(A, T, y, tests.lo, tests.hi, verify_infeasibility)
            infeasible_claim = status == int(piqp.PIQP_PRIMAL_INFEASIBLE)
            n_unconfirmed += int(np.count_nonzero((decided == UNDECIDED) & infeasible_claim))
            outcome[a:b, needed] = decided.reshape(b - a, S_solved)
        n_first = P * S_solved
        retries = []
        if first["max_iter"] < full_budget:  # piqp again, full budget, a fresh workspace per test
            retries.append(
                lambda A, lo, hi: solve_qp_feasibility(A, lo, hi, "piqp", self.solver_settings)
            )
        retries += self._retry_chain()
        n_retries, unconfirmed = retry_each_undecided(tests, outcome, retries)
        return self._result(outcome, n_first + n_retries, n_retries, n_unconfirmed + unconfirmed)

    def _retry_chain(self) -> list[Attempt]:
        """The attempts after the first solver. By default: piqp with its default settings (unless
        it is the first solver, which then has its own full-budget retry, or the fallback), the
        fallback solver, and last the lp engine's HiGHS test (:func:`rpmap.feasibility.lp.
        decide_by_lp`), so that a test no QP solver decides is still decided (and verified like
        every answer). With a ``fallback`` named to the constructor: that solver only."""

        def fallback(A: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[int, bool]:
            return solve_qp_feasibility(A, lo, hi, self.fallback, self.fallback_settings)

        if not self._chain:
            return [fallback]
        chain: list[Attempt] = []
        if "piqp" not in (self.solver, self.fallback):
            chain.append(lambda A, lo, hi: solve_qp_feasibility(A, lo, hi, "piqp"))
        return [*chain, fallback, decide_by_lp]

    def _result(
        self, outcome: np.ndarray, n_solves: int, n_retries: int, unconfirmed: int
    ) -> FeasibilityResult:
        return FeasibilityResult.from_canonical(
            outcome == GOOD,
            outcome == UNDECIDED,
            engine=self.name,
            solver=self.solver,
            n_solves=n_solves,
            n_retries=n_retries,
            stats={"fallback": self.fallback, "unconfirmed_infeasible": unconfirmed},
        )
