"""The three feasibility engines agree on the shipped robots (nullspace == lp == qp).

Poses are those of each robot's default workspace grid, masked as ``rpmap areas`` masks them
(unreachable and singular poses are not tested). Large grids are sampled with a fixed seed.
The regression poses are the ones where the QP and LP engines used to end undecided (crosshead at
psi = 80 deg) or sit at a force ratio close to the limit (planar_3rr near (-0.4, -+0.3)); there,
and at the degenerate symmetric poses, an independent oracle decides too:

- r = n - m = 1: closed form. null(J⁺ᵀ) is one line N; s is good iff s = ±sign(N) (no zero entry)
  and some t > 0 puts every t|N_i| into [T_min,i, T_max_eff,i];
- otherwise a margin LP in other variables and another scaling than the engines':
  max tau s.t. J⁺ᵀ D(s) T = 0, tau T_min <= T <= T_max_eff (forces in units of T_min);
  s is good iff tau* >= 1, and the test asserts that tau* is not within 1e-3 of 1.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import linprog

from rpmap.feasibility import DriveBounds, LPEngine, NullspaceEngine, QPEngine
from rpmap.feasibility.base import (
    normalised_equality_rows,
    polish_point,
    verify_infeasibility,
    verify_point,
)
from rpmap.grid import build_axes, grid_shape, poses_of_chunk
from rpmap.jobs import DEFAULT_SINGULAR_THRESHOLD
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.signs import sign_matrix

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: Margin of the oracle LP's tau* around 1 below which a test pose counts as a knife edge.
ORACLE_MARGIN = 1e-3


def robot_and_bounds(name: str):
    robot = load_robot(ROBOTS / f"{name}.yaml")
    return robot, DriveBounds(robot.T_min, robot.T_max)


def default_grid_poses(robot) -> np.ndarray:
    """(P, m) poses of the robot's default grid (m, rad), C order as in the map files."""
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    return poses_of_chunk(axes, math.prod(grid_shape(axes)), 0)


