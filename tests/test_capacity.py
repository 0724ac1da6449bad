"""Anti-backlash load capacity (rpmap.capacity) against independent oracles.

Oracles: the convex hull (scipy.spatial.ConvexHull / qhull) of the 2**n images of the corners of
the force box — its facet equations give the signed facet distances directly, without any facet
enumeration of ours; membership and ray LPs with scipy.optimize.linprog (HiGHS); the feasibility
engines of rpmap.feasibility for the sign of the margin at no load.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from rpmap.capacity import (
    LoadSet,
    best_signs,
    capacity_for_chunk,
    capacity_margin,
    evaluate_capacity,
    facet_normals,
    margin_unit,
)
from rpmap.errors import PoseError, RpmapError
from rpmap.feasibility import ENGINES, MAX_FORCE_RATIO, DriveBounds
from rpmap.signs import sign_matrix

ROOT = Path(__file__).resolve().parent.parent
PLANAR_3RR = ROOT / "robots" / "planar_3rr.yaml"

# the hull oracle is exact up to rounding; the margins are O(1) in these tests
HULL_ATOL = 1e-9
# HiGHS's primal feasibility tolerance is 1e-7 (relative to O(1) data here)
LP_ATOL = 1e-6


def hull_margin(J, s, T_min, T_max, F, weights=None):
    """-max over the qhull facets of (normal·F + offset): the hyperplane-shifting margin."""
    m = J.shape[1]
    w = np.ones(m) if weights is None else np.asarray(weights, float)
    G = (J * s[:, None]).T * w[:, None]  # (m, n) weighted generators
    corners = np.array(list(itertools.product(*zip(T_min, T_max, strict=True))))
    hull = ConvexHull(corners @ G.T)
    eq = hull.equations
    return float(-(eq[:, :m] @ (w * F) + eq[:, m]).max()), eq


def in_zonotope(G, T_min, T_max, point):
    """LP: exists T_min <= T <= T_max with G T = point?"""
    res = linprog(
        np.zeros(G.shape[1]),
        A_eq=G,
        b_eq=point,
        bounds=list(zip(T_min, T_max, strict=True)),
        method="highs",
    )
    return res.status == 0


def ray_length(G, T_min, T_max, F, e):
    """LP: max r with F + r e in W (variables T, r)."""
    n = G.shape[1]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_eq = np.hstack([G, -e[:, None]])
    res = linprog(
        c, A_eq=A_eq, b_eq=F, bounds=[*zip(T_min, T_max, strict=True), (None, None)], method="highs"
    )
    assert res.status == 0
    return float(res.x[-1])


def random_case(rng, n, m, finite=True):
    J = rng.normal(size=(n, m))
    T_min = rng.uniform(0.05, 0.5, n)
    T_max = T_min + rng.uniform(0.5, 2.0, n) if finite else np.full(n, np.inf)
    return J, T_min, T_max


# ---------------------------------------------------------------- exactness against qhull


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    nm=st.sampled_from([(3, 2), (4, 2), (6, 2), (4, 3), (5, 3), (6, 3), (5, 4), (6, 4)]),
    method=st.sampled_from(["primal", "dual", "auto"]),
)
def test_margin_equals_convex_hull_oracle(seed, nm, method):
    rng = np.random.default_rng(seed)
    n, m = nm
    J, T_min, T_max = random_case(rng, n, m)
    signs = sign_matrix(n)
    # loads near the zonotopes (inside and outside), one per pose
    F = rng.normal(size=m) * 0.5
    margin = capacity_margin(J[None], signs, T_min, T_max, F, facet_method=method)
    assert margin.shape == (1, 2**n)
    for k, s in enumerate(signs):
        expected, _ = hull_margin(J, s.astype(float), T_min, T_max, F)
        assert abs(margin[0, k] - expected) <= HULL_ATOL


def test_margin_vectorised_over_poses_and_loads(rng):
    n, m, P = 5, 3, 7
    J = rng.normal(size=(P, n, m))
    T_min = rng.uniform(0.05, 0.5, n)
    T_max = T_min + 1.5
    F = rng.normal(size=(P, m))
    signs = sign_matrix(n)[[0, 3, 9, 17]]
    margin = capacity_margin(J, signs, T_min, T_max, F)
    for p in range(P):
        one = capacity_margin(J[p : p + 1], signs, T_min, T_max, F[p])
        np.testing.assert_allclose(margin[p], one[0], rtol=0, atol=1e-13)
        for k, s in enumerate(signs):
            assert abs(margin[p, k] - hull_margin(J[p], s, T_min, T_max, F[p])[0]) <= HULL_ATOL


def test_block_size_does_not_change_result(rng, monkeypatch):
    import rpmap.capacity as capacity

    J = rng.normal(size=(9, 4, 2))
    args = (J, sign_matrix(4), np.full(4, 0.1), np.full(4, 2.0), rng.normal(size=2))
    whole = capacity_margin(*args)
    monkeypatch.setattr(capacity, "BLOCK_ENTRIES", 1)
    np.testing.assert_array_equal(capacity_margin(*args), whole)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), nm=st.sampled_from([(4, 2), (5, 3)]))
def test_weights_are_a_change_of_metric(seed, nm):
    rng = np.random.default_rng(seed)
    n, m = nm
    J, T_min, T_max = random_case(rng, n, m)
    w = rng.uniform(0.2, 5.0, m)
    F = rng.normal(size=m) * 0.3
    signs = sign_matrix(n)[: 2 ** (n - 1) : 3]
    margin = capacity_margin(J[None], signs, T_min, T_max, F, weights=w)
    for k, s in enumerate(signs):
        assert abs(margin[0, k] - hull_margin(J, s, T_min, T_max, F, weights=w)[0]) <= HULL_ATOL


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), nm=st.sampled_from([(4, 2), (5, 3)]))
def test_box_and_ball_load_sets(seed, nm):
    """L = F ⊕ box ⊕ ball: the margin is min over the box's corners of the point margin, minus r."""
    rng = np.random.default_rng(seed)
    n, m = nm
    J, T_min, T_max = random_case(rng, n, m)
    F = rng.normal(size=m) * 0.3
    box = rng.uniform(0.0, 0.4, m)
    r = float(rng.uniform(0.0, 0.3))
    w = rng.uniform(0.5, 2.0, m)
    signs = sign_matrix(n)[:4]
    margin = capacity_margin(J[None], signs, T_min, T_max, LoadSet(F=F, ball=r, box=box), w)
    for k, s in enumerate(signs):
        corners = [F + np.array(c) * box for c in itertools.product((-1, 1), repeat=m)]
        expected = min(hull_margin(J, s, T_min, T_max, v, w)[0] for v in corners) - r
        assert abs(margin[0, k] - expected) <= HULL_ATOL


