"""The real-time force distributor against independent oracles: piqp and clarabel (qpsolvers),
an independent KKT check, scipy's HiGHS LP for the least violation, numpy's pinv/lstsq for the
minimum norm, and rpmap.forces.distribution on the shipped robots' cycles."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from qpsolvers import Problem, solve_problem
from scipy.optimize import linprog, lsq_linear

from rpmap.control import Distribution, ForceDistributor, _kernels, min_norm_forces
from rpmap.errors import PoseError
from rpmap.feasibility import MAX_FORCE_RATIO
from rpmap.forces.cycle import load_cycle
from rpmap.forces.distribution import (
    BOUND_TOL,
    EQUILIBRIUM_TOL,
    STATUS_SOLVED,
    distribute_forces,
)
from rpmap.forces.trajectory import compute_trajectory
from rpmap.io import read_map
from rpmap.robot import load_robot
from rpmap.signs import sign_string, sign_vector
from tests.conftest import ROOT

SHAPES = [(3, 2), (4, 2), (4, 3), (8, 6), (6, 3)]
#: Agreement of T with the oracles, relative to the force scale of the case.
T_RTOL = 1e-8
#: A bound counts as active for the KKT check and the oracle polish within this (relative).
ACTIVE_RTOL = 1e-7


def stand_in(n: int, m: int, lo, hi) -> SimpleNamespace:
    """What ForceDistributor reads of a robot, for random J⁺ given directly."""
    names = tuple(f"q{i}" for i in range(m))
    return SimpleNamespace(n=n, m=m, T_min=lo, T_max=hi, coordinates=names)


def random_case(seed: int, shape: tuple[int, int], feasible: bool, unbounded: bool):
    """J⁺ (n, m), s, bounds and F_X; feasible: F_X = J⁺ᵀT with D(s)T strictly inside the bounds."""
    rng = np.random.default_rng(seed)
    n, m = shape
    J = rng.normal(size=(n, m)) * rng.uniform(0.1, 10.0)
    s = rng.choice([-1, 1], size=n)
    lo = rng.uniform(0.01, 1.0, size=n)
    hi = np.full(n, np.inf) if unbounded else lo + rng.uniform(0.1, 10.0, size=n)
    if feasible:
        T_as = rng.uniform(lo, np.where(np.isfinite(hi), hi, lo + 5.0))
        F = J.T @ (s * T_as)
    else:
        F = rng.normal(size=m) * rng.uniform(1.0, 50.0)
    return J, s, lo, hi, F


def qp_oracle(J, F, s, lo, hi, solver: str) -> np.ndarray | None:
    """min TᵀT, J⁺ᵀT = F, lo ≤ D(s)T ≤ hi by a general QP solver (in T_as = D(s)T)."""
    n = J.shape[0]
    A = J.T * s
    P = np.eye(n)
    options = {"eps_abs": 1e-12, "eps_rel": 1e-12}
    if solver == "clarabel":
        P, A = sp.csc_matrix(P), sp.csc_matrix(A)
        options = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12}
    upper = np.where(np.isfinite(hi), hi, 1e30)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solve_problem(Problem(P, np.zeros(n), None, None, A, F, lo, upper), solver=solver,
                            **options)
    return s * sol.x if sol.found else None


def polish(J, F, s, lo, hi, T):
    """The exact optimum on the oracle's active set: its active bounds fixed, min-norm rest."""
    scale = max(np.abs(T).max(), lo.max(), np.max(hi[np.isfinite(hi)], initial=0.0))
    sT = s * T
    at_lo = sT <= lo + ACTIVE_RTOL * scale
    at_hi = np.isfinite(hi) & (sT >= np.where(np.isfinite(hi), hi, 0) - ACTIVE_RTOL * scale)
    fixed = at_lo | at_hi
    x = T.copy()
    x[at_lo] = s[at_lo] * lo[at_lo]
    x[at_hi] = s[at_hi] * hi[at_hi]
    free = ~fixed
    if free.any():
        rhs = F - J[fixed].T @ x[fixed]
        x[free] = np.linalg.lstsq(J[free].T, rhs, rcond=None)[0]
    return x


