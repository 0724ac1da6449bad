"""Anti-backlash feasibility engines against each other and against an independent LP oracle.

The oracle below is written separately from rpmap.feasibility.lp: it solves the problem in the
signed forces t = D(s) T_as with inequality rows, over all 2**n sign vectors (not only the
canonical half), so it also checks the s <=> -s mirroring.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space
from scipy.optimize import linprog

from rpmap.errors import PoseError, RpmapError, SolverError
from rpmap.feasibility import (
    ENGINES,
    MAX_FORCE_RATIO,
    DriveBounds,
    FeasibilityResult,
    LPEngine,
    NullspaceEngine,
    QPEngine,
    make_engine,
)
from rpmap.feasibility.base import verify_infeasibility, verify_point
from rpmap.signs import sign_matrix


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def oracle_good(J: np.ndarray, T_min: np.ndarray, T_max: np.ndarray, s: np.ndarray) -> bool:
    """Is there t with J.T t = 0 and T_min <= s*t <= T_max_eff? (T_max_eff as in the contract)."""
    n = J.shape[0]
    hi = np.where(np.isfinite(T_max), T_max, MAX_FORCE_RATIO * T_min)
    scale = hi.max()
    lo, hi = T_min / scale, hi / scale
    # s_i t_i >= lo_i  <=>  -s_i t_i <= -lo_i ;  s_i t_i <= hi_i
    D = np.diag(s.astype(float))
    A_ub = np.vstack([-D, D])
    b_ub = np.concatenate([-lo, hi])
    norms = np.linalg.norm(J.T, axis=1, keepdims=True)
    A_eq = J.T[norms[:, 0] > 0] / norms[norms[:, 0] > 0]  # unit rows, zero rows dropped
    res = linprog(
        np.zeros(n),
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=A_eq,
        b_eq=np.zeros(A_eq.shape[0]),
        bounds=[(None, None)] * n,
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10},
    )
    if res.status not in (0, 2):
        raise RuntimeError(f"oracle LP undecided: {res.message}")
    return res.status == 0


def oracle_table(J: np.ndarray, bounds: DriveBounds) -> np.ndarray:
    """(P, 2**n) good table by the oracle over every sign vector."""
    signs = sign_matrix(J.shape[1])
    return np.array([[oracle_good(Jp, bounds.T_min, bounds.T_max, s) for s in signs] for Jp in J])


def jacobian_with_null_space(N: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A J⁺ (n, m) whose J⁺ᵀ has exactly the null space spanned by the columns of N (n, r)."""
    basis = null_space(N.T)  # (n, m): orthonormal complement of range(N)
    mix = rng.normal(size=(basis.shape[1], basis.shape[1])) + 3 * np.eye(basis.shape[1])
    return basis @ mix


def random_bounds(n: int, finite: bool, rng: np.random.Generator) -> DriveBounds:
    T_min = rng.uniform(0.5, 1.0, n)
    T_max = T_min * rng.uniform(1.5, 4.0, n) if finite else np.full(n, np.inf)
    return DriveBounds(T_min, T_max)


def assert_all_agree(J: np.ndarray, bounds: DriveBounds, qp: bool = True) -> np.ndarray:
    expected = oracle_table(J, bounds)
    results = [NullspaceEngine().test(J, bounds), LPEngine().test(J, bounds)]
    if qp:
        results.append(QPEngine().test(J, bounds))
    for result in results:
        result.check()
        assert not result.undecided.any(), result.engine
        assert np.array_equal(result.good, expected), result.engine
    return expected


# ---------------------------------------------------------------- random Jacobians


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(3, 6),
    data=st.data(),
    seed=st.integers(0, 2**32 - 1),
    finite=st.booleans(),
)
def test_engines_agree_on_random_jacobians(n, data, seed, finite):
    m = data.draw(st.integers(1, n - 1), label="m")
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(2, n, m))
    assert_all_agree(J, random_bounds(n, finite, rng))


