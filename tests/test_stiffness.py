"""Tests of rpmap.stiffness against independent oracles.

The kinematics here is an analytic toy written in this file: drive k is either the distance
|X − B_k| to a base point (a linear drive) or, in the plane, the bearing angle atan2 of X − B_k
(a rotary drive); its J⁺ and Hessian are checked against finite differences of Φ first.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rpmap.errors import PoseError, RpmapError
from rpmap.stiffness import (
    STATUS_NAMES,
    active_stiffness,
    directional_stiffness,
    estimate_directional_stiffness,
    evaluate_stiffness,
    is_positive_definite,
    isotropy_equation_count,
    passive_stiffness,
    read_force_measurements,
    required_drives,
    sample_directions,
    solve_stiffness_task,
    stiffness_eigenvalues,
    sweep_max_directional,
)
from rpmap.stiffness.tasks import BOUND_RTOL, DEFAULT_SINGULAR_THRESHOLD

SOLVED = STATUS_NAMES.index("solved")
INFEASIBLE = STATUS_NAMES.index("infeasible")
SINGULAR = STATUS_NAMES.index("singular")
UNREACHABLE = STATUS_NAMES.index("unreachable")
FD_STEP = 1e-5
SETTINGS = settings(max_examples=40, deadline=None)


# ---------------------------------------------------------------- toy kinematics (the oracle)
def toy_phi(X: np.ndarray, base: np.ndarray, kinds: tuple[str, ...]) -> np.ndarray:
    """Φ (P, n): 'd' = distance to base point, 'a' = bearing angle (planar only)."""
    D = X[:, None, :] - base[None]
    out = np.empty(D.shape[:2])
    for k, kind in enumerate(kinds):
        if kind == "d":
            out[:, k] = np.linalg.norm(D[:, k], axis=1)
        else:
            out[:, k] = np.arctan2(D[:, k, 1], D[:, k, 0])
    return out


def toy_kinematics(X: np.ndarray, base: np.ndarray, kinds: tuple[str, ...]):
    """Analytic J⁺ (P, n, m) and Hessian (P, n, m, m) of :func:`toy_phi`."""
    X = np.atleast_2d(X)
    P, m = X.shape
    n = base.shape[0]
    D = X[:, None, :] - base[None]
    rho = np.linalg.norm(D, axis=2)
    J = np.empty((P, n, m))
    H = np.empty((P, n, m, m))
    eye = np.eye(m)
    for k, kind in enumerate(kinds):
        r = rho[:, k]
        if kind == "d":
            u = D[:, k] / r[:, None]
            J[:, k] = u
            H[:, k] = (eye[None] - u[:, :, None] * u[:, None, :]) / r[:, None, None]
        else:
            dx, dy = D[:, k, 0], D[:, k, 1]
            r2, r4 = r**2, r**4
            J[:, k] = np.column_stack([-dy / r2, dx / r2])
            H[:, k, 0, 0] = 2 * dx * dy / r4
            H[:, k, 1, 1] = -2 * dx * dy / r4
            H[:, k, 0, 1] = H[:, k, 1, 0] = (dy**2 - dx**2) / r4
    return J, H


BASE_2D = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5], [0.25, -0.3]])
KINDS_2D = ("a", "d", "a", "d", "a")
rng0 = np.random.default_rng(0)
BASE_3D = rng0.uniform(-1.0, 1.0, (9, 3))


def robot2d(n: int):
    return BASE_2D[:n], KINDS_2D[:n]


poses2d = st.tuples(st.floats(0.1, 0.4), st.floats(0.1, 0.4)).map(lambda t: np.array([t]))


@SETTINGS
@given(X=poses2d)
def test_toy_jacobian_and_hessian_match_finite_differences(X):
    base, kinds = robot2d(5)
    J, H = toy_kinematics(X, base, kinds)
    for j in range(2):
        e = np.zeros(2)
        e[j] = FD_STEP
        dphi = (toy_phi(X + e, base, kinds) - toy_phi(X - e, base, kinds)) / (2 * FD_STEP)
        np.testing.assert_allclose(J[:, :, j], dphi, rtol=1e-6, atol=1e-7)
        dJ = (toy_kinematics(X + e, base, kinds)[0] - toy_kinematics(X - e, base, kinds)[0]) / (
            2 * FD_STEP
        )
        np.testing.assert_allclose(H[:, :, :, j], dJ, rtol=1e-5, atol=1e-5)


# ---------------------------------------------------------------- K_Xa, K_Xp, gears, K_S
@SETTINGS
@given(X=poses2d, seed=st.integers(0, 2**31))
def test_active_stiffness_is_derivative_of_load_at_constant_T(X, seed):
    """(4.1.7): K_Xa = ∂/∂X [J⁺ᵀ T] at constant T, by central differences."""
    rng = np.random.default_rng(seed)
    base, kinds = robot2d(5)
    T = rng.uniform(-10, 10, 5)
    J, H = toy_kinematics(X, base, kinds)
    K = active_stiffness(H, T)[0]
    for j in range(2):
        e = np.zeros(2)
        e[j] = FD_STEP
        Fp = toy_kinematics(X + e, base, kinds)[0][0].T @ T
        Fm = toy_kinematics(X - e, base, kinds)[0][0].T @ T
        np.testing.assert_allclose(K[:, j], (Fp - Fm) / (2 * FD_STEP), rtol=1e-5, atol=1e-4)


def test_active_stiffness_3d_finite_differences(rng):
    X = np.array([[0.1, -0.2, 0.3]])
    kinds = ("d",) * 9
    T = rng.uniform(-5, 5, 9)
    J, H = toy_kinematics(X, BASE_3D, kinds)
    K = active_stiffness(H, T)[0]
    for j in range(3):
        e = np.zeros(3)
        e[j] = FD_STEP
        dF = (
            toy_kinematics(X + e, BASE_3D, kinds)[0][0].T @ T
            - toy_kinematics(X - e, BASE_3D, kinds)[0][0].T @ T
        ) / (2 * FD_STEP)
        np.testing.assert_allclose(K[:, j], dF, rtol=1e-6, atol=1e-6)


ROBOTS = __import__("pathlib").Path(__file__).resolve().parent.parent / "robots"


@pytest.mark.parametrize("name", ["planar_4rr", "planar_3rr", "crosshead"])
def test_active_stiffness_of_shipped_robot_vs_finite_differences(name, rng):
    """K_Xa from rpmap.kinematics' Hessians against central differences of X ↦ J⁺(X)ᵀ T."""
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot

    robot = load_robot(ROBOTS / f"{name}.yaml")
    grid = np.stack(np.meshgrid(*[a.values for a in robot.workspace], indexing="ij"), -1)
    grid = grid.reshape(-1, robot.m)
    kin = evaluate_kinematics(robot, grid)
    good = np.flatnonzero(kin.reachable & (kin.conditioning > 0.05))
    X = grid[rng.choice(good, size=min(5, good.size), replace=False)]
    T = rng.uniform(-10.0, 10.0, robot.n)
    K = active_stiffness(evaluate_kinematics(robot, X).hessian, T)
    step = 1e-6
    for j in range(robot.m):
        e = np.zeros(robot.m)
        e[j] = step
        Fp = np.einsum("pkm,k->pm", evaluate_kinematics(robot, X + e).jacobian, T)
        Fm = np.einsum("pkm,k->pm", evaluate_kinematics(robot, X - e).jacobian, T)
        dF = (Fp - Fm) / (2 * step)
        np.testing.assert_allclose(K[:, :, j], dF, rtol=1e-5, atol=1e-5 * np.max(np.abs(K)))