def kkt_holds(J, F, s, lo, hi, T) -> bool:
    """Independent optimality proof: T = J⁺μ + D(s)(λ − ν) with λ, ν ≥ 0 on the active bounds
    (bounded least squares: the multipliers of a dependent active set are not unique)."""
    n, m = J.shape
    scale = max(np.abs(T).max(), lo.max(), np.max(hi[np.isfinite(hi)], initial=0.0))
    sT = s * T
    at_lo = np.flatnonzero(sT <= lo + ACTIVE_RTOL * scale)
    top = np.where(np.isfinite(hi), hi, 0)
    at_hi = np.flatnonzero(np.isfinite(hi) & (sT >= top - ACTIVE_RTOL * scale))
    unit = np.eye(n)
    cols = [J] + [s[i] * unit[:, [i]] for i in at_lo] + [-s[i] * unit[:, [i]] for i in at_hi]
    M = np.hstack(cols)
    lower = np.r_[np.full(m, -np.inf), np.zeros(M.shape[1] - m)]  # μ free, λ, ν ≥ 0
    fit = lsq_linear(M, T, bounds=(lower, np.full(M.shape[1], np.inf)), method="bvls", tol=1e-14)
    return bool(np.abs(M @ fit.x - T).max() <= 1e-8 * scale)


def least_violation(J, F, s, lo, hi) -> float:
    """Independent LP (HiGHS) over T and t: min t, J⁺ᵀT = F, lo − t ≤ D(s)T ≤ hi + t, t ≥ 0."""
    n, m = J.shape
    rows, rhs = [], []
    for i in range(n):
        row = np.zeros(n + 1)
        row[i], row[-1] = -s[i], -1.0
        rows.append(row)
        rhs.append(-lo[i])
        if np.isfinite(hi[i]):
            row = np.zeros(n + 1)
            row[i], row[-1] = s[i], -1.0
            rows.append(row)
            rhs.append(hi[i])
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=np.array(rows), b_ub=rhs,
                  A_eq=np.c_[J.T, np.zeros(m)], b_eq=F,
                  bounds=[(None, None)] * n + [(0, None)], method="highs")
    assert res.status == 0
    return float(res.fun)


def solve(J, F, s, lo, hi) -> Distribution:
    n, m = J.shape
    return ForceDistributor(stand_in(n, m, lo, hi), s).distribute(F, jacobian=J)


def force_scale(T, lo, hi):
    return max(np.abs(T).max(), lo.max(), np.max(hi[np.isfinite(hi)], initial=0.0))


def test_tolerances_agree_with_the_kernel():
    assert _kernels.EQUILIBRIUM_TOL == EQUILIBRIUM_TOL
    assert _kernels.BOUND_TOL == BOUND_TOL


@settings(max_examples=150, deadline=None)
@given(shape=st.sampled_from(SHAPES), seed=st.integers(0, 2**32 - 1), unbounded=st.booleans())
def test_feasible_requests_match_piqp_and_clarabel(shape, seed, unbounded):
    J, s, lo, hi, F = random_case(seed, shape, feasible=True, unbounded=unbounded)
    d = solve(J, F, s, lo, hi)
    assert d.ok and d.violation == 0.0
    scale = force_scale(d.T, lo, hi)
    assert np.abs(J.T @ d.T - F).max() <= 1e-12 * max(np.abs(J).max() * scale, 1.0)
    assert np.all(s * d.T >= lo - BOUND_TOL * (1 + lo))
    assert np.all(s * d.T <= hi + BOUND_TOL * (1 + hi))
    assert kkt_holds(J, F, s, lo, hi, d.T)
    for solver in ("piqp", "clarabel"):
        T = qp_oracle(J, F, s, lo, hi, solver)
        assert T is not None, solver
        assert np.abs(T - d.T).max() <= 1e-6 * scale, solver  # the solver's own accuracy
        exact = polish(J, F, s, lo, hi, T)
        assert np.abs(exact - d.T).max() <= T_RTOL * scale, solver