def test_r1_closed_form(rng):
    """r = 1: good exactly for ±sign(N) when max T_min/|N| <= min T_max/|N|."""
    n, m = 4, 3
    J = rng.normal(size=(20, n, m))
    bounds = random_bounds(n, True, rng)
    result = NullspaceEngine().test(J, bounds)
    signs = sign_matrix(n)
    for Jp, good in zip(J, result.good, strict=True):
        N = null_space(Jp.T)[:, 0]
        ok = np.max(bounds.T_min / np.abs(N)) <= np.min(bounds.T_max / np.abs(N))
        expected = np.zeros(2**n, bool)
        if ok:
            expected[np.all(signs == np.sign(N), axis=1)] = True
            expected[np.all(signs == -np.sign(N), axis=1)] = True
        assert np.array_equal(good, expected)
    assert 0 < result.good.any(axis=1).sum() < 20  # both outcomes are exercised


# ---------------------------------------------------------------- degenerate poses


@settings(max_examples=30, deadline=None)
@given(n=st.integers(3, 6), data=st.data(), seed=st.integers(0, 2**32 - 1), tiny=st.booleans())
def test_engines_agree_on_integer_jacobians(n, data, seed, tiny):
    """Entries in {-1, -0.5, 0, 0.5, 1}: exactly parallel, opposite and zero rows are common."""
    m = data.draw(st.integers(1, n - 1), label="m")
    rng = np.random.default_rng(seed)
    J = rng.integers(-2, 3, size=(2, n, m)) * 0.5
    if any(np.linalg.matrix_rank(Jp) == 0 for Jp in J):
        J[:, 0, 0] = 1.0
    bounds = DriveBounds(np.full(n, 1e-6), np.inf) if tiny else random_bounds(n, False, rng)
    assert_all_agree(J, bounds)


@pytest.mark.parametrize(("small", "good"), [(3e-6, True), (5e-7, False)])
def test_force_ratio_limit(small, good):
    """r = 1, N ∝ (1, 1, 1, small): s = ++++ needs the force ratio 1/small (limit 1e6)."""
    N = np.array([[1.0], [1.0], [1.0], [small]])
    J = jacobian_with_null_space(N, np.random.default_rng(2))[None]
    bounds = DriveBounds(np.full(4, 1e-6), np.inf)
    expected = assert_all_agree(J, bounds)
    assert expected[0, 0] == good and expected.sum() == (2 if good else 0)


@pytest.mark.parametrize("finite", [False, True])
@pytest.mark.parametrize("T_min", [1e-6, 1.0])
def test_symmetric_point_robot_at_centre(T_min, finite):
    """J⁺ rows at 45°, 135°, 225°, 315°: N has two pairs of exactly parallel rows."""
    angles = np.deg2rad([45.0, 135.0, 225.0, 315.0])
    J = np.stack([np.cos(angles), np.sin(angles)], axis=1)[None]
    bounds = DriveBounds(np.full(4, T_min), np.full(4, 3 * T_min) if finite else np.inf)
    expected = assert_all_agree(J, bounds)
    # opposite drives must pull the same way: s0 = s2 and s1 = s3
    signs = sign_matrix(4)
    assert np.array_equal(expected[0], (signs[:, 0] == signs[:, 2]) & (signs[:, 1] == signs[:, 3]))


def test_symmetric_point_robot_generic_angles():
    """Pairs of exactly opposite rows at angles with inexact cos/sin (30°, 120°, 210°, 300°)."""
    angles = np.deg2rad([30.0, 120.0, 210.0, 300.0])
    J = np.stack([np.cos(angles), np.sin(angles)], axis=1)[None]
    assert_all_agree(J, DriveBounds(np.full(4, 1e-6), np.inf))


def test_ratio_bound_rejects_sliver():
    """Nearly parallel rows of N: a chamber of width ~1e-7 needs a force ratio ~1e7 > 1e6."""
    N = np.array([[1.0, 0.0], [1.0, 1e-7], [0.0, 1.0], [-1.0, 1.0]])
    J = jacobian_with_null_space(N, np.random.default_rng(1))[None]
    bounds = DriveBounds(np.full(4, 1e-6), np.inf)
    expected = assert_all_agree(J, bounds)
    # the same chamber becomes good once the allowed ratio is large enough
    N[1, 1] = 1e-4
    J = jacobian_with_null_space(N, np.random.default_rng(1))[None]
    wide = assert_all_agree(J, bounds)
    assert wide.sum() > expected.sum()


