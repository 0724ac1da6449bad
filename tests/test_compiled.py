"""The compiled (numba) kernels against the numpy reference code they replace in the maps.

- kinematics: :func:`rpmap.kinematics.compiled.compiled_kinematics` against
  :func:`rpmap.kinematics.evaluate_kinematics` on every shipped robot and on random robots of
  every platform and leg kind; its eigenvalue routine against LAPACK (numpy);
- the nullspace engine's kernel (:meth:`NullspaceEngine.test_packed`) against the numpy fast
  method and the vertex method, on random, integer (degenerate) and robot Jacobians;
- whole maps: compiled and ``compiled=False`` give identical files, in threads or in process.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.feasibility import DriveBounds, NullspaceEngine
from rpmap.grid import build_axes, poses_of_chunk
from rpmap.jobs import map_areas
from rpmap.kinematics import evaluate_kinematics
from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics
from rpmap.robot import load_robot, load_robot_text
from tests.leg_kinds import NumpyTelescopicLeg, registered
from tests.test_feasibility import jacobian_with_null_space, random_bounds
from tests.test_kinematics import random_robot

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
COMPILED = NullspaceEngine()
NUMPY = NullspaceEngine(compiled=False)
VERTICES = NullspaceEngine(method="vertices")


def assert_same_kinematics(robot, poses) -> None:
    ref = evaluate_kinematics(robot, poses, hessians=False)
    reachable, J, conditioning = compiled_kinematics(CompiledRobot.of(robot), poses)
    assert np.array_equal(reachable, ref.reachable)
    ok = ref.reachable
    if not ok.any():
        return
    scale = np.abs(ref.jacobian[ok]).max(axis=(1, 2), keepdims=True)
    assert np.max(np.abs(J[ok] - ref.jacobian[ok]) / scale) < 1e-12
    assert np.array_equal(np.isnan(J), np.isnan(ref.jacobian))
    # the conditioning: relative error ~1e-16 / conditioning² from the eigenvalues, absolute
    # ~1e-16 from the singular values (below CONDITIONING_SVD_BELOW), either way
    c_ref = ref.conditioning[ok]
    tolerance = 1e-14 + c_ref * (1e-12 / np.maximum(c_ref, 1e-4) ** 2 + 1e-9)
    assert np.all(np.abs(conditioning[ok] - c_ref) <= tolerance)
    assert np.all(conditioning[~ok] == 0.0)


def workspace_poses(robot, rng, count: int) -> np.ndarray:
    """The robot's grid plus random poses around its workspace box (some unreachable)."""
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    grid = poses_of_chunk(axes, 2000, 0)
    lo = np.array([a.values[0] for a in robot.workspace])
    hi = np.array([a.values[-1] for a in robot.workspace])
    span = np.where(hi > lo, hi - lo, 0.2)
    return np.concatenate([grid, rng.uniform(lo - 0.3 * span, hi + 0.3 * span, (count, robot.m))])


@pytest.mark.parametrize("path", sorted(ROBOTS.glob("*.yaml")), ids=lambda p: p.stem)
def test_compiled_kinematics_equals_numpy_on_shipped_robots(path, rng):
    robot = load_robot(path)
    assert_same_kinematics(robot, workspace_poses(robot, rng, 3000))


@settings(max_examples=60, deadline=None)
@given(robot=random_robot(), seed=st.integers(0, 2**32 - 1))
def test_compiled_kinematics_equals_numpy_on_random_robots(robot, seed):
    rng = np.random.default_rng(seed)
    assert_same_kinematics(robot, rng.uniform(-0.4, 0.4, size=(200, robot.m)))


def _extremes_kernel():
    from numba import njit

    from rpmap.kinematics._kernels import _symmetric_extremes

    @njit(cache=True)
    def run(G, out):
        m = G.shape[1]
        A = np.empty((m, m))
        work = np.empty((4, m))
        for t in range(G.shape[0]):
            A[:, :] = G[t]
            lo, hi, converged = _symmetric_extremes(A, m, work)
            out[t, 0], out[t, 1] = lo, hi
            out[t, 2] = converged

    return run


_RUN_EXTREMES = []


def extremes(matrices: np.ndarray) -> np.ndarray:
    """(P, 2) smallest and largest eigenvalue by the compiled routine (through a tiny kernel)."""
    if not _RUN_EXTREMES:
        _RUN_EXTREMES.append(_extremes_kernel())
    out = np.empty((matrices.shape[0], 3))
    _RUN_EXTREMES[0](np.ascontiguousarray(matrices, dtype=np.float64), out)
    assert np.all(out[:, 2] == 1.0)  # converged
    return out[:, :2]


@settings(max_examples=80, deadline=None)
@given(
    m=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
    spectrum=st.sampled_from(["random", "repeated", "rank_deficient", "graded"]),
)
def test_compiled_extreme_eigenvalues_equal_lapack(m, seed, spectrum):
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.normal(size=(m, m)))[0]
    if spectrum == "random":
        values = rng.uniform(0, 10, m)
    elif spectrum == "repeated":  # symmetric poses: equal eigenvalues
        values = rng.choice([1.0, 2.0, 5.0], size=m)
    elif spectrum == "rank_deficient":
        values = np.where(rng.random(m) < 0.4, 0.0, rng.uniform(0.5, 3, m))
    else:
        values = 10.0 ** rng.uniform(-8, 2, m)
    G = (Q * values) @ Q.T
    G = 0.5 * (G + G.T)
    got = extremes(G[None])[0]
    want = np.linalg.eigvalsh(G)[[0, -1]]
    assert np.allclose(got, want, rtol=0, atol=1e-13 * max(want[1], 1e-300))


