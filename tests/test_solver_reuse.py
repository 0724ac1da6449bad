"""The solver engines' fast paths give the answers of a fresh solve per test.

The qp engine's default solver (piqp) runs on one reused workspace per call, with a capped first
pass and batched verification; the lp engine solves a pose's sign vectors as block-diagonal LPs.
The oracles here are the per-test paths they replaced, written against the same verification rules:
``solve_qp_feasibility`` (qpsolvers, a fresh piqp per test) and ``solve_lp_feasibility`` (linprog,
one LP per test), and the nullspace engine's exact answers. Random J⁺ and bounds (hypothesis) and
the degenerate symmetric poses of the shipped robots (planar_4rr centre, octapod home pose).
"""

from __future__ import annotations

import numpy as np
import piqp
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rpmap.feasibility.qp as qp_module
from rpmap.feasibility import DriveBounds, LPEngine, NullspaceEngine, QPEngine
from rpmap.feasibility.base import (
    GOOD,
    NOT_GOOD,
    UNDECIDED,
    ScaledTests,
    classify_solutions,
    polish_point,
    verify_infeasibility,
    verify_point,
)
from rpmap.feasibility.lp import solve_lp_feasibility
from rpmap.feasibility.qp import PiqpWorkspace, solve_qp_feasibility
from tests.test_engines_on_robots import (
    DEGENERATE_POSES,
    file_poses,
    masked_jacobians,
    robot_and_bounds,
)


def random_problem(seed: int, n: int, m: int, poses: int, finite: bool, tiny: bool):
    """(J⁺ (poses, n, m), bounds): normal J⁺; T_min in [0.5, 1] (or 1e-6), T_max finite or not."""
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(poses, n, m))
    T_min = np.full(n, 1e-6) if tiny else rng.uniform(0.5, 1.0, n)
    T_max = T_min * rng.uniform(1.5, 40.0, n) if finite else np.full(n, np.inf)
    return J, DriveBounds(T_min, T_max)


def degenerate_pose(name: str):
    robot, bounds = robot_and_bounds(name)
    _, J = masked_jacobians(robot, file_poses(robot, DEGENERATE_POSES[name]))
    assert len(J) == 1
    return J, bounds


def per_test_outcome(J: np.ndarray, bounds: DriveBounds, solve) -> np.ndarray:
    """(P, 2**(n−1)) outcome of ``solve(A, lo, hi)`` on each test alone (the oracle)."""
    tests = ScaledTests.build(J, bounds)
    P, S = tests.shape
    outcome = np.empty((P, S), dtype=np.int8)
    for p in range(P):
        for k in range(S):
            outcome[p, k] = solve(tests.A[p] * tests.signs[k], tests.lo, tests.hi)
    return outcome


def canonical(result) -> np.ndarray:
    """(P, 2**(n−1)) outcome codes of a FeasibilityResult."""
    half = result.good.shape[1] // 2
    return np.where(
        result.undecided[:, :half], UNDECIDED, np.where(result.good[:, :half], GOOD, NOT_GOOD)
    )


problems = st.tuples(
    st.integers(0, 2**32 - 1),  # seed
    st.integers(3, 6),  # n
    st.data(),
    st.booleans(),  # finite T_max
    st.booleans(),  # T_min = 1e-6 (force ratios up to 1e6)
)


# ---------------------------------------------------------------- piqp: one reused workspace