@pytest.mark.parametrize("finite", [False, True])
@pytest.mark.parametrize(
    "structure",
    ["equal", "opposite", "scaled", "zero", "two_zero", "equal_r3", "zero_r3", "equal_r1"],
)
def test_degenerate_null_spaces(structure, finite):
    rng = np.random.default_rng(zlib.crc32(structure.encode()))
    if structure.endswith("r3"):
        n, r = 6, 3
    elif structure.endswith("r1"):
        n, r = 4, 1
    else:
        n, r = 5, 2
    for _ in range(3):
        N = rng.normal(size=(n, r))
        if structure.startswith("equal"):
            N[1] = N[0]
        elif structure == "opposite":
            N[1] = -N[0]
        elif structure == "scaled":
            N[1] = 2.5 * N[0]
        elif structure.startswith("zero"):
            N[0] = 0.0
        elif structure == "two_zero":
            N[0] = 0.0
            N[3] = 0.0
        J = jacobian_with_null_space(N, rng)[None]
        bounds = random_bounds(n, finite, rng)
        expected = assert_all_agree(J, bounds)
        if structure.startswith("zero") or structure == "two_zero":
            assert not expected.any()  # a drive with T ≡ 0 in the null space can't be preloaded


def test_zero_row_of_null_space_from_independent_drive():
    """Drive 0's row of J⁺ is independent of the others, so T_0 = 0 for any T in null(J⁺ᵀ)."""
    J = np.array([[[1.0, 0.0], [0.0, 1.0], [0.0, 2.0]], [[1.0, 0.3], [0.0, 1.0], [0.0, -2.0]]])
    for finite in (False, True):
        bounds = DriveBounds(np.full(3, 1e-6), np.full(3, 1.0) if finite else np.inf)
        expected = assert_all_agree(J, bounds)
        assert not expected.any()


def test_rank_deficient_jacobian():
    """J⁺ of rank 1 < m: the null space is larger than n - m; engines still agree."""
    rng = np.random.default_rng(5)
    v = rng.normal(size=(4, 1))
    J = np.concatenate([v, 2 * v], axis=1)[None]  # (1, 4, 2), rank 1
    expected = assert_all_agree(J, random_bounds(4, True, rng))
    assert expected.sum() > 2


def telescopic_square_jacobians(n_grid: int) -> np.ndarray:
    """J⁺ of a point platform pulled by 4 telescopic drives from the corners of the unit square,
    on a regular grid through the centre and the symmetry lines: J⁺ row k = unit(X - B_k)."""
    base = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    axis = np.linspace(0.1, 0.9, n_grid)
    X = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    d = X[:, None, :] - base[None]
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def test_regular_grid_of_symmetric_robot():
    """Grid points on the diagonals and midlines give exactly parallel rows of N (T_min = 1e-6)."""
    J = telescopic_square_jacobians(7)
    bounds = DriveBounds(np.full(4, 1e-6), np.inf)
    expected = oracle_table(J, bounds)
    for engine in (NullspaceEngine(), LPEngine()):
        result = engine.test(J, bounds)
        assert not result.undecided.any()
        assert np.array_equal(result.good, expected), engine.name
    centre = 24  # (0.5, 0.5): opposite drives must pull the same way
    signs = sign_matrix(4)
    assert np.array_equal(
        expected[centre], (signs[:, 0] == signs[:, 2]) & (signs[:, 1] == signs[:, 3])
    )


# ---------------------------------------------------------------- undecided handling


def test_lp_iteration_limit_is_retried(rng):
    J = rng.normal(size=(3, 5, 3))
    bounds = random_bounds(5, False, rng)
    truth = NullspaceEngine().test(J, bounds).good
    limited = {"maxiter": 1, "presolve": False}
    result = LPEngine(solver="highs-ds", options=limited).test(J, bounds)
    assert result.n_retries > 0
    assert not result.undecided.any()
    assert np.array_equal(result.good, truth)