@settings(max_examples=150, deadline=None)
@given(shape=st.sampled_from(SHAPES), seed=st.integers(0, 2**32 - 1), unbounded=st.booleans())
def test_any_request_is_optimal_or_least_violating(shape, seed, unbounded):
    J, s, lo, hi, F = random_case(seed, shape, feasible=False, unbounded=unbounded)
    d = solve(J, F, s, lo, hi)  # never raises
    scale = force_scale(d.T, lo, hi)
    assert np.abs(J.T @ d.T - F).max() <= 1e-11 * max(np.abs(J).max() * scale, np.abs(F).max())
    t_least = least_violation(J, F, s, lo, hi)
    if d.ok:
        assert d.violation == 0.0
        assert t_least <= 1e-7 * scale
        assert kkt_holds(J, F, s, lo, hi, d.T)
    else:
        assert d.violation >= 0.0
        assert d.violation == pytest.approx(t_least, rel=1e-6, abs=1e-8 * scale)
        sT = s * d.T
        assert np.max(np.maximum(lo - sT, sT - hi)) == pytest.approx(d.violation, abs=1e-12 * scale)
        # least norm at that violation: KKT of the QP with every bound widened by it
        v = d.violation
        assert kkt_holds(J, F, s, lo - v, hi + v, d.T)


def test_infeasible_requests_occur_and_are_reported():
    outcomes = []
    for seed in range(60):
        J, s, lo, hi, F = random_case(seed, SHAPES[seed % 5], feasible=False, unbounded=False)
        d = solve(J, F, s, lo, hi)
        outcomes.append(d.ok)
        if not d.ok:
            assert d.violation > 0 and np.all(np.isfinite(d.T))
    assert 10 < outcomes.count(False) < 60  # both outcomes are exercised


@pytest.mark.parametrize("shape", SHAPES)
def test_warm_start_gives_the_cold_answer_along_a_path(shape):
    rng = np.random.default_rng(3)
    n, m = shape
    J0, J1 = rng.normal(size=(2, n, m))
    s = rng.choice([-1, 1], size=n)
    lo = np.full(n, 0.1)
    hi = np.full(n, 4.0)
    T_as = rng.uniform(0.5, 3.0, size=n)
    F0 = J0.T @ (s * T_as)
    warm = ForceDistributor(stand_in(n, m, lo, hi), s)
    ok = []
    for t in np.linspace(0.0, 1.0, 200):
        J = (1 - t) * J0 + t * J1
        F = F0 * (1 + 0.5 * np.sin(6 * t))
        d = warm.distribute(F, jacobian=J)
        cold = ForceDistributor(stand_in(n, m, lo, hi), s).distribute(F, jacobian=J)
        scale = force_scale(cold.T, lo, hi)
        assert d.ok == cold.ok
        assert np.abs(d.T - cold.T).max() <= 1e-10 * scale
        assert d.violation == pytest.approx(cold.violation, rel=1e-9, abs=1e-12 * scale)
        ok.append(d.ok)
    batch = ForceDistributor(stand_in(n, m, lo, hi), s).distribute(
        np.array([F0 * (1 + 0.5 * np.sin(6 * t)) for t in np.linspace(0, 1, 200)]),
        jacobian=np.array([(1 - t) * J0 + t * J1 for t in np.linspace(0, 1, 200)]),
    )
    assert batch.ok.tolist() == ok


def test_min_norm_equals_pinv_and_lstsq():
    rng = np.random.default_rng(4)
    for n, m in SHAPES:
        J = rng.normal(size=(n, m))
        F = rng.normal(size=m)
        T = min_norm_forces(J, F)
        assert np.allclose(T, np.linalg.pinv(J.T) @ F, rtol=0, atol=1e-12 * np.abs(T).max())
        lstsq = np.linalg.lstsq(J.T, F, rcond=None)[0]
        assert np.allclose(T, lstsq, rtol=0, atol=1e-12 * np.abs(T).max())
        d = ForceDistributor(stand_in(n, m, np.ones(n), np.ones(n)), None).distribute(F, jacobian=J)
        assert d.ok and np.array_equal(d.T, T)  # no bounds applied (T_max = 1 is ignored)
        Js = rng.normal(size=(5, n, m))
        Fs = rng.normal(size=(5, m))
        expected = np.array([np.linalg.pinv(a.T) @ b for a, b in zip(Js, Fs)])
        assert np.allclose(min_norm_forces(Js, Fs), expected, rtol=0, atol=1e-11)


