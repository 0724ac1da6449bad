"""The fast null-space method (SVD-free bases, r = 1 closed form, r = 2 chambers) against the
vertex method (the tested reference, see tests/test_feasibility.py) and an independent LP."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space

from rpmap.errors import SolverError
from rpmap.feasibility import DriveBounds, NullspaceEngine
from rpmap.feasibility.base import normalised_equality_rows
from rpmap.feasibility.nullspace import good_half_r2, null_space_bases_fast
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from tests.test_feasibility import (
    jacobian_with_null_space,
    oracle_table,
    random_bounds,
    telescopic_square_jacobians,
)

FAST = NullspaceEngine()
REFERENCE = NullspaceEngine(method="vertices")


def assert_fast_equals_reference(J: np.ndarray, bounds: DriveBounds) -> np.ndarray:
    fast = FAST.test(J, bounds)
    ref = REFERENCE.test(J, bounds)
    fast.check()
    assert not fast.undecided.any()
    assert np.array_equal(fast.good, ref.good)
    return fast.good


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 9),
    r=st.sampled_from([1, 2]),
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["tight", "loose", "tiny"]),
)
def test_fast_equals_reference_on_random_jacobians(n, r, seed, kind):
    if n - r < 1:
        return
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(40, n, n - r))
    if kind == "tight":  # T_max/T_min 1.5-4: many chambers fail the box test
        bounds = random_bounds(n, True, rng)
    elif kind == "loose":
        bounds = random_bounds(n, False, rng)
    else:  # the thesis's maps: T_min = 1e-6, no T_max
        bounds = DriveBounds(np.full(n, 1e-6), np.inf)
    assert_fast_equals_reference(J, bounds)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(3, 7), r=st.sampled_from([1, 2]), seed=st.integers(0, 2**32 - 1))
def test_fast_equals_reference_on_integer_jacobians(n, r, seed):
    """Entries in {-1, -0.5, 0, 0.5, 1}: parallel and zero rows, singular B, rank deficiency."""
    rng = np.random.default_rng(seed)
    J = rng.integers(-2, 3, size=(30, n, n - r)) * 0.5
    J[:, 0, 0] = np.where(np.all(J == 0, axis=(1, 2)), 1.0, J[:, 0, 0])
    bounds = DriveBounds(np.full(n, 1e-6), np.inf)
    good = assert_fast_equals_reference(J, bounds)
    assert np.array_equal(good[:4], oracle_table(J[:4], bounds))  # and the independent LP


@pytest.mark.parametrize("structure", ["equal", "opposite", "scaled", "zero", "sliver", "near"])
@pytest.mark.parametrize("finite", [False, True])
def test_fast_equals_reference_on_degenerate_null_spaces(structure, finite, rng):
    n, r = 6, 2
    Js = []
    for _ in range(6):
        N = rng.normal(size=(n, r))
        if structure == "equal":
            N[1] = N[0]
        elif structure == "opposite":
            N[1] = -N[0]
        elif structure == "scaled":
            N[1] = 3.0 * N[0]
        elif structure == "zero":
            N[2] = 0.0
        elif structure == "sliver":  # a chamber of width ~1e-7: needs a force ratio ~1e7
            N[1] = N[0] + 1e-7 * rng.normal(size=r)
        elif structure == "near":  # width ~1e-5: good only where the bounds allow it
            N[1] = N[0] + 1e-5 * rng.normal(size=r)
        Js.append(jacobian_with_null_space(N, rng))
    J = np.stack(Js)
    bounds = random_bounds(n, finite, rng)
    assert_fast_equals_reference(J, bounds)
    tiny = DriveBounds(np.full(n, 1e-6), np.inf)
    good = assert_fast_equals_reference(J, tiny)
    assert np.array_equal(good, oracle_table(J, tiny))


def test_fast_equals_reference_on_symmetric_grid():
    J = telescopic_square_jacobians(9)
    bounds = DriveBounds(np.full(4, 1e-6), np.inf)
    good = assert_fast_equals_reference(J, bounds)
    assert np.array_equal(good, oracle_table(J, bounds))


@pytest.mark.parametrize("name", ["octapod", "crosshead", "planar_4rr", "sliding_star"])
def test_fast_equals_reference_on_shipped_robots(name, rng):
    """Random poses and the regular workspace grid (symmetric poses) of shipped robots."""
    from pathlib import Path

    from rpmap.grid import build_axes, poses_of_chunk

    robot = load_robot(Path(__file__).resolve().parent.parent / "robots" / f"{name}.yaml")
    bounds = DriveBounds(robot.T_min, robot.T_max)
    lo = np.array([a.values[0] for a in robot.workspace])
    hi = np.array([a.values[-1] for a in robot.workspace])
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    grid = poses_of_chunk(axes, 600, 0)
    for poses in (rng.uniform(lo, hi, size=(300, robot.m)), grid):
        kin = evaluate_kinematics(robot, poses, hessians=False)
        J = kin.jacobian[kin.reachable & (kin.conditioning > 1e-3)]
        assert len(J) > 0
        assert_fast_equals_reference(J, bounds)


def test_fast_bases_span_the_null_space(rng):
    J = rng.normal(size=(50, 8, 6))
    A = normalised_equality_rows(J)
    N, ok = null_space_bases_fast(A)
    assert ok.all()
    assert np.allclose(np.swapaxes(N, 1, 2) @ N, np.eye(2), atol=1e-12)
    assert np.abs(A @ N).max() < 1e-12
    for Np, Jp in zip(N, J, strict=True):
        ref = null_space(Jp.T)
        assert np.allclose(ref @ ref.T, Np @ Np.T, atol=1e-10)  # same projector


def test_fast_bases_refuse_rank_deficient(rng):
    J = rng.normal(size=(4, 6, 4))
    J[0, :, 1] = J[0, :, 0]  # rank 3
    J[1, :, 3] = 0.0  # a zero column: A has a zero row
    J[2, 3] = J[2, 0]  # drives 0 and 3 alike: B (first m columns of A) singular, J full rank
    _, ok = null_space_bases_fast(normalised_equality_rows(J))
    assert not ok[0] and not ok[1] and not ok[2] and ok[3]
    bounds = DriveBounds(np.full(6, 1e-6), np.inf)
    result = FAST.test(J, bounds)
    assert result.stats["poses_by_rank"] == {3: 2, 4: 2}
    assert result.stats["poses_by_method"]["svd"] == 3
    assert np.array_equal(result.good, REFERENCE.test(J, bounds).good)


def test_undecided_arcs_go_to_the_vertex_method():
    """A chamber of width ~3e-6 with T_max = inf: too wide for the thin-arc bound, too thin for
    the probe at its middle (needs a force ratio ~1e6 there): the vertex method decides."""
    rng = np.random.default_rng(7)
    N = rng.normal(size=(5, 2))
    N[1] = N[0] + 3e-6 * np.array([N[0, 1], -N[0, 0]])
    J = jacobian_with_null_space(N, rng)[None]
    bounds = DriveBounds(np.full(5, 1e-6), np.inf)
    A = normalised_equality_rows(J)
    Nf, ok = null_space_bases_fast(A)
    scale = bounds.T_max_eff.max()
    _, undecided = good_half_r2(Nf, bounds.T_min / scale, bounds.T_max_eff / scale)
    assert undecided.all()
    result = FAST.test(J, bounds)
    assert result.stats["poses_by_method"]["vertices"] == 1
    assert np.array_equal(result.good, oracle_table(J, bounds))


def test_method_argument():
    assert NullspaceEngine().method == "fast"
    with pytest.raises(SolverError):
        NullspaceEngine(method="simplex")