def assert_kernel_equals_numpy(J: np.ndarray, bounds: DriveBounds) -> None:
    compiled = COMPILED.test_packed(J, bounds)
    assert np.array_equal(compiled, NUMPY.test_packed(J, bounds))
    good = np.unpackbits(compiled, axis=-1, bitorder="little")[:, : 2**J.shape[1]]
    assert np.array_equal(good.astype(bool), VERTICES.test(J, bounds).good)


@settings(max_examples=50, deadline=None)
@given(
    n=st.integers(2, 9),
    r=st.sampled_from([1, 2]),
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["tight", "loose", "tiny"]),
)
def test_kernel_equals_numpy_on_random_jacobians(n, r, seed, kind):
    if n - r < 1:
        return
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(40, n, n - r))
    if kind == "tight":
        bounds = random_bounds(n, True, rng)
    elif kind == "loose":
        bounds = random_bounds(n, False, rng)
    else:
        bounds = DriveBounds(np.full(n, 1e-6), np.inf)
    assert_kernel_equals_numpy(J, bounds)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(3, 7), r=st.sampled_from([1, 2]), seed=st.integers(0, 2**32 - 1))
def test_kernel_equals_numpy_on_integer_jacobians(n, r, seed):
    """Parallel and zero rows, singular leading blocks, rank deficiency: the fallback path."""
    rng = np.random.default_rng(seed)
    J = rng.integers(-2, 3, size=(30, n, n - r)) * 0.5
    J[:, 0, 0] = np.where(np.all(J == 0, axis=(1, 2)), 1.0, J[:, 0, 0])
    assert_kernel_equals_numpy(J, DriveBounds(np.full(n, 1e-6), np.inf))


@pytest.mark.parametrize("structure", ["equal", "opposite", "zero", "sliver", "near"])
def test_kernel_equals_numpy_on_degenerate_null_spaces(structure, rng):
    n, r = 6, 2
    Js = []
    for _ in range(8):
        N = rng.normal(size=(n, r))
        if structure == "equal":
            N[1] = N[0]
        elif structure == "opposite":
            N[1] = -N[0]
        elif structure == "zero":
            N[2] = 0.0
        elif structure == "sliver":
            N[1] = N[0] + 1e-7 * rng.normal(size=r)
        else:
            N[1] = N[0] + 1e-5 * rng.normal(size=r)
        Js.append(jacobian_with_null_space(N, rng))
    J = np.stack(Js)
    assert_kernel_equals_numpy(J, random_bounds(n, True, rng))
    assert_kernel_equals_numpy(J, DriveBounds(np.full(n, 1e-6), np.inf))


@pytest.mark.parametrize("name", ["octapod", "crosshead", "planar_4rr", "planar_3rr", "sliding_star"])
def test_kernel_equals_numpy_on_shipped_robots(name, rng):
    """The regular grids contain the symmetric poses (octapod home, planar_4rr centre)."""
    robot = load_robot(ROBOTS / f"{name}.yaml")
    kin = evaluate_kinematics(robot, workspace_poses(robot, rng, 500), hessians=False)
    J = kin.jacobian[kin.reachable & (kin.conditioning > 1e-3)]
    assert len(J) > 100
    assert_kernel_equals_numpy(J, DriveBounds(robot.T_min, robot.T_max))


@pytest.mark.parametrize("name", ["octapod", "planar_4rr"])
def test_compiled_map_equals_numpy_map(name, tmp_path):
    """Same map file content from the compiled kernels in 2 threads and from numpy in-process."""
    robot = load_robot(ROBOTS / f"{name}.yaml")
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    bounds = DriveBounds(robot.T_min, robot.T_max)
    kwargs = dict(robot=robot, axes=axes, engine=NullspaceEngine(), bounds=bounds, chunk_size=500)
    fast = map_areas(**kwargs, n_jobs=2, out_path=tmp_path / "fast.h5")
    slow = map_areas(**kwargs, n_jobs=1, compiled=False, out_path=tmp_path / "numpy.h5")
    assert fast.n_tested > 0
    for what in ("reachable", "singular", "good_bits", "undecided_bits", "area_signs", "n_areas"):
        assert np.array_equal(getattr(fast, what), getattr(slow, what)), what
    for k in fast.area_signs:
        assert np.array_equal(fast.labels(int(k)), slow.labels(int(k)))
    assert np.allclose(fast.conditioning, slow.conditioning, rtol=1e-9, atol=0)


def test_kind_without_kernel_maps_through_numpy_identically(tmp_path):
    """A robot with a leg kind that has no kernel code (tests/leg_kinds.py) is mapped with the
    compiled engine but the numpy kinematics: the same map as its parent kind's through numpy."""
    with registered(NumpyTelescopicLeg):
        reference = load_robot(ROBOTS / "octapod.yaml")
        robot = load_robot_text(reference.text.replace("kind: telescopic", "kind: telescopic_numpy"))
        axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
        bounds = DriveBounds(robot.T_min, robot.T_max)
        kwargs = dict(axes=axes, engine=NullspaceEngine(), bounds=bounds, chunk_size=500)
        ours = map_areas(robot=robot, **kwargs, n_jobs=1, out_path=tmp_path / "ours.h5")
        numpy = map_areas(
            robot=reference, **kwargs, n_jobs=1, compiled=False, out_path=tmp_path / "numpy.h5"
        )
    assert ours.n_tested > 0
    for what in (
        "reachable", "singular", "conditioning", "good_bits", "undecided_bits", "area_signs",
        "n_areas",
    ):
        assert np.array_equal(getattr(ours, what), getattr(numpy, what)), what
    for k in ours.area_signs:
        assert np.array_equal(ours.labels(int(k)), numpy.labels(int(k)))