def test_singular_and_non_finite_inputs_give_nan_not_an_exception():
    lo, hi = np.full(4, 0.1), np.full(4, 10.0)
    fd = ForceDistributor(stand_in(4, 2, lo, hi), "+-+-")
    J = np.array([[1.0, 2.0], [2.0, 4.0], [-1.0, -2.0], [3.0, 6.0]])  # rank 1
    cases = ((J, [1.0, 0.0]), (np.full((4, 2), np.nan), [1.0, 0.0]), (J + np.eye(4, 2), [np.inf, 0]))
    for jac, F in cases:
        d = fd.distribute(F, jacobian=jac)
        assert not d.ok and d.violation == np.inf and np.all(np.isnan(d.T))
    assert np.all(np.isnan(min_norm_forces(J, [1.0, 0.0])))


def test_bad_shapes_and_arguments_are_errors():
    lo, hi = np.full(4, 0.1), np.full(4, 10.0)
    robot = stand_in(4, 2, lo, hi)
    fd = ForceDistributor(robot, 5)
    assert sign_string(fd.sign_index, 4) == "+-+-"
    with pytest.raises(PoseError):
        fd.distribute([1.0, 2.0, 3.0], jacobian=np.ones((4, 2)))
    with pytest.raises(PoseError):
        fd.distribute([1.0, 2.0])
    with pytest.raises(PoseError):
        fd.distribute(np.ones((3, 2)), jacobian=np.ones((2, 4, 2)))
    with pytest.raises(PoseError):
        ForceDistributor(robot, "+-+")
    with pytest.raises(PoseError):
        ForceDistributor(robot, [1, 0, 1, -1])
    with pytest.raises(PoseError):
        ForceDistributor(robot, "+-+-", T_min=5.0, T_max=1.0)


CYCLES = [
    ("planar_4rr.yaml", "circle_3rr.yaml"),
    ("crosshead.yaml", "crosshead_cycle.yaml"),
    ("octapod.yaml", "octapod_cycle.yaml"),
]


@pytest.mark.parametrize(("robot_file", "cycle_file"), CYCLES, ids=[c[0] for c in CYCLES])
def test_shipped_robots_match_the_cycle_distribution(robot_file, cycle_file):
    robot = load_robot(ROOT / "robots" / robot_file)
    cycle = load_cycle(ROOT / "configs" / cycle_file, robot.coordinates, robot.angular)
    result = compute_trajectory(robot, cycle)
    feasible = [int(k) for k in result.search.feasible][:4]
    assert feasible, "the cycle has a sign vector that serves it"
    for k in feasible:
        reference = distribute_forces(result.jacobian, result.F_X, sign_vector(k, robot.n),
                                      robot.T_min, robot.T_max)
        solved = reference.status == STATUS_SOLVED
        fd = ForceDistributor(robot, sign_string(k, robot.n))
        by_pose = fd.distribute(result.F_X, pose=cycle.X)
        one_by_one = [fd.distribute(F, pose=X) for F, X in zip(result.F_X, cycle.X)]
        by_jacobian = fd.distribute(result.F_X, jacobian=result.jacobian)
        scale = max(np.abs(reference.T[solved]).max(), robot.T_min.max())
        assert by_pose.ok[solved].all()
        assert np.abs(by_pose.T[solved] - reference.T[solved]).max() <= 1e-7 * scale
        assert np.abs(by_pose.T - by_jacobian.T).max() <= 1e-9 * scale
        assert np.abs(np.array([d.T for d in one_by_one]) - by_pose.T).max() <= 1e-10 * scale
        assert [d.ok for d in one_by_one] == by_pose.ok.tolist()