def test_passive_stiffness_matches_explicit_sum():
    base, kinds = robot2d(4)
    J, H = toy_kinematics(np.array([[0.2, 0.3]]), base, kinds)
    k = np.array([1e3, 2e3, 3e3, 4e3])
    expected = sum(k[i] * np.outer(J[0, i], J[0, i]) for i in range(4))
    np.testing.assert_allclose(passive_stiffness(J, k)[0], expected, rtol=1e-14)


def test_gears_scale_active_by_i_and_passive_by_i_squared():
    """(5.1.6): same motor torques T, ratio i: K_X = i K_Xa + i² J⁺ᵀ K_Θ J⁺."""
    base, kinds = robot2d(4)
    J, H = toy_kinematics(np.array([[0.2, 0.3], [0.3, 0.1]]), base, kinds)
    T = np.array([3.0, -2.0, 1.0, 4.0])
    k = np.full(4, 1e3)
    plain = evaluate_stiffness(J, H, T, k)
    geared = evaluate_stiffness(J, H, T, k, gear_ratio=10.0)
    np.testing.assert_allclose(geared.K_Xa, 10.0 * plain.K_Xa, rtol=1e-15, atol=0)
    np.testing.assert_allclose(geared.K_Xp, 100.0 * plain.K_Xp, rtol=1e-15, atol=0)
    i = np.array([2.0, 3.0, 5.0, 7.0])
    per_drive = evaluate_stiffness(J, H, T, k, gear_ratio=i)
    np.testing.assert_allclose(per_drive.K_Xa, np.einsum("k,pkij->pij", i * T, H), rtol=1e-14)
    np.testing.assert_allclose(
        per_drive.K_Xp, np.einsum("pki,k,pkj->pij", J, i**2 * k, J), rtol=1e-14
    )