@settings(max_examples=25, deadline=None)
@given(problem=problems)
def test_reused_piqp_workspace_returns_what_a_fresh_solver_returns(problem):
    """Bit for bit: every (x, y, status) of the reused workspace equals a fresh setup's."""
    seed, n, data, finite, tiny = problem
    m = data.draw(st.integers(1, n - 1), label="m")
    J, bounds = random_problem(seed, n, m, 3, finite, tiny)
    tests = ScaledTests.build(J, bounds)
    limit = {"max_iter": qp_module.PIQP_FIRST_PASS_MAX_ITER}
    workspace = PiqpWorkspace(n, m, tests.lo, tests.hi, limit)
    # the workspace solves the poses in reverse first: what it solved before must not matter
    workspace.solve_all(tests.A[::-1], tests.signs)
    T, y, status = workspace.solve_all(tests.A, tests.signs)
    P, S = tests.shape
    for i in range(P * S):
        A = np.asfortranarray(tests.A[i // S] * tests.signs[i % S])
        fresh = piqp.DenseSolver()
        fresh.settings.verbose = False
        fresh.settings.max_iter = limit["max_iter"]
        fresh.setup(
            np.eye(n),
            np.zeros(n),
            A,
            np.zeros(m),
            np.zeros((0, n)),
            None,
            np.zeros(0),
            tests.lo,
            tests.hi,
        )
        assert int(fresh.solve()) == status[i]
        assert np.array_equal(fresh.result.x, T[i]) and np.array_equal(fresh.result.y, y[i])


@settings(max_examples=25, deadline=None)
@given(problem=problems)
def test_qp_engine_classifies_like_a_fresh_solve_per_test(problem):
    seed, n, data, finite, tiny = problem
    m = data.draw(st.integers(1, n - 1), label="m")
    J, bounds = random_problem(seed, n, m, 2, finite, tiny)
    truth = NullspaceEngine().test(J, bounds).good
    fresh = per_test_outcome(
        J, bounds, lambda A, lo, hi: solve_qp_feasibility(A, lo, hi, "piqp")[0]
    )
    result = QPEngine().test(J, bounds)
    result.check()
    assert not result.undecided.any()
    assert np.array_equal(result.good, truth)
    decided = fresh != UNDECIDED  # a fresh piqp may leave a test open (then clarabel decides)
    assert np.array_equal(canonical(result)[decided], fresh[decided])


@pytest.mark.parametrize("name", sorted(DEGENERATE_POSES))
def test_qp_and_lp_at_degenerate_symmetric_poses(name):
    J, bounds = degenerate_pose(name)
    truth = NullspaceEngine().test(J, bounds).good
    fresh_qp = per_test_outcome(
        J, bounds, lambda A, lo, hi: solve_qp_feasibility(A, lo, hi, "piqp")[0]
    )
    fresh_lp = per_test_outcome(
        J, bounds, lambda A, lo, hi: solve_lp_feasibility(A, lo, hi, "highs")
    )
    for engine, fresh in ((QPEngine(), fresh_qp), (LPEngine(), fresh_lp)):
        result = engine.test(J, bounds)
        result.check()
        assert not result.undecided.any(), engine.name
        assert np.array_equal(result.good, truth), engine.name
        decided = fresh != UNDECIDED
        assert np.array_equal(canonical(result)[decided], fresh[decided]), engine.name


def test_piqp_first_pass_stopped_early_is_never_no(monkeypatch):
    """A first pass of 1 iteration decides almost nothing: the retries decide, nothing is wrong."""
    J, bounds = random_problem(1, 6, 3, 4, True, True)
    truth = NullspaceEngine().test(J, bounds).good
    monkeypatch.setattr(qp_module, "PIQP_FIRST_PASS_MAX_ITER", 1)
    result = QPEngine().test(J, bounds)
    assert result.n_retries > 0 and not result.undecided.any()
    assert np.array_equal(result.good, truth)
    # every attempt capped at 1 iteration: what is open stays undecided, never "not good"
    # (clarabel named: the only retry; by default the chain would go on to the lp test)
    capped = QPEngine(
        settings={"max_iter": 1}, fallback="clarabel", fallback_settings={"max_iter": 1}
    ).test(J, bounds)
    capped.check()
    assert capped.undecided.any()
    assert not (capped.good & ~truth).any()
    assert not (truth & ~capped.good & ~capped.undecided).any()


# ---------------------------------------------------------------- the lp engine's block LPs


@settings(max_examples=25, deadline=None)
@given(problem=problems)
def test_lp_blocks_classify_like_one_lp_per_test(problem):
    seed, n, data, finite, tiny = problem
    m = data.draw(st.integers(1, n - 1), label="m")
    J, bounds = random_problem(seed, n, m, 2, finite, tiny)
    truth = NullspaceEngine().test(J, bounds).good
    fresh = per_test_outcome(J, bounds, lambda A, lo, hi: solve_lp_feasibility(A, lo, hi, "highs"))
    result = LPEngine().test(J, bounds)
    result.check()
    assert not result.undecided.any()
    assert np.array_equal(result.good, truth)
    decided = fresh != UNDECIDED
    assert np.array_equal(canonical(result)[decided], fresh[decided])


@pytest.mark.parametrize("engine_class", [QPEngine, LPEngine], ids=["qp", "lp"])
def test_answers_do_not_depend_on_the_other_poses_of_a_call(engine_class):
    """One call over all poses == one call per pose, entry for entry (workers split the calls)."""
    J, bounds = random_problem(7, 5, 3, 6, False, True)
    whole = engine_class().test(J, bounds)
    for p in range(len(J)):
        alone = engine_class().test(J[p : p + 1], bounds)
        assert np.array_equal(alone.good[0], whole.good[p])
        assert np.array_equal(alone.undecided[0], whole.undecided[p])


# ---------------------------------------------------------------- batched verification


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 8), K=st.integers(1, 12))
def test_batched_verification_equals_one_test_at_a_time(seed, n, K):
    """verify_point, verify_infeasibility, polish_point on (K, m, n) == K single calls."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, n))
    A = rng.normal(size=(K, m, n))
    A[rng.random(K) < 0.2, 0] = 0.0  # zero rows
    A /= np.where((norms := np.linalg.norm(A, axis=2, keepdims=True)) > 0, norms, 1.0)
    lo = np.full(n, 10.0 ** rng.uniform(-9, -1))
    hi = np.ones(n)
    # points: near null(A) and positive (some verify after polishing), or random; some NaN
    T = np.abs(rng.normal(size=(K, n))) + lo
    for i in range(K):
        if rng.random() < 0.5:
            N = np.linalg.svd(A[i])[2][m:]
            if len(N):
                T[i] = np.abs(N.T @ rng.normal(size=len(N))) + 1e-9 * rng.normal(size=n)
    T[rng.random(K) < 0.2] = np.nan
    y = rng.normal(size=(K, m))
    y[rng.random(K) < 0.2] = np.nan
    polished = polish_point(A, T, lo, hi)
    for i in range(K):
        single = polish_point(A[i], T[i], lo, hi)
        if single is None:
            assert np.all(np.isnan(polished[i]))
        else:  # the same direction; the scale max(lo / T) amplifies rounding in tiny entries
            np.testing.assert_allclose(
                polished[i] / np.linalg.norm(polished[i]),
                single / np.linalg.norm(single),
                rtol=0,
                atol=1e-12,
            )
        assert verify_point(A, T, lo, hi)[i] == verify_point(A[i], T[i], lo, hi)
        assert verify_infeasibility(A, y, lo, hi)[i] == verify_infeasibility(A[i], y[i], lo, hi)
    expected = []
    for i in range(K):
        if verify_infeasibility(A[i], y[i], lo, hi):
            expected.append(NOT_GOOD)
        elif verify_point(A[i], T[i], lo, hi) or verify_point(
            A[i], polish_point(A[i], T[i], lo, hi), lo, hi
        ):
            expected.append(GOOD)
        else:
            expected.append(UNDECIDED)
    assert classify_solutions(A, T, y, lo, hi).tolist() == expected


def test_lp_engine_prints_nothing_to_stdout():
    """HiGHS prints a banner from its constructor, once per process, before options can be set;
    the lp engine keeps it out of the user's output (checked at the file-descriptor level, in a
    fresh process)."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from rpmap.feasibility import DriveBounds, LPEngine\n"
        "J = np.random.default_rng(0).normal(size=(3, 3, 2))\n"
        "LPEngine().test(J, DriveBounds(np.full(3, 1e-6), np.full(3, 50.0)))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout == ""