# ---------------------------------------------------------------- LP oracles


def test_margin_is_the_largest_ball_lp(rng):
    """Inside W: every ray from F is at least margin long (LP), the nearest facet's normal
    exactly margin long, and F + (margin ± ε) c* is outside / inside W (membership LPs)."""
    n, m = 5, 2
    checked = 0
    while checked < 4:
        J, T_min, T_max = random_case(rng, n, m)
        s = sign_matrix(n)[int(rng.integers(2**n))].astype(float)
        G = (J * s[:, None]).T
        F = G @ rng.uniform(T_min, T_max)  # a load inside W_s
        mu = capacity_margin(J[None], s[None], T_min, T_max, F)[0, 0]
        if mu < 0.05:
            continue
        checked += 1
        _, eq = hull_margin(J, s, T_min, T_max, F)
        c_star = eq[np.argmax(eq[:, :m] @ F + eq[:, m]), :m]
        # (a) support of W along c*: LP max c*·G T over the box
        res = linprog(-(c_star @ G), bounds=list(zip(T_min, T_max, strict=True)), method="highs")
        h_lp = -res.fun
        assert abs((h_lp - c_star @ F) - mu) <= LP_ATOL
        # (b) boundary point along c*
        assert abs(ray_length(G, T_min, T_max, F, c_star) - mu) <= LP_ATOL
        eps = 1e-4
        assert in_zonotope(G, T_min, T_max, F + (mu - eps) * c_star)
        assert not in_zonotope(G, T_min, T_max, F + (mu + eps) * c_star)
        # (c) rays in random directions: upper bounds of the ball radius, their min close to it
        angles = np.linspace(0, 2 * np.pi, 181)[:-1]
        rays = [ray_length(G, T_min, T_max, F, np.array([np.cos(a), np.sin(a)])) for a in angles]
        assert min(rays) >= mu - LP_ATOL
        assert min(rays) <= mu * (1 + 1e-3) + LP_ATOL