@SETTINGS
@given(seed=st.integers(0, 2**31), m=st.integers(2, 4))
def test_directional_stiffness_properties(seed, m):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((3, m, m))
    K = A + np.swapaxes(A, 1, 2)
    d = sample_directions(m, 50)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-14)
    KS = directional_stiffness(K, d)
    np.testing.assert_allclose(
        KS, directional_stiffness(K, -3.7 * d), rtol=1e-12, atol=1e-12 * np.abs(K).max()
    )
    eig = stiffness_eigenvalues(K)
    assert np.all(KS >= eig[:, :1] - 1e-12) and np.all(KS <= eig[:, -1:] + 1e-12)


def test_directional_stiffness_matches_thesis_tangent_form():
    """(4.1.34a): K_S = (k11 + (k12 + k21) tg α + k22 tg² α) / (1 + tg² α)."""
    K = np.array([[3.0, 0.5], [0.5, -1.0]])
    alpha = 0.3
    t = np.tan(alpha)
    expected = (K[0, 0] + 2 * K[0, 1] * t + K[1, 1] * t**2) / (1 + t**2)
    got = directional_stiffness(K, [np.cos(alpha), np.sin(alpha)])[0, 0]
    assert got == pytest.approx(expected, rel=1e-14)


def test_positive_definite():
    K = np.array([[[2.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, -1e-3]], [[np.nan] * 2] * 2])
    assert is_positive_definite(K).tolist() == [True, False, False]


# ---------------------------------------------------------------- equality tasks
def _check_equilibrium(J, T, F):
    np.testing.assert_allclose(
        np.einsum("pkm,pk->pm", J, T),
        np.broadcast_to(F, T.shape[:1] + (J.shape[2],)),
        rtol=1e-9,
        atol=1e-9,
    )


@SETTINGS
@given(X=poses2d, kp=st.sampled_from([0.0, 1e3]))
def test_isotropic_gives_k_times_identity(X, kp):
    base, kinds = robot2d(4)
    J, H = toy_kinematics(X, base, kinds)
    F = np.array([4.0, 4.0])
    res = solve_stiffness_task("isotropic", J, H, F, k_phi=np.full(4, kp))
    assert res.n_equations == isotropy_equation_count(2) == 4
    if res.status[0] != SOLVED:
        assert res.status[0] == SINGULAR
        return
    K = res.K_X[0]
    scale = np.max(np.abs(K))
    assert abs(K[0, 1]) <= 1e-9 * scale and abs(K[0, 0] - K[1, 1]) <= 1e-9 * scale
    _check_equilibrium(J, res.T, F)
    assert res.objective[0] == pytest.approx(K[0, 0], rel=1e-12)


def test_isotropic_3d_with_eight_drives():
    X = np.array([[0.05, 0.1, -0.05], [0.2, 0.0, 0.1]])
    J, H = toy_kinematics(X, BASE_3D[:8], ("d",) * 8)
    F = np.array([1.0, -2.0, 3.0])
    res = solve_stiffness_task("isotropic", J, H, F)
    assert res.n_equations == 8
    assert np.all(res.status == SOLVED)
    for K in res.K_X:
        np.testing.assert_allclose(K, K[0, 0] * np.eye(3), atol=1e-9 * np.max(np.abs(K)))
    _check_equilibrium(J, res.T, F)