def masked_jacobians(robot, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(poses, J⁺) of the reachable, non-singular poses among ``poses``, as rpmap areas tests."""
    kin = evaluate_kinematics(robot, poses)
    conditioning = np.where(kin.reachable, np.nan_to_num(kin.conditioning), 0.0)
    tested = kin.reachable & (conditioning >= DEFAULT_SINGULAR_THRESHOLD)
    return poses[tested], np.asarray(kin.jacobian)[tested]


def file_poses(robot, rows) -> np.ndarray:
    """Poses given in file units (m, deg) as (P, m) in m, rad."""
    return robot.from_file_units(np.array(rows, dtype=float))


def oracle_good(J: np.ndarray, bounds: DriveBounds) -> np.ndarray:
    """(P, 2**n) good table by the closed form (r = 1) or the margin LP (see module docstring)."""
    P, n, m = J.shape
    signs = sign_matrix(n)
    hi = bounds.T_max_eff / bounds.T_min.min()
    lo = bounds.T_min / bounds.T_min.min()
    table = np.zeros((P, signs.shape[0]), dtype=bool)
    for p in range(P):
        N = null_space(J[p].T)
        if N.shape[1] == 1:
            N = N[:, 0]
            if np.all(np.abs(N) > 1e-12 * np.abs(N).max()):
                # the largest force ratio allowed over the one needed: t|N| fits iff >= 1
                margin = np.min(hi / np.abs(N)) / np.max(lo / np.abs(N))
                assert abs(margin - 1) > ORACLE_MARGIN, "knife-edge pose"
                fits = margin >= 1
                for k, s in enumerate(signs):
                    table[p, k] = fits and (np.all(s == np.sign(N)) or np.all(s == -np.sign(N)))
            continue
        A_eq_rows = J[p].T / np.linalg.norm(J[p].T, axis=1, keepdims=True)
        for k, s in enumerate(signs):
            A_eq = np.hstack([A_eq_rows * s, np.zeros((m, 1))])
            # tau lo_i - T_i <= 0
            A_ub = np.hstack([-np.eye(n), lo[:, None]])
            res = linprog(
                np.r_[np.zeros(n), -1.0],
                A_ub=A_ub,
                b_ub=np.zeros(n),
                A_eq=A_eq,
                b_eq=np.zeros(m),
                bounds=[(0.0, h) for h in hi] + [(0.0, None)],
                method="highs",
            )
            assert res.status == 0, res.message
            tau = -res.fun
            assert abs(tau - 1) > ORACLE_MARGIN, f"knife-edge pose (tau* = {tau})"
            table[p, k] = tau >= 1
    return table


def assert_engines_agree(J: np.ndarray, bounds: DriveBounds, *, oracle: bool) -> np.ndarray:
    """nullspace, lp and qp decide every test and agree (with the oracle when asked)."""
    reference = NullspaceEngine().test(J, bounds)
    expected = oracle_good(J, bounds) if oracle else reference.good
    for engine in (NullspaceEngine(), LPEngine(), QPEngine()):
        result = reference if engine.name == "nullspace" else engine.test(J, bounds)
        result.check()
        assert not result.undecided.any(), f"{engine.name}: {result.n_undecided} undecided"
        wrong = np.flatnonzero(np.any(result.good != expected, axis=1))
        assert wrong.size == 0, f"{engine.name} differs at poses {wrong.tolist()}"
    return expected


# ---------------------------------------------------------------- regression poses

REGRESSION_POSES = {
    # QP undecided (left as not good in maps): force ratio 2.8e4, T_min / T_max = 5e-8; piqp's
    # and clarabel's points missed the equality residual VERIFY_RTOL * lo = 5e-12.
    "crosshead-qp": (
        "crosshead",
        [[0.1, 0.24, 80], [0.24, 0.5, 80], [0.36, 0.1, 80], [0.5, 0.36, 80]],
    ),
    # LP undecided: HiGHS optimal, residual 7e-11 > 5e-12; the ipm retry missed a lower bound by
    # 1.4e-4 relative. A benign force ratio of 1.2.
    "crosshead-lp": (
        "crosshead",
        [[0.27, 0.32, 80], [0.28, 0.27, 80], [0.32, 0.33, 80], [0.33, 0.28, 80]],
    ),
    # good sign vectors that need a force ratio of 2.9e7 (allowed: T_max / T_min = 5e7).
    "planar_3rr": ("planar_3rr", [[-0.4, -0.3], [-0.4, 0.3]]),
}


@pytest.mark.parametrize("case", sorted(REGRESSION_POSES))
def test_regression_poses(case):
    name, rows = REGRESSION_POSES[case]
    robot, bounds = robot_and_bounds(name)
    poses, J = masked_jacobians(robot, file_poses(robot, rows))
    assert len(poses) == len(rows), "a regression pose is no longer tested"
    good = assert_engines_agree(J, bounds, oracle=True)
    assert good.any(axis=1).all()  # each pose has a good sign vector: the bug was a missed one


@pytest.mark.parametrize("case", ["crosshead-qp", "crosshead-lp"])
def test_first_attempt_decides_the_crosshead_regression_poses(case):
    """The polished point verifies at the first solve: no retry, no fallback solver."""
    robot, bounds = robot_and_bounds("crosshead")
    _, J = masked_jacobians(robot, file_poses(robot, REGRESSION_POSES[case][1]))
    for engine in (LPEngine(), QPEngine()):
        result = engine.test(J, bounds)
        assert result.n_retries == 0 and not result.undecided.any(), engine.name


def test_force_ratio_of_the_crosshead_regression_poses():
    """The QP regression poses really need a large force ratio (what made them hard)."""
    robot, bounds = robot_and_bounds("crosshead")
    _, J = masked_jacobians(robot, file_poses(robot, REGRESSION_POSES["crosshead-qp"][1]))
    for Jp in J:
        N = null_space(Jp.T)[:, 0]
        assert 1e4 < np.abs(N).max() / np.abs(N).min() < bounds.T_max[0] / bounds.T_min[0]


# ---------------------------------------------------------------- degenerate symmetric poses

DEGENERATE_POSES = {
    "planar_4rr": [[0.25, 0.25]],
    "octapod": [[0.0, 0.0, 0.5, 0.0, 0.0, 0.0]],
}


@pytest.mark.parametrize("name", sorted(DEGENERATE_POSES))
def test_degenerate_symmetric_pose(name):
    robot, bounds = robot_and_bounds(name)
    poses, J = masked_jacobians(robot, file_poses(robot, DEGENERATE_POSES[name]))
    assert len(poses) == 1
    N = null_space(J[0].T)
    unit = N / np.linalg.norm(N, axis=1, keepdims=True)
    cosines = np.abs(unit @ unit.T)[np.triu_indices(N.shape[0], 1)]
    assert np.isclose(cosines, 1.0, atol=1e-9).any(), "no parallel rows of N: not degenerate"
    good = assert_engines_agree(J, bounds, oracle=True)
    assert good.any()


# ---------------------------------------------------------------- whole grids and samples

#: Poses per robot (seeded sample of the tested poses of the default grid, None = all of them)
#: for nullspace == lp. The LP costs ~1 ms per canonical test: these ~20 000 tests take ~25 s.
#: The whole grids (octapod: every 4th pose for the LP) were compared once outside the suite.
LP_SAMPLE = {
    "planar_3rr": 500,
    "planar_3rr_of_4rr": 500,
    "planar_4rr": 300,
    "sliding_star": 250,
    "sliding_delta": 250,
    "crosshead": 400,
    "octapod": 50,
}
#: The same for nullspace == qp (~0.1-0.3 ms per test).
QP_SAMPLE = {name: 300 for name in LP_SAMPLE} | {"octapod": 150}


@functools.cache
def grid_of_tested_poses(name: str) -> tuple[DriveBounds, np.ndarray, np.ndarray]:
    """Bounds, tested poses (P, m) and their J⁺ (P, n, m) of the robot's default grid."""
    robot, bounds = robot_and_bounds(name)
    poses, J = masked_jacobians(robot, default_grid_poses(robot))
    return bounds, poses, J


def sample(name: str, size: int | None, seed: int) -> tuple[DriveBounds, np.ndarray, np.ndarray]:
    bounds, poses, J = grid_of_tested_poses(name)
    if size is not None and size < len(poses):
        pick = np.sort(np.random.default_rng(seed).choice(len(poses), size, replace=False))
        poses, J = poses[pick], J[pick]
    return bounds, poses, J


def assert_same_as_nullspace(engine, J: np.ndarray, bounds: DriveBounds, poses) -> None:
    reference = NullspaceEngine().test(J, bounds)
    result = engine.test(J, bounds)
    result.check()
    assert not result.undecided.any(), (
        f"{engine.name}: undecided at poses {poses[result.undecided.any(axis=1)].tolist()[:5]}"
    )
    differ = np.any(result.good != reference.good, axis=1)
    assert not differ.any(), f"{engine.name} differs at poses {poses[differ].tolist()[:5]}"


@pytest.mark.parametrize("name", sorted(LP_SAMPLE))
def test_lp_equals_nullspace_on_default_grid(name):
    bounds, poses, J = sample(name, LP_SAMPLE[name], seed=1)
    assert_same_as_nullspace(LPEngine(), J, bounds, poses)


@pytest.mark.parametrize("name", sorted(QP_SAMPLE))
def test_qp_equals_nullspace_on_default_grid(name):
    bounds, poses, J = sample(name, QP_SAMPLE[name], seed=2)
    assert_same_as_nullspace(QPEngine(), J, bounds, poses)


# ---------------------------------------------------------------- the verification helpers


def test_farkas_certificate_with_wide_box():
    """lo / hi = 5e-10 (the octapod): a clean certificate is accepted (the old rule refused it)."""
    A = np.array([[1.0, 1.0, 1.0]]) / np.sqrt(3)  # T_1 + T_2 + T_3 = 0: no T > 0
    lo, hi = np.full(3, 5e-10), np.ones(3)
    assert verify_infeasibility(A, np.array([1.0]), lo, hi)
    assert verify_infeasibility(A, np.array([-2.0]), lo, hi)


def test_farkas_certificate_near_zero_entries_cost_their_upper_bound():
    """A tiny negative entry of c = Aᵀy costs c_i hi_i: fine in a narrow box, fatal in a wide one."""
    A = np.array([[1.0, 1e-17, 0.0], [0.0, 1.0, 1.0]])
    A = A / np.linalg.norm(A, axis=1, keepdims=True)
    y = np.array([1.0, -1e-17])  # c ~ (1, 0 +- rounding, -1e-17)
    lo = np.full(3, 1e-6)
    assert verify_infeasibility(A, y, lo, np.ones(3))  # rounding * hi << c_0 lo
    assert not verify_infeasibility(A, y, lo, np.full(3, 1e12))  # a wide box: no proof


def test_polish_point_repairs_an_inexact_solution():
    """An approximate point (absolute errors ~1e-10 at lo = 5e-8) becomes a verified point."""
    rng = np.random.default_rng(0)
    J = rng.normal(size=(4, 3))
    A = normalised_equality_rows(J[None])[0]
    N = null_space(A)[:, 0]
    N = N * np.sign(N[0])
    s = np.sign(N)
    A = A * s
    lo, hi = np.full(4, 5e-8), np.ones(4)
    exact = np.abs(N) * np.max(lo / np.abs(N))
    noisy = exact + rng.normal(scale=1e-10, size=4)
    assert not verify_point(A, noisy, lo, hi)
    polished = polish_point(A, noisy, lo, hi)
    assert polished is not None and verify_point(A, polished, lo, hi)
    assert np.allclose(polished, exact, rtol=1e-2)
    assert polish_point(A, -noisy, lo, hi) is None  # not positive: no point
    assert polish_point(A, None, lo, hi) is None


@pytest.mark.parametrize("engine_class", [LPEngine, QPEngine], ids=["lp", "qp"])
def test_not_good_only_with_a_verified_certificate(engine_class, monkeypatch):
    """Without an accepted Farkas certificate no test may come out "not good" (only undecided)."""
    import rpmap.feasibility.lp as lp_module
    import rpmap.feasibility.qp as qp_module

    bounds, poses, J = sample("crosshead", 20, seed=3)
    truth = NullspaceEngine().test(J, bounds).good
    module = lp_module if engine_class is LPEngine else qp_module
    # the lp engine's certificates (the float check, then the same in exact arithmetic) are also
    # the qp engine's last retry's
    monkeypatch.setattr(lp_module, "certify_infeasibility", lambda *args: False)
    if module is qp_module:
        monkeypatch.setattr(qp_module, "verify_infeasibility", lambda *args: False)
    result = engine_class().test(J, bounds)
    result.check()
    assert np.array_equal(result.good, truth)  # the good ones are still proven by their points
    assert np.array_equal(result.undecided, ~truth)  # every other one is undecided, not "no"