# ---------------------------------------------------------------- agreement with the binary map


@pytest.mark.parametrize("engine_name", ["lp", "nullspace"])
@pytest.mark.parametrize("finite", [True, False])
def test_sign_of_margin_at_no_load_is_the_good_bit(rng, engine_name, finite):
    n, m, P = 5, 2, 40
    J = rng.normal(size=(P, n, m))
    T_min = rng.uniform(0.05, 0.5, n)
    T_max = T_min + rng.uniform(0.5, 3.0, n) if finite else np.full(n, np.inf)
    bounds = DriveBounds(T_min, T_max)
    good = ENGINES[engine_name]().test(J, bounds).good
    margin = capacity_margin(J, sign_matrix(n), T_min, T_max)
    clear = np.abs(margin) > 1e-9 * np.abs(J).max() * bounds.T_max_eff.max()
    assert clear.mean() > 0.99
    np.testing.assert_array_equal((margin > 0)[clear], good[clear])
    # at no load the zonotope of -s is -W_s: the same margin
    np.testing.assert_allclose(margin, margin[:, ::-1], rtol=0, atol=1e-12)
    assert good.any() and (~good).any()


@pytest.mark.parametrize("T_max", [10.0, np.inf])
def test_zero_margin_on_the_area_boundary_of_a_robot(T_max):
    """Bisect a pose segment of planar_3rr on the nullspace engine's good bit: the margin at no
    load crosses zero at the same place (it is continuous in the pose). T_max = inf means
    MAX_FORCE_RATIO * T_min = 1 N·m here, as in the engines."""
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot

    robot = load_robot(PLANAR_3RR)
    bounds = DriveBounds(robot.T_min, np.full(robot.n, T_max))
    engine = ENGINES["nullspace"]()
    signs = sign_matrix(robot.n)

    def good_and_margin(pose):
        J = evaluate_kinematics(robot, np.atleast_2d(pose), hessians=False).jacobian
        return engine.test(J, bounds).good[0], capacity_margin(
            J, signs, bounds.T_min, bounds.T_max
        )[0]

    xs = np.linspace(-0.35, 0.35, 15)
    found = 0
    for y in (-0.2, 0.05, 0.25):
        line = [np.array([x, y]) for x in xs]
        states = [good_and_margin(p) for p in line]
        for i in range(len(line) - 1):
            (g0, m0), (g1, _) = states[i], states[i + 1]
            np.testing.assert_array_equal(g0, m0 > 0)
            for k in np.flatnonzero(g0 != g1):
                a, b = line[i], line[i + 1]
                for _ in range(45):
                    mid = 0.5 * (a + b)
                    if good_and_margin(mid)[0][k] == g0[k]:
                        a = mid
                    else:
                        b = mid
                assert abs(good_and_margin(a)[1][k]) < 1e-8
                assert abs(good_and_margin(b)[1][k]) < 1e-8
                found += 1
    assert found >= 2


def test_infinite_upper_bound_uses_max_force_ratio(rng):
    J = rng.normal(size=(3, 4, 2))
    T_min = np.full(4, 1e-3)
    a = capacity_margin(J, sign_matrix(4), T_min, np.inf)
    b = capacity_margin(J, sign_matrix(4), T_min, MAX_FORCE_RATIO * T_min)
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------- degenerate inputs