def test_isotropic_with_extra_drive_is_minimum_norm():
    base, kinds = robot2d(5)
    J, H = toy_kinematics(np.array([[0.2, 0.3]]), base, kinds)
    F = np.array([4.0, 4.0])
    res = solve_stiffness_task("isotropic", J, H, F)
    assert res.status[0] == SOLVED
    # independent: lstsq on the unscaled system gives the same minimum-norm solution
    A = np.vstack([J[0].T, H[0, :, 1, 1] - H[0, :, 0, 0], H[0, :, 0, 1]])
    b = np.concatenate([F, [0.0, 0.0]])
    T_ref = np.linalg.lstsq(A, b, rcond=None)[0]
    np.testing.assert_allclose(res.T[0], T_ref, rtol=1e-9, atol=1e-9)
    K = res.K_X[0]
    np.testing.assert_allclose(K, K[0, 0] * np.eye(2), atol=1e-9 * np.max(np.abs(K)))


def test_isotropic_with_extra_drive_falls_back_to_box_when_min_norm_leaves_it():
    base, kinds = robot2d(5)
    J, H = toy_kinematics(np.array([[0.3, 0.15]]), base, kinds)
    F = np.array([4.0, 4.0])
    free = solve_stiffness_task("isotropic", J, H, F)
    t_inf = np.max(np.abs(free.T[0]))
    # minimum of max|T| over the solution set, by an independent LP
    A = np.vstack([J[0].T, H[0, :, 1, 1] - H[0, :, 0, 0], H[0, :, 0, 1]])
    b = np.concatenate([F, [0.0, 0.0]])
    c = np.r_[np.zeros(5), 1.0]
    A_ub = np.block([[np.eye(5), -np.ones((5, 1))], [-np.eye(5), -np.ones((5, 1))]])
    ref = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.zeros(10),
        A_eq=np.hstack([A, np.zeros((4, 1))]),
        b_eq=b,
        bounds=[(None, None)] * 5 + [(0, None)],
        method="highs-ipm",
    )
    t_min = ref.x[-1]
    assert t_min < t_inf * (1 - 1e-6)
    between = solve_stiffness_task("isotropic", J, H, F, T_max=0.5 * (t_min + t_inf))
    assert between.status[0] == SOLVED
    assert np.all(np.abs(between.T[0]) <= 0.5 * (t_min + t_inf) * (1 + 1e-7))
    _check_equilibrium(J, between.T, F)
    below = solve_stiffness_task("isotropic", J, H, F, T_max=0.99 * t_min)
    assert below.status[0] == INFEASIBLE


def test_square_isotropic_exceeding_T_max_is_infeasible():
    base, kinds = robot2d(4)
    J, H = toy_kinematics(np.array([[0.3, 0.15]]), base, kinds)
    free = solve_stiffness_task("isotropic", J, H, [4.0, 4.0])
    t_inf = np.max(np.abs(free.T[0]))
    assert (
        solve_stiffness_task("isotropic", J, H, [4.0, 4.0], T_max=1.01 * t_inf).status[0] == SOLVED
    )
    res = solve_stiffness_task("isotropic", J, H, [4.0, 4.0], T_max=0.99 * t_inf)
    assert res.status[0] == INFEASIBLE and np.all(np.isnan(res.T[0]))


def test_square_isotropic_rank_deficient_system_is_singular():
    base, kinds = robot2d(4)
    J, H = toy_kinematics(np.array([[0.2, 0.3]]), base, kinds)
    A = np.vstack([J[0].T, H[0, :, 1, 1] - H[0, :, 0, 0], H[0, :, 0, 1]])
    assert np.linalg.matrix_rank(A) == 3  # independent oracle: this pose's system is degenerate
    assert solve_stiffness_task("isotropic", J, H, [4.0, 4.0]).status[0] == SINGULAR


def test_isotropic_k_and_assign():
    base, kinds = robot2d(5)
    J, H = toy_kinematics(np.array([[0.2, 0.3], [0.15, 0.25]]), base, kinds)
    F = np.array([1.0, -2.0])
    kp = np.full(5, 100.0)
    res = solve_stiffness_task("isotropic-k", J, H, F, k_phi=kp, k=250.0)
    assert np.all(res.status == SOLVED)
    np.testing.assert_allclose(res.K_X, np.broadcast_to(250.0 * np.eye(2), (2, 2, 2)), atol=1e-8)
    _check_equilibrium(J, res.T, F)
    target = np.array([[300.0, 40.0], [40.0, 120.0]])
    res = solve_stiffness_task("assign", J, H, F, k_phi=kp, K_target=target)
    assert np.all(res.status == SOLVED)
    np.testing.assert_allclose(res.K_X, np.broadcast_to(target, (2, 2, 2)), atol=1e-8)
    _check_equilibrium(J, res.T, F)
    with pytest.raises(RpmapError, match="symmetric"):
        solve_stiffness_task("assign", J, H, F, K_target=[[1.0, 2.0], [0.0, 1.0]])