def test_lp_still_undecided_is_never_no(rng):
    J = rng.normal(size=(3, 5, 3))
    bounds = random_bounds(5, False, rng)
    truth = NullspaceEngine().test(J, bounds).good
    limited = {"maxiter": 1, "presolve": False}
    result = LPEngine(solver="highs-ds", options=limited, retry_options=limited).test(J, bounds)
    result.check()
    assert result.undecided.any()
    assert not (result.good & ~truth).any()  # never a false yes
    assert not (truth & ~result.good & ~result.undecided).any()  # never a false no


def test_osqp_iteration_limit_is_undecided(rng):
    J = rng.normal(size=(3, 5, 3))
    bounds = random_bounds(5, False, rng)
    truth = NullspaceEngine().test(J, bounds).good
    limited = {"max_iter": 1}
    result = QPEngine("osqp", settings=limited, fallback="osqp", fallback_settings=limited).test(
        J, bounds
    )
    result.check()
    assert result.undecided[truth].all()  # feasible problems stopped after 1 iteration
    assert not (truth & ~result.good & ~result.undecided).any()
    retried = QPEngine("osqp", settings=limited).test(J, bounds)  # fallback clarabel
    assert retried.n_retries > 0 and not retried.undecided.any()
    assert np.array_equal(retried.good, truth)


def test_osqp_default_settings_octapod_like(rng):
    """n = 8, m = 6 (octapod-like), T_min = 1e-6, no T_max: osqp alone is not trusted."""
    J = rng.normal(size=(2, 8, 6))
    bounds = DriveBounds(np.full(8, 1e-6), np.inf)
    truth = NullspaceEngine().test(J, bounds).good
    result = QPEngine("osqp").test(J, bounds)
    assert result.n_retries > 0 and not result.undecided.any()
    assert np.array_equal(result.good, truth)
    alone = QPEngine("osqp", fallback="osqp").test(J, bounds)
    assert not (truth & ~alone.good & ~alone.undecided).any()


@pytest.mark.parametrize("solver", ["clarabel", "highs", "daqp"])
def test_other_qp_solvers(solver, rng):
    J = rng.normal(size=(2, 5, 3))
    bounds = random_bounds(5, True, rng)
    truth = NullspaceEngine().test(J, bounds).good
    result = QPEngine(solver).test(J, bounds)
    assert not result.undecided.any()
    assert np.array_equal(result.good, truth)


# ---------------------------------------------------------------- larger robots


def test_sixteen_drives(rng):
    n, m = 16, 14
    J = rng.normal(size=(3, n, m))
    bounds = DriveBounds(np.full(n, 1e-6), np.inf)
    result = NullspaceEngine().test(J, bounds)
    result.check()
    signs = sign_matrix(n)
    for Jp, good in zip(J, result.good, strict=True):
        assert 0 < good.sum() <= 2 * 2 * (1 + (n - 1))  # at most 2n chambers for r = 2
        sample = np.concatenate([np.flatnonzero(good), rng.choice(2**n, 40, replace=False)])
        for k in sample:
            assert oracle_good(Jp, bounds.T_min, bounds.T_max, signs[k]) == good[k]


# ---------------------------------------------------------------- interface and errors