@pytest.mark.parametrize("method", ["primal", "dual"])
@pytest.mark.parametrize("m", [3, 4])
def test_parallel_rows_symmetric_pose(rng, method, m):
    """Exactly parallel rows of J⁺ (common at symmetric poses) give degenerate subsets."""
    n = m + 2
    J = rng.normal(size=(n, m))
    J[3] = -2.0 * J[0]
    J[4] = J[1]
    T_min, T_max = np.full(n, 0.2), np.full(n, 1.5)
    normals, valid = facet_normals(J[None], method)
    assert not valid.all() and valid.any()
    assert np.allclose(np.linalg.norm(normals[valid], axis=-1), 1.0)
    for q, subset in enumerate(itertools.combinations(range(n), m - 1)):
        if valid[0, q]:  # the normal is orthogonal to the subset's generators
            assert np.allclose(J[list(subset)] @ normals[0, q], 0.0, atol=1e-12)
    signs = sign_matrix(n)
    F = rng.normal(size=m) * 0.2
    margin = capacity_margin(J[None], signs, T_min, T_max, F, facet_method=method)
    for k, s in enumerate(signs):
        assert abs(margin[0, k] - hull_margin(J, s, T_min, T_max, F)[0]) <= HULL_ATOL


def test_rank_deficient_jacobian_is_minus_inf(rng):
    J = rng.normal(size=(2, 4, 3))
    J[0, :, 2] = 0.0  # rank 2 < m = 3
    J[1] = np.outer(rng.normal(size=4), rng.normal(size=3))  # rank 1
    margin = capacity_margin(J, sign_matrix(4), np.full(4, 0.1), np.full(4, 1.0))
    assert np.all(margin == -np.inf)
    few = capacity_margin(rng.normal(size=(2, 2, 3)), sign_matrix(2), np.full(2, 0.1), 1.0)
    assert few.shape == (2, 4) and np.all(few == -np.inf)  # n < m
    # n = m (no redundancy): a parallelotope, still exact
    Jsq = rng.normal(size=(3, 3))
    F = rng.normal(size=3) * 0.2
    sq = capacity_margin(Jsq[None], sign_matrix(3), np.full(3, 0.1), np.full(3, 1.0), F)
    for k, s in enumerate(sign_matrix(3)):
        expected = hull_margin(Jsq, s, np.full(3, 0.1), np.full(3, 1.0), F)[0]
        assert abs(sq[0, k] - expected) <= HULL_ATOL
    best, best_margin = best_signs(margin)
    assert np.all(best == -1) and np.all(best_margin == -np.inf)