@pytest.mark.parametrize(
    ("task", "n", "m", "needed"),
    [
        ("isotropic", 3, 2, 4),
        ("max-isotropic", 7, 3, 8),
        ("isotropic-k", 4, 2, 5),
        ("assign", 8, 3, 9),
        ("max-directional", 2, 2, 3),
        ("max-k11", 3, 3, 4),
    ],
)
def test_too_few_drives_refused_with_needed_count(task, n, m, needed):
    assert required_drives(task, m) == needed
    J = np.ones((1, n, m))
    H = np.zeros((1, n, m, m))
    with pytest.raises(RpmapError, match=f"n >= {needed} drives") as e:
        solve_stiffness_task(
            task, J, H, np.zeros(m), T_max=1.0, k=1.0, K_target=np.eye(m), direction=np.ones(m)
        )
    assert f"n = {n}" in str(e.value)


def test_unreachable_and_singular_poses():
    base, kinds = robot2d(4)
    J, H = toy_kinematics(np.array([[0.2, 0.3], [0.2, 0.3], [0.2, 0.3]]), base, kinds)
    J[1] = np.nan
    J[2] = 0.0
    J[2, :, 0] = 1.0  # rank 1
    res = solve_stiffness_task("max-k11", J, H, [1.0, 1.0], T_max=10.0)
    assert res.status.tolist() == [SOLVED, UNREACHABLE, SINGULAR]
    assert res.status_counts()["solved"] == 1
    assert np.all(np.isnan(res.K_Xp[1])) and np.all(np.isnan(res.T[2]))


def test_lp_task_needs_finite_T_max():
    base, kinds = robot2d(4)
    J, H = toy_kinematics(np.array([[0.2, 0.3]]), base, kinds)
    with pytest.raises(RpmapError, match="finite"):
        solve_stiffness_task("max-k11", J, H, [1.0, 1.0])


# ---------------------------------------------------------------- LP tasks vs brute force
def vertex_maximum(c, A, b, T_max):
    """Max of c·T over {A T = b, |T| ≤ T_max} by enumerating basic solutions (brute force)."""
    n = A.shape[1]
    rank = np.linalg.matrix_rank(A)
    best = -np.inf
    for fixed in itertools.combinations(range(n), n - rank):
        free = [k for k in range(n) if k not in fixed]
        for signs in itertools.product((-1.0, 1.0), repeat=len(fixed)):
            T = np.zeros(n)
            T[list(fixed)] = np.array(signs) * T_max[list(fixed)]
            rhs = b - A[:, list(fixed)] @ T[list(fixed)]
            sol, *_ = np.linalg.lstsq(A[:, free], rhs, rcond=None)
            T[free] = sol
            if np.allclose(A @ T, b, atol=1e-9) and np.all(np.abs(T) <= T_max * (1 + 1e-9)):
                best = max(best, c @ T)
    return best


def _active_bounds(T, T_max):
    return int(np.sum(np.abs(np.abs(T) - T_max) <= 1e-7 * T_max))


@SETTINGS
@given(X=poses2d, seed=st.integers(0, 2**31))
def test_max_k11_matches_vertex_enumeration(X, seed):
    rng = np.random.default_rng(seed)
    base, kinds = robot2d(4)
    J, H = toy_kinematics(X, base, kinds)
    T_max = rng.uniform(5.0, 15.0, 4)
    F = rng.uniform(-4.0, 4.0, 2)
    kp = np.full(4, 1e3)
    res = solve_stiffness_task("max-k11", J, H, F, T_max=T_max, k_phi=kp)
    sigma = np.linalg.svd(J[0], compute_uv=False)
    if sigma[-1] < DEFAULT_SINGULAR_THRESHOLD * sigma[0]:
        assert res.status[0] == SINGULAR  # such poses are not solved, by definition
        return
    ref = vertex_maximum(H[0, :, 0, 0], J[0].T, F, T_max)
    if not np.isfinite(ref):
        assert res.status[0] == INFEASIBLE
        return
    assert res.status[0] == SOLVED
    Kp11 = passive_stiffness(J, kp)[0, 0, 0]
    assert res.objective[0] == pytest.approx(ref + Kp11, rel=1e-7, abs=1e-6)
    assert res.K_Xa[0, 0, 0] == pytest.approx(ref, rel=1e-6, abs=1e-6)
    assert _active_bounds(res.T[0], T_max) >= 4 - 2
    assert np.all(np.abs(res.T[0]) <= T_max * (1 + 1e-7))
    _check_equilibrium(J, res.T, F)