@pytest.mark.parametrize("name", ["nullspace", "lp", "qp"])
def test_declared_protocol_of_every_engine(name, rng):
    """What the runner and the CLI use: the bit-packed answers equal test()'s tables (bit k of a
    row is sign vector k, written out here bit by bit), settings are JSON provenance, the cost
    figures follow the solves per pose."""
    import json

    engine = make_engine(name)
    n, m = 4, 2
    J = np.stack([jacobian_with_null_space(rng.normal(size=(n, n - m)), rng) for _ in range(6)])
    bounds = random_bounds(n, True, rng)
    result = engine.test(J, bounds)
    for compiled in (True, False):
        good_bits, undecided_bits = engine.test_bits(J, bounds, compiled=compiled)
        assert good_bits.shape == undecided_bits.shape == (6, 2) and good_bits.dtype == np.uint8
        for k in range(2**n):
            bit = lambda packed, k=k: (packed[:, k // 8] >> (k % 8)) & 1 == 1  # noqa: E731
            assert np.array_equal(bit(good_bits), result.good[:, k] & ~result.undecided[:, k])
            assert np.array_equal(bit(undecided_bits), result.undecided[:, k])
    assert engine.name == name and isinstance(engine.solver, str)
    assert json.loads(json.dumps(engine.settings())) == engine.settings()
    assert engine.max_force_ratio == MAX_FORCE_RATIO
    solves = engine.solves_per_pose(n)
    assert solves == (0 if name == "nullspace" else 2 ** (n - 1))
    assert engine.runs_in_threads(n, m) == (name == "nullspace")
    assert 0 < engine.seconds_per_pose(n, m) <= engine.seconds_per_pose(n, m, compiled=False)
    if solves:
        assert engine.seconds_per_pose(n + 1, m) == pytest.approx(2 * engine.seconds_per_pose(n, m))


def test_interface_and_errors(rng):
    assert set(ENGINES) == {"nullspace", "lp", "qp"}
    assert make_engine("nullspace").name == "nullspace"
    assert make_engine("qp", "clarabel").solver == "clarabel"
    for name in ENGINES:
        engine = make_engine(name)
        assert isinstance(engine.solver, str) and engine.settings()["MAX_FORCE_RATIO"] == 1e6
    with pytest.raises(SolverError):
        make_engine("simplex")
    with pytest.raises(SolverError):
        make_engine("nullspace", "piqp")
    with pytest.raises(SolverError, match="pip install"):
        QPEngine("quadprog" if "quadprog" not in _installed() else "no_such_solver")
    with pytest.raises(SolverError):
        LPEngine("simplex")
    bounds = DriveBounds(np.ones(4), np.inf)
    J = rng.normal(size=(2, 4, 2))
    J[1, 0, 0] = np.nan
    for engine in (NullspaceEngine(), LPEngine(), QPEngine()):
        with pytest.raises(PoseError, match="mask"):
            engine.test(J, bounds)
        with pytest.raises(PoseError):
            engine.test(J[:, :3], bounds)
    empty = NullspaceEngine().test(np.zeros((0, 4, 2)), bounds)
    assert empty.good.shape == (0, 16)
    for T_min, T_max in [
        ([0, 1], [1, 1]),
        ([1, 1], [0.5, 2]),
        ([1, 1], [2, 2, 2]),
        ([1, np.nan], 2),
    ]:
        with pytest.raises(RpmapError):
            DriveBounds(np.array(T_min, float), np.array(T_max, float))
    bounds = DriveBounds(np.array([1e-6, 2.0]), np.array([np.inf, 3.0]))
    assert np.allclose(bounds.T_max_eff, [1.0, 3.0])


def test_result_check_detects_asymmetry():
    good = np.zeros((1, 4), bool)
    good[0, 0] = True
    with pytest.raises(RpmapError):
        FeasibilityResult(good=good, undecided=np.zeros_like(good), engine="x").check()


def test_verification_helpers():
    """The point check and the Farkas check on the symmetric point robot (A = J⁺ᵀ D(s))."""
    angles = np.deg2rad([45.0, 135.0, 225.0, 315.0])
    J = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    lo, hi = np.full(4, 1e-6), np.ones(4)
    A_good = J.T  # s = ++++
    assert verify_point(A_good, np.full(4, 0.5), lo, hi)
    assert not verify_point(A_good, np.array([0.5, 0.5, 0.5, 0.4]), lo, hi)
    assert not verify_point(A_good, np.full(4, 1e-7), lo, hi)
    assert not verify_point(A_good, None, lo, hi)
    A_bad = J.T * np.array([1.0, 1.0, -1.0, 1.0])  # s0 != s2: infeasible
    y = np.array([np.cos(angles[0]), np.sin(angles[0])])  # c = A_bad.T y = (1, 0, 1, 0) > 0
    assert verify_infeasibility(A_bad, y, lo, hi)
    assert verify_infeasibility(A_bad, -y, lo, hi)
    assert not verify_infeasibility(A_good, np.array([1.0, 0.0]), lo, hi)
    assert not verify_infeasibility(A_bad, None, lo, hi)


def _installed():
    import qpsolvers

    return qpsolvers.available_solvers