def test_unreachable_pose_gives_nan():
    robot = load_robot(ROOT / "robots" / "planar_4rr.yaml")
    d = ForceDistributor(robot, "+-+-").distribute([1.0, 0.0], pose=[5.0, 5.0])
    assert not d.ok and d.violation == np.inf and np.all(np.isnan(d.T))


def test_later_calls_at_one_pose_answer_as_the_first():
    """After its first call at a pose a distributor takes a shorter way for one pose and one load
    (rpmap.control.distributor): its answers, unreachable poses and strided inputs included, are
    those of a fresh distributor's first call, with the same types."""
    robot = load_robot(ROOT / "robots" / "planar_4rr.yaml")
    fd = ForceDistributor(robot, "+-+-")
    fd.distribute([0.0, 0.0], pose=[0.25, 0.25])
    rows = np.array([[0.25, 0.2, 9.0], [0.3, 0.25, 9.0], [5.0, 5.0, 9.0], [0.2, 0.3, 9.0]])
    loads = np.array([[1.0, -2.0, 7.0], [0.5, 0.5, 7.0], [1.0, 0.0, 7.0], [-3.0, 1.0, 7.0]])
    for X, F in zip(rows[:, :2], loads[::1, ::2]):  # strided F (every other column)
        fresh = ForceDistributor(robot, "+-+-").distribute(F, pose=X.copy())
        later = fd.distribute(F, pose=X)
        fd.reset()
        assert type(later.ok) is bool and type(later.violation) is float
        assert later.T.shape == (4,) and later.ok == fresh.ok
        np.testing.assert_array_equal(later.T, fresh.T)  # NaN at the unreachable pose
        assert later.violation == fresh.violation
    assert np.isnan(fd.distribute(loads[2, :2], pose=rows[2, :2]).T).all()
    batch = fd.distribute([1.0, 0.0], pose=rows[:, :2])  # a batch after the short way
    assert batch.T.shape == (4, 4) and batch.ok.tolist() == [True, True, False, True]
    J = fd.jacobian_at(rows[:, :2])  # and the same with J⁺ given (NaN rows: unreachable)
    for Jp, F in zip(np.asfortranarray(J), loads[:, ::2]):
        fresh = ForceDistributor(robot, "+-+-").distribute(F, jacobian=Jp.copy())
        later = fd.distribute(F, jacobian=Jp)
        fd.reset()
        assert type(later.ok) is bool and type(later.violation) is float
        assert later.ok == fresh.ok and later.violation == fresh.violation
        np.testing.assert_array_equal(later.T, fresh.T)


@pytest.mark.parametrize(
    "name", ["planar_3rr", "planar_4rr", "crosshead", "sliding_star", "sliding_delta", "octapod"]
)
def test_zero_load_is_feasible_exactly_where_the_maps_say_good(name):
    """With F_X = 0 the QP is feasible iff s is good (4.2.21 with the map's bounds): the stored
    regression maps are the oracle, on every tested grid pose and every sign vector."""
    robot = load_robot(ROOT / "robots" / f"{name}.yaml")
    mf = read_map(ROOT / "tests" / "maps" / f"{name}.areas.h5")
    tested = (mf.reachable & ~mf.singular).reshape(-1)
    X = robot.from_file_units(mf.poses_file_units())[tested]
    J = ForceDistributor(robot, None).jacobian_at(X)
    good = np.unpackbits(mf.good_bits[tested], axis=1, bitorder="little")[:, : mf.n_signs]
    T_max = np.where(np.isfinite(robot.T_max), robot.T_max, MAX_FORCE_RATIO * robot.T_min)
    for k in range(mf.n_signs):
        d = ForceDistributor(robot, k, T_max=T_max).distribute(np.zeros(robot.m), jacobian=J)
        assert np.array_equal(d.ok, good[:, k].astype(bool)), sign_string(k, robot.n)
        assert np.all(d.violation[~d.ok] > 0)