@SETTINGS
@given(X=poses2d, angle=st.floats(0.0, 2 * np.pi))
def test_max_directional_matches_vertex_enumeration_and_ipm(X, angle):
    base, kinds = robot2d(3)
    J, H = toy_kinematics(X, base, kinds)
    d = np.array([np.cos(angle), np.sin(angle)])
    T_max = np.full(3, 50.0)
    F = 5.0 * d
    res = solve_stiffness_task("max-directional", J, H, F, T_max=T_max, direction=d)
    sigma = np.linalg.svd(J[0], compute_uv=False)
    if sigma[-1] < DEFAULT_SINGULAR_THRESHOLD * sigma[0]:
        assert res.status[0] == SINGULAR  # such poses are not solved, by definition
        return
    C = np.einsum("i,kij,j->k", d, H[0], d)
    ref = vertex_maximum(C, J[0].T, F, T_max)
    ipm = linprog(-C, A_eq=J[0].T, b_eq=F, bounds=[(-50.0, 50.0)] * 3, method="highs-ipm")
    if not np.isfinite(ref):
        assert res.status[0] == INFEASIBLE and ipm.status == 2
        return
    assert res.status[0] == SOLVED
    assert res.objective[0] == pytest.approx(ref, rel=1e-7, abs=1e-6)
    assert res.objective[0] == pytest.approx(-ipm.fun, rel=1e-6, abs=1e-5)
    assert directional_stiffness(res.K_X, d)[0, 0] == pytest.approx(res.objective[0], rel=1e-12)
    assert _active_bounds(res.T[0], T_max) >= 1


def test_max_isotropic_five_drives_vs_vertices_and_square_case_equals_isotropic():
    base, kinds = robot2d(5)
    X = np.array([[0.2, 0.3]])
    J, H = toy_kinematics(X, base, kinds)
    F = np.array([4.0, 4.0])
    T_max = np.full(5, 10.0)
    res = solve_stiffness_task("max-isotropic", J, H, F, T_max=T_max)
    A = np.vstack([J[0].T, H[0, :, 1, 1] - H[0, :, 0, 0], H[0, :, 0, 1]])
    b = np.concatenate([F, [0.0, 0.0]])
    ref = vertex_maximum(H[0, :, 0, 0], A, b, T_max)
    assert np.isfinite(ref) and res.status[0] == SOLVED
    assert res.objective[0] == pytest.approx(ref, rel=1e-7)
    K = res.K_X[0]
    np.testing.assert_allclose(K, K[0, 0] * np.eye(2), atol=1e-7 * np.max(np.abs(K)))
    assert _active_bounds(res.T[0], T_max) >= 1
    # n = 4: the equalities are square, nothing is left to maximise
    J4, H4 = J[:, :4], H[:, :4]
    lp = solve_stiffness_task("max-isotropic", J4, H4, F, T_max=np.full(4, 1e3))
    eq = solve_stiffness_task("isotropic", J4, H4, F)
    np.testing.assert_allclose(lp.T, eq.T, rtol=1e-6, atol=1e-8)


@SETTINGS
@given(X=poses2d, seed=st.integers(0, 2**31))
def test_max_isotropic_matches_vertex_enumeration(X, seed):
    rng = np.random.default_rng(seed)
    base, kinds = robot2d(5)
    J, H = toy_kinematics(X, base, kinds)
    F = rng.uniform(-4.0, 4.0, 2)
    T_max = rng.uniform(5.0, 50.0, 5)
    res = solve_stiffness_task("max-isotropic", J, H, F, T_max=T_max)
    A = np.vstack([J[0].T, H[0, :, 1, 1] - H[0, :, 0, 0], H[0, :, 0, 1]])
    b = np.concatenate([F, [0.0, 0.0]])
    if np.linalg.matrix_rank(A) < 4:
        return
    ref = vertex_maximum(H[0, :, 0, 0], A, b, T_max)
    if not np.isfinite(ref):
        assert res.status[0] == INFEASIBLE
        return
    assert res.status[0] == SOLVED
    assert res.objective[0] == pytest.approx(ref, rel=1e-6, abs=1e-6)
    assert _active_bounds(res.T[0], T_max) >= 1


