"""Drive-force distribution, sign-vector search and robustness, against independent oracles."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rpmap.forces.distribution import (
    BOUND_TOL,
    EQUILIBRIUM_TOL,
    STATUS_INFEASIBLE,
    STATUS_SOLVED,
    distribute_forces,
    minimum_norm_forces,
)
from rpmap.forces.robustness import perturbation_test, robustness_radius
from rpmap.forces.search import (
    candidate_set_a,
    candidate_set_b,
    feasibility_mask,
    find_sign_vectors,
    plan_sign_switches,
    violations,
)
from rpmap.signs import sign_index, sign_matrix, sign_vector
from rpmap.signs import sign_string as sign_text

SHAPES = [(3, 2), (4, 2), (4, 3), (5, 3), (5, 2)]


def oracle_feasible(J, F, s, lo, hi) -> bool:
    """Independent LP: ∃ T with J⁺ᵀT = F and lo ≤ s∘T ≤ hi (written in T, not T_as)."""
    n = J.shape[0]
    bounds = []
    for i in range(n):
        up = None if not np.isfinite(hi[i]) else hi[i]
        bounds.append((lo[i], up) if s[i] > 0 else ((-up if up is not None else None), -lo[i]))
    res = linprog(np.zeros(n), A_eq=J.T, b_eq=F, bounds=bounds, method="highs")
    assert res.status in (0, 2), res.message
    return res.status == 0


def random_case(seed: int, n: int, m: int, P: int = 1, load_scale: float = 1.0):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(P, n, m))
    F = load_scale * rng.normal(size=(P, m))
    return J, F


# --------------------------------------------------------------------------- sign helpers


def test_sign_rule_matches_contract():
    assert sign_text(5, 4) == "+-+-"
    assert sign_index([1, -1, 1, -1]) == 5
    S = sign_matrix(3)
    for k in range(8):
        assert np.array_equal(S[k], sign_vector(k, 3))
        assert sign_index(S[k]) == k
        assert np.array_equal(S[7 - k], -S[k])


# --------------------------------------------------------------------------- distribution


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), shape=st.sampled_from(SHAPES), bounded=st.booleans())
def test_qp_verified_and_agrees_with_lp(seed, shape, bounded):
    n, m = shape
    J, F = random_case(seed, n, m, P=4)
    rng = np.random.default_rng(seed + 1)
    s = rng.choice([-1, 1], n)
    lo = np.full(n, 0.02)
    hi = np.full(n, 3.0) if bounded else np.full(n, np.inf)
    res = distribute_forces(J, F, s, lo, hi)
    for p in range(J.shape[0]):
        feasible = oracle_feasible(J[p], F[p], s, lo, hi)
        # never "infeasible" when the independent LP finds a point, never "solved" when it cannot
        assert (res.status[p] == STATUS_INFEASIBLE) == (not feasible) or res.status[p] == 2
        if res.status[p] == STATUS_SOLVED:
            T = res.T[p]
            scale = max(np.max(np.abs(F[p])), np.max(np.abs(J[p].T) @ np.abs(T)))
            assert np.max(np.abs(J[p].T @ T - F[p])) <= EQUILIBRIUM_TOL * scale
            # the bounds as documented: within BOUND_TOL·(1 + |bound|) (a solver's last digits)
            assert np.all(s * T >= lo - BOUND_TOL * (1 + lo))
            assert np.all(s * T <= hi + BOUND_TOL * (1 + hi))
            assert np.all(np.sign(T) == s)
        else:
            assert np.all(np.isnan(res.T[p]))
    assert np.all(res.status != 2)


def _brute_force_min_norm(A, F, lo):
    """min xᵀx s.t. A x = F, x ≥ lo, by enumerating every active set (exact, small n).

    The optimum is the minimum-norm solution of the equality problem with its active bounds held
    as equalities; every other candidate that satisfies x ≥ lo is feasible, so the smallest
    feasible candidate is the optimum.
    """
    n = A.shape[1]
    best = np.inf
    for k in range(n + 1):
        for active in itertools.combinations(range(n), k):
            E = np.vstack([A, np.eye(n)[list(active)]]) if active else A
            rhs = np.concatenate([F, lo[list(active)]])
            # minimum-norm solution of E x = rhs (least squares; must solve it exactly)
            x, *_ = np.linalg.lstsq(E, rhs, rcond=None)
            if np.linalg.norm(E @ x - rhs) > 1e-9 * (1 + np.linalg.norm(rhs)):
                continue
            if np.all(x >= lo - 1e-12):
                best = min(best, float(x @ x))
    return best


def test_qp_is_the_minimum_norm_feasible_point():
    """Compare with an independent optimum: brute force over all active sets of the same problem."""
    J, F = random_case(3, 5, 2, P=1)
    n = 5
    checked = 0
    for s in sign_matrix(n):
        lo, hi = np.full(n, 0.05), np.full(n, np.inf)
        if not oracle_feasible(J[0], F[0], s, lo, hi):
            continue
        res = distribute_forces(J, F, s, lo, hi)
        assert res.status[0] == STATUS_SOLVED
        A = J[0].T * s
        best = _brute_force_min_norm(A, F[0], lo)
        assert np.isfinite(best)
        assert res.T[0] @ res.T[0] == pytest.approx(best, rel=1e-6, abs=1e-12)
        checked += 1
    assert checked > 0


def test_infeasible_point_is_reported_infeasible():
    # J⁺ᵀ = [1 1 1]: F = 1 with all T ≥ 0.5 is impossible; with signs + + + and T_min = 0.1 fine
    J = np.ones((2, 3, 1))
    F = np.array([[1.0], [0.2]])
    res = distribute_forces(J, F, [1, 1, 1], 0.1, np.inf)
    assert res.status.tolist() == [STATUS_SOLVED, STATUS_INFEASIBLE]
    np.testing.assert_allclose(res.T[0], [1 / 3] * 3, rtol=1e-12)
    res = distribute_forces(J[:1], [[1.0]], [1, 1, -1], 0.1, np.inf)
    assert res.status[0] == STATUS_SOLVED
    res = distribute_forces(J[:1], [[1.0]], [1, 1, 1], 0.5, np.inf)
    assert res.status[0] == STATUS_INFEASIBLE


def test_minimum_norm_matches_pseudoinverse():
    J, F = random_case(7, 5, 3, P=20)
    T = minimum_norm_forces(J, F)
    for p in range(20):
        np.testing.assert_allclose(T[p], np.linalg.pinv(J[p].T) @ F[p], rtol=1e-10, atol=1e-12)
    J[3] = 0.0  # rank-deficient point
    assert np.all(np.isnan(minimum_norm_forces(J, F)[3]))


# --------------------------------------------------------------------------- candidate sets


def brute_force_set(J, F, lo, hi) -> set[int]:
    """Sign vectors feasible at every point, by the independent LP over all 2ⁿ."""
    P, n, _ = J.shape
    S = sign_matrix(n)
    return {
        k for k in range(2**n) if all(oracle_feasible(J[p], F[p], S[k], lo, hi) for p in range(P))
    }


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000), shape=st.sampled_from(SHAPES), t_min=st.sampled_from([1e-6, 0.05])
)
def test_candidate_set_a_contains_every_feasible_sign(seed, shape, t_min):
    n, m = shape
    J, F = random_case(seed, n, m, P=1)
    lo, hi = np.full(n, t_min), np.full(n, np.inf)
    A = set(candidate_set_a(J, F).tolist())
    assert brute_force_set(J, F, lo, hi) <= A


def test_candidate_set_a_degenerate_inputs():
    n, m = 4, 2
    J, _ = random_case(1, n, m)
    assert len(candidate_set_a(J, np.zeros((1, m)))) == 2**n  # zero load: everything
    Jd = np.zeros((1, n, m))
    Jd[0, :, 0] = [1.0, 2.0, -1.0, 0.5]  # rank 1
    assert len(candidate_set_a(Jd, [[1.0, 0.0]])) == 2**n
    # a drive with a zero row: both of its signs must stay candidates
    J0 = J.copy()
    J0[0, 2] = 0.0
    F = np.array([[0.3, -0.7]])
    lo, hi = np.full(n, 1e-3), np.full(n, np.inf)
    assert brute_force_set(J0, F, lo, hi) <= set(candidate_set_a(J0, F).tolist())


def test_candidate_set_b_takes_most_frequent_and_neighbours():
    J, F = random_case(11, 4, 2, P=30)
    T = minimum_norm_forces(J, F)
    k = [sign_index(np.where(t < 0, -1, 1)) for t in T]
    top = max(set(k), key=lambda v: (k.count(v), -v))
    B = set(candidate_set_b(J, F, n_most_frequent=1).tolist())
    assert B == {top} | {top ^ (1 << b) for b in range(4)}


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), shape=st.sampled_from(SHAPES), bounded=st.booleans())
def test_exact_search_equals_brute_force(seed, shape, bounded):
    n, m = shape
    rng = np.random.default_rng(seed)
    # a smooth "cycle": J⁺ drifting slowly so that some sign vectors survive
    J0 = rng.normal(size=(n, m))
    dJ = 0.15 * rng.normal(size=(n, m))
    P = 6
    J = np.stack([J0 + np.sin(0.4 * p) * dJ for p in range(P)])
    F = np.broadcast_to(rng.normal(size=m), (P, m)).copy()
    lo = np.full(n, 0.02)
    hi = np.full(n, 5.0) if bounded else np.full(n, np.inf)
    expected = brute_force_set(J, F, lo, hi)
    for method in ("exact", "A"):
        res = find_sign_vectors(J, F, lo, hi, method=method)
        assert set(res.feasible.tolist()) == expected
        assert res.undecided.size == 0
    res = find_sign_vectors(J, F, lo, hi, method="B")
    assert set(res.feasible.tolist()) <= expected


def test_chosen_sign_minimises_the_objective():
    rng = np.random.default_rng(5)
    n, m, P = 5, 2, 8
    J0 = rng.normal(size=(n, m))
    J = np.stack([J0 + 0.05 * p * rng.normal(size=(n, m)) for p in range(P)])
    F = np.tile([1.0, 0.5], (P, 1))
    lo, hi = np.full(n, 0.02), np.full(n, np.inf)
    for objective in ("peak", "energy"):
        res = find_sign_vectors(J, F, lo, hi, objective=objective)
        assert res.feasible.size >= 2
        values = []
        for k in res.feasible:
            d = distribute_forces(J, F, sign_vector(int(k), n), lo, hi)
            values.append(np.max(np.abs(d.T)) if objective == "peak" else np.sum(d.T**2))
        assert res.chosen == int(res.feasible[int(np.argmin(values))])
        np.testing.assert_allclose(res.objective_values, values, rtol=1e-9)
        assert res.distribution.all_solved


# --------------------------------------------------------------------------- failures, switches


def test_violation_is_the_minimal_relaxation():
    J, F = random_case(2, 4, 2, P=10)
    lo, hi = np.full(4, 0.1), np.full(4, 2.0)
    s = np.array([1, -1, 1, 1])
    delta = violations(J, F, s, lo, hi)
    for p in range(10):
        if oracle_feasible(J[p], F[p], s, lo, hi):
            assert delta[p] == 0
        else:
            assert delta[p] > 0
            # relaxed by δ (written in T_as so that the lower bound may go negative)
            A = J[p].T * s
            ok = linprog(
                np.zeros(4),
                A_eq=A,
                b_eq=F[p],
                bounds=[
                    (lo[i] - delta[p] * 1.000001, hi[i] + delta[p] * 1.000001) for i in range(4)
                ],
                method="highs",
            )
            tight = linprog(
                np.zeros(4),
                A_eq=A,
                b_eq=F[p],
                bounds=[(lo[i] - delta[p] * 0.999, hi[i] + delta[p] * 0.999) for i in range(4)],
                method="highs",
            )
            assert ok.status == 0 and tight.status == 2


def min_intervals(mask: np.ndarray) -> int:
    """Independent DP: fewest intervals, each covered by one sign vector."""
    P = mask.shape[0]
    best = [0] + [10**9] * P
    for j in range(1, P + 1):
        for i in range(j):
            if np.any(np.all(mask[i:j], axis=0)):
                best[j] = min(best[j], best[i] + 1)
    return best[P]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_sign_switch_plan_is_minimal_and_valid(seed):
    rng = np.random.default_rng(seed)
    P, S = 15, 6
    # random runs of feasibility, every point feasible for at least one sign
    mask = rng.random((P, S)) < 0.5
    mask[np.arange(P), rng.integers(0, S, P)] = True
    F = rng.normal(size=(P, 2))
    plan = plan_sign_switches(mask, F)
    assert plan[0].start == 0 and plan[-1].stop == P
    for a, b in itertools.pairwise(plan):
        assert a.stop == b.start
    for iv in plan:
        assert np.all(mask[iv.start : iv.stop, iv.sign_index])
    assert len(plan) == min_intervals(mask)


def test_switch_goes_to_smallest_load_in_overlap():
    mask = np.zeros((10, 2), dtype=bool)
    mask[:7, 0] = True
    mask[3:, 1] = True
    F = np.ones((10, 1))
    F[4] = 0.1
    plan = plan_sign_switches(mask, F)
    assert [(iv.start, iv.stop, iv.sign_index) for iv in plan] == [(0, 4, 0), (4, 10, 1)]


def test_failure_report_when_nothing_works():
    J, F = random_case(4, 3, 2, P=40, load_scale=3.0)
    lo, hi = np.full(3, 0.1), np.full(3, np.inf)
    res = find_sign_vectors(J, F, lo, hi)
    assert res.feasible.size == 0 and res.chosen is None and res.failures
    mask, _ = feasibility_mask(J, F, lo, hi)
    for failure in res.failures:
        k = failure.sign_index
        assert failure.n_feasible == int(mask[:, k].sum())
        assert set(failure.failing_points.tolist()) == set(np.flatnonzero(~mask[:, k]).tolist())
        assert np.all(failure.violation > 0)
    assert res.failures[0].n_feasible == int(mask.sum(axis=0).max())


# --------------------------------------------------------------------------- robustness


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), shape=st.sampled_from(SHAPES))
def test_robustness_radius_against_sampling(seed, shape):
    n, m = shape
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(1, n, m))
    s = rng.choice([-1, 1], n)
    lo, hi = np.full(n, 0.1), np.full(n, 2.0)
    F = (J[0].T * s) @ rng.uniform(0.2, 1.9, n)  # inside Z(s)
    rho, u = robustness_radius(J, F, s, lo, hi)
    assert rho[0] > 0
    dirs = rng.normal(size=(40, m))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for d in dirs:
        assert oracle_feasible(J[0], F + 0.999 * rho[0] * d, s, lo, hi)
    assert not oracle_feasible(J[0], F + 1.001 * rho[0] * u[0], s, lo, hi)
    # outside: negative
    rho_out, _ = robustness_radius(J, F + 1.5 * rho[0] * u[0], s, lo, hi)
    assert rho_out[0] < 0


def test_robustness_radius_unbounded():
    # J⁺ᵀ = [[1, -1, 0], [0, 0, 1]] … with s = (+, +, +), T_max = inf: x unbounded both ways,
    # y ≥ T_min: the nearest facet is y = T_min.
    J = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]])
    rho, u = robustness_radius(J, [0.0, 1.0], [1, 1, 1], 0.1, np.inf)
    np.testing.assert_allclose(rho, [0.9], rtol=1e-12)
    np.testing.assert_allclose(u[0], [0.0, -1.0], atol=1e-12)
    # s good in the anti-backlash sense (cone = whole plane): infinite radius
    J = np.array([[[1.0, 0.0], [-0.5, 0.8], [-0.5, -0.8]]])
    rho, _ = robustness_radius(J, [3.0, -2.0], [1, 1, 1], 0.1, np.inf)
    assert rho[0] == np.inf


def test_perturbation_test_matches_lp_and_is_reproducible():
    rng = np.random.default_rng(0)
    n, m, P = 4, 2, 12
    J = rng.normal(size=(P, n, m))
    F = rng.normal(size=(P, m))
    lo, hi = np.full(n, 0.05), np.full(n, np.inf)
    mask, _ = feasibility_mask(J, F, lo, hi)
    k = int(np.argmax(mask.sum(axis=0)))
    s = sign_vector(k, n)
    a = perturbation_test(J, F, s, lo, hi, samples=3, rng=np.random.default_rng(42))
    b = perturbation_test(J, F, s, lo, hi, samples=3, rng=np.random.default_rng(42))
    np.testing.assert_array_equal(a.F_X, b.F_X)
    np.testing.assert_array_equal(a.held, b.held)
    radius = np.linalg.norm(a.F_X - F[None], axis=-1)
    assert np.all(radius <= 0.5 * np.linalg.norm(F, axis=-1)[None] * (1 + 1e-12))
    for i in range(3):
        for p in range(P):
            assert a.held[i, p] == oracle_feasible(J[p], a.F_X[i, p], s, lo, hi)
    zero = perturbation_test(J, F, s, lo, hi, fraction=0.0, samples=1)
    np.testing.assert_array_equal(zero.held[0], mask[:, k])


def test_perturbations_inside_the_radius_always_hold():
    rng = np.random.default_rng(3)
    n, m, P = 5, 2, 10
    J = rng.normal(size=(P, n, m))
    s = np.array([1, 1, -1, 1, -1])
    lo, hi = np.full(n, 0.1), np.full(n, 4.0)
    F = np.stack([(J[p].T * s) @ rng.uniform(0.5, 3.5, n) for p in range(P)])
    rho, _ = robustness_radius(J, F, s, lo, hi)
    fraction = 0.99 * float(np.min(rho / np.linalg.norm(F, axis=1)))
    res = perturbation_test(J, F, s, lo, hi, fraction=fraction, samples=5)
    assert np.all(res.held)


@pytest.mark.parametrize("bad", [{"T_min": 0.0}, {"T_min": -1.0}, {"T_max": 0.01}])
def test_bad_bounds_are_refused(bad):
    from rpmap.errors import PoseError

    J, F = random_case(0, 3, 2)
    kw = {"T_min": 0.02, "T_max": np.inf} | bad
    with pytest.raises(PoseError):
        distribute_forces(J, F, [1, 1, 1], kw["T_min"], kw["T_max"])


# --------------------------------------------------------------------------- vectorised fast paths


FAST_SHAPES = [(3, 2), (4, 3), (5, 3), (6, 3), (8, 6), (3, 3), (4, 1)]


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    shape=st.sampled_from(FAST_SHAPES),
    bounded=st.booleans(),
    load_scale=st.sampled_from([0.0, 0.3, 1.0, 5.0]),
)
def test_certificates_agree_with_an_independent_lp(seed, shape, bounded, load_scale):
    from rpmap.forces.vertex import certify_feasible

    n, m = shape
    P = 4
    J, F = random_case(seed, n, m, P=P, load_scale=load_scale)
    lo = np.full(n, 0.05)
    hi = np.full(n, 2.0) if bounded else np.full(n, np.inf)
    rng = np.random.default_rng(seed)
    S = sign_matrix(n)[rng.choice(2**n, size=min(12, 2**n), replace=False)]
    cert = certify_feasible(J, F, S, lo, hi)
    for k in range(S.shape[0]):
        for p in range(P):
            truth = oracle_feasible(J[p], F[p], S[k], lo, hi)
            # a certificate is never wrong, and on random data it is found whenever feasible
            assert cert[k, p] == truth, (k, p)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    shape=st.sampled_from(FAST_SHAPES),
    bounded=st.booleans(),
)
def test_enumeration_qp_equals_the_qp_solvers(seed, shape, bounded):
    n, m = shape
    P = 5
    J, F = random_case(seed, n, m, P=P, load_scale=0.5)
    lo = np.full(n, 0.05)
    hi = np.full(n, 3.0) if bounded else np.full(n, np.inf)
    rng = np.random.default_rng(seed)
    for s in sign_matrix(n)[rng.choice(2**n, size=min(4, 2**n), replace=False)]:
        fast = distribute_forces(J, F, s, lo, hi)
        slow = distribute_forces(J, F, s, lo, hi, fast=False)
        np.testing.assert_array_equal(fast.status, slow.status)
        ok = fast.status == STATUS_SOLVED
        # the enumeration declines what it cannot verify: only ill-conditioned active sets, whose
        # forces are far beyond the bounds and the load (seeds 95, 248: 4·10³ N against
        # T_min = 0.05 miss the active bound by 7e-9); the solvers take those points
        declined = ok & (fast.solver != "enumeration")
        size = np.max(np.abs(slow.T[declined]), axis=1, initial=0.0)
        assert np.all(size > 1e3 * (lo.max() + np.max(np.abs(F[declined]), axis=1, initial=0.0)))
        # the solvers stop at their own tolerance (~1e-6 relative, before polishing)
        scale = 1 + np.max(np.abs(slow.T[ok]), initial=0.0)
        np.testing.assert_allclose(fast.T[ok], slow.T[ok], rtol=0, atol=5e-5 * scale)
        # the enumeration is the exact optimum: never a larger objective than the solvers', up
        # to what a solver gains by violating its constraints within its tolerance (seed 3132:
        # 5e-9 relative)
        e_fast, e_slow = np.sum(fast.T[ok] ** 2, axis=1), np.sum(slow.T[ok] ** 2, axis=1)
        assert np.all(e_fast <= e_slow * (1 + 1e-7) + 1e-12)


def test_fast_paths_change_no_result(monkeypatch):
    """The whole search and the cycle's forces are the same with the fast paths switched off."""
    import rpmap.forces.vertex as vertex
    from rpmap.forces.cycle import load_cycle
    from rpmap.forces.trajectory import compute_trajectory
    from rpmap.robot import load_robot

    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    robot = load_robot(root / "robots" / "crosshead.yaml")
    cycle = load_cycle(root / "configs" / "crosshead_cycle.yaml", robot.coordinates, robot.angular)
    fast = compute_trajectory(robot, cycle, T_min=0.02)
    monkeypatch.setattr(vertex, "MAX_ACTIVE_SETS", -1)
    slow = compute_trajectory(robot, cycle, T_min=0.02)
    assert fast.search.feasible.tolist() == slow.search.feasible.tolist()
    assert fast.search.chosen == slow.search.chosen
    np.testing.assert_array_equal(fast.status, slow.status)
    np.testing.assert_allclose(fast.T_a, slow.T_a, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(fast.rho, slow.rho, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        fast.search.objective_values, slow.search.objective_values, rtol=1e-7
    )