def test_one_coordinate_is_an_interval(rng):
    J = rng.normal(size=(4, 3, 1))
    T_min, T_max = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 1.5])
    F = rng.normal(size=(4, 1))
    signs = sign_matrix(3)
    margin = capacity_margin(J, signs, T_min, T_max, F)
    for p in range(4):
        for k, s in enumerate(signs):
            g = s * J[p, :, 0]
            lo = np.minimum(g * T_min, g * T_max).sum()
            hi = np.maximum(g * T_min, g * T_max).sum()
            assert margin[p, k] == pytest.approx(min(hi - F[p, 0], F[p, 0] - lo), abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_mirror_sign_mirrors_the_load(seed):
    """W_{-s} = -W_s: margin(-s, F) = margin(s, -F)."""
    rng = np.random.default_rng(seed)
    J, T_min, T_max = random_case(rng, 5, 3)
    F = rng.normal(size=3)
    signs = sign_matrix(5)
    a = capacity_margin(J[None], signs, T_min, T_max, F)[0]
    b = capacity_margin(J[None], signs, T_min, T_max, -F)[0]
    np.testing.assert_allclose(a[::-1], b, rtol=0, atol=1e-12)


def test_best_signs_and_chunk_helper(rng):
    class FakeRobot:
        T_min = np.full(4, 0.1)
        T_max = np.full(4, 2.0)

    J = rng.normal(size=(6, 4, 2))
    J[2] = np.nan  # an untested (unreachable) pose
    tested = np.ones(6, dtype=bool)
    tested[2] = False
    out = capacity_for_chunk(FakeRobot(), J, sign_matrix(4), load=[0.1, -0.2], tested=tested)
    assert out["margin"].dtype == np.float32 and out["margin"].shape == (6, 16)
    assert np.all(np.isnan(out["margin"][2])) and out["best_sign"][2] == -1
    assert np.isnan(out["best_margin"][2])
    ok = np.flatnonzero(tested)
    full = evaluate_capacity(J[ok], sign_matrix(4), FakeRobot.T_min, FakeRobot.T_max, [0.1, -0.2])
    np.testing.assert_array_equal(out["best_sign"][ok], full.best_sign)
    np.testing.assert_allclose(out["best_margin"][ok], full.best_margin, rtol=1e-6)
    np.testing.assert_array_equal(full.best_margin, full.margin.max(axis=1))
    # ties (no load: s and -s) go to the lowest, canonical index
    best, _ = best_signs(capacity_margin(J[ok], sign_matrix(4), FakeRobot.T_min, FakeRobot.T_max))
    assert np.all(best < 8)


def test_bad_inputs_raise():
    J = np.ones((1, 3, 2))
    s = sign_matrix(3)
    with pytest.raises(PoseError):
        capacity_margin(J[0], s, np.ones(3), np.ones(3))
    with pytest.raises(PoseError):
        capacity_margin(J, s[:, :2], np.ones(3), np.ones(3))
    with pytest.raises(PoseError):
        capacity_margin(J, s * 0, np.ones(3), np.ones(3))
    with pytest.raises(PoseError):
        capacity_margin(J * np.nan, s, np.ones(3), np.ones(3))
    with pytest.raises(PoseError):
        capacity_margin(J, s, np.ones(3), np.ones(3), weights=[1.0, -1.0])
    with pytest.raises(PoseError):
        capacity_margin(J, s, np.ones(3), np.ones(3), load=[1.0, 2.0, 3.0])
    with pytest.raises(PoseError):
        capacity_margin(J, s, np.ones(3), np.ones(3), load=LoadSet(ball=-1.0))
    with pytest.raises(RpmapError):
        capacity_margin(J, s, np.ones(3), np.full(3, 0.5))  # T_max < T_min
    with pytest.raises(RpmapError):
        capacity_margin(J, s, np.ones(2), np.ones(2))


def test_margin_unit():
    assert margin_unit((False, False)) == "N"
    assert margin_unit((True,)) == "N·m"
    assert margin_unit((False, False, True), [1, 1, 10]).startswith("weighted")


def test_octapod_six_dof_against_convex_hull():
    """m = 6, n = 8 (256 corners in R^6), weighted moments, at a generic and the symmetric home
    pose (where rows of J⁺ are related by symmetry)."""
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot

    robot = load_robot(ROOT / "robots" / "octapod.yaml")
    poses = np.array([[0.02, -0.03, 0.5, 0.05, -0.1, 0.08], [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]])
    J = evaluate_kinematics(robot, poses, hessians=False).jacobian
    w = np.array([1, 1, 1, 10, 10, 10.0])
    T_min, T_max = np.full(8, 10.0), np.full(8, 2000.0)
    F = np.array([50, -30, 200, 5, -3, 2.0])
    signs = sign_matrix(8)[[0, 0b01010101, 0b00110011, 0b00001111]]
    for method in ("primal", "dual"):
        margin = capacity_margin(J, signs, T_min, T_max, F, w, facet_method=method)
        for p in range(2):
            for k, s in enumerate(signs):
                expected, _ = hull_margin(J[p], s, T_min, T_max, F, w)
                assert margin[p, k] == pytest.approx(expected, rel=1e-9, abs=1e-9)