def test_gears_in_lp_equal_ungeared_lp_with_scaled_box():
    """With ratios i, U = i T turns the geared LP into the ungeared one with box i T_max."""
    base, kinds = robot2d(4)
    J, H = toy_kinematics(np.array([[0.2, 0.3]]), base, kinds)
    F = np.array([4.0, 4.0])
    geared = solve_stiffness_task("max-k11", J, H, F, T_max=10.0, gear_ratio=10.0)
    plain = solve_stiffness_task("max-k11", J, H, F, T_max=100.0)
    assert geared.objective[0] == pytest.approx(plain.objective[0], rel=1e-9)


def test_sweep_max_directional_diagonal_equals_single_solves():
    base, kinds = robot2d(3)
    J, H = toy_kinematics(np.array([[0.2, 0.3], [0.3, 0.2]]), base, kinds)
    d = sample_directions(2, 6)
    surf = sweep_max_directional(J, H, [1.0, 0.0], d, T_max=20.0)
    for j in range(6):
        one = solve_stiffness_task("max-directional", J, H, [1.0, 0.0], T_max=20.0, direction=d[j])
        np.testing.assert_allclose(surf[:, j], one.objective, rtol=1e-12)


def test_bound_tolerance_is_small():
    assert BOUND_RTOL <= 1e-8


# ---------------------------------------------------------------- measured stiffness (5.1.2)
def test_estimate_hand_case():
    """ΔX = [0, 0.01] m, ΔF = [-0.45, 0.85] N, S_F = [0.11, 0.19] N (the thesis's table values)."""
    K_Sm, S_Ks = estimate_directional_stiffness([0.0, 0.01], [-0.45, 0.85], [0.11, 0.19])
    assert K_Sm == pytest.approx(85.0, rel=1e-12)
    assert S_Ks == pytest.approx(2 / 1e-4 * (0.01 * 0.19), rel=1e-12)  # 38 N/m
    K_Sm, S_Ks = estimate_directional_stiffness([0.03, 0.04], [1.0, 2.0], [0.1, 0.2])
    assert K_Sm == pytest.approx((0.03 + 0.08) / 0.0025, rel=1e-12)
    assert S_Ks == pytest.approx(2 / 0.0025 * (0.003 + 0.008), rel=1e-12)
    K_Sm, _ = estimate_directional_stiffness(
        [0.01, 0.0, 0.0], [2.0, 9.0, np.nan], [0.1, 0.1, np.nan]
    )
    assert K_Sm == pytest.approx(200.0)
    with pytest.raises(PoseError):
        estimate_directional_stiffness([0.0, 0.0], [1.0, 1.0], [0.1, 0.1])


def test_read_force_measurements_csv(tmp_path):
    path = tmp_path / "m.csv"
    rows = ["pose,x,y,psi_deg,F_x,F_y"]
    Fa = [[7.4, -0.3], [7.5, -0.2], [7.6, -0.4]]
    Fb = [[7.0, 0.6], [7.1, 0.5]]
    rows += [f"A,0.30,0.25,0,{f[0]},{f[1]}" for f in Fa]
    rows += [f"B,0.31,0.25,0,{f[0]},{f[1]}" for f in Fb]
    path.write_text("\n".join(rows) + "\n")
    est = read_force_measurements(path, ("x", "y", "psi"), (False, False, True))
    dF = np.mean(Fb, axis=0) - np.mean(Fa, axis=0)
    S = 0.5 * (np.std(Fa, axis=0, ddof=1) + np.std(Fb, axis=0, ddof=1))
    assert est.labels == ("A", "B") and est.count_a == 3 and est.count_b == 2
    assert est.K_Sm == pytest.approx(dF[0] / 0.01, rel=1e-9)
    assert est.S_Ks == pytest.approx(2 / 1e-4 * 0.01 * S[0], rel=1e-9)
    assert np.isnan(est.delta_F[2])
    bad = tmp_path / "bad.csv"
    bad.write_text("pose,x,F_x\nA,0,1\n")
    with pytest.raises(PoseError, match="missing column"):
        read_force_measurements(bad)
