"""Robustness of a sign vector along a cycle (thesis 5.2.1, Fig. 5.8).

Two measures for a fixed sign vector s:

- :func:`perturbation_test` — the thesis's simulation: F_X at each point is changed at random by
  up to ``fraction · |F_X|`` (uniform in the ball of that radius, seeded
  :class:`numpy.random.Generator`) and the QP (4.2.9) is re-solved with the same s; we report for
  which points and samples the signs hold (the QP is solved and verified).
- :func:`robustness_radius` — exact: the largest ρ such that *every* F with ``|F − F_X| ≤ ρ`` is
  producible with signs s and the bounds, i.e. the Euclidean distance from F_X to the boundary of

      Z(s) = {J⁺ᵀ D(s) T_as : T_min ≤ T_as ≤ T_max}.

  Z(s) is a zonotope (a polyhedron when some T_max is infinite: a zonotope plus the cone of the
  unbounded generators). With generators ``g_i`` = column i of ``A = J⁺ᵀD(s)`` and support
  function ``h(u) = uᵀ A T_min + Σ_i max(0, uᵀg_i)(T_max,i − T_min,i)`` (+∞ when ``uᵀg_i > 0`` for
  an unbounded generator), every facet of Z is parallel to m−1 linearly independent generators,
  so its unit normal is ± the normal of the span of some (m−1)-subset of generators. For F_X in
  Z, ``ρ = min_u (h(u) − uᵀF_X)`` over those candidate normals (a non-facet candidate only gives
  a larger value, since h is the support function). ρ < 0 means F_X is not producible with s: the
  value is then minus the largest facet violation (a lower bound of the distance to Z). ρ = 0
  when Z is not full-dimensional (rank A < m, e.g. at a singular pose).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rpmap._typing import FloatArray
from rpmap.errors import PoseError
from rpmap.forces.distribution import (
    DEFAULT_SOLVER,
    STATUS_SOLVED,
    _as_bounds,
    _as_inputs,
    _as_sign,
    distribute_forces,
)
from rpmap.limits import MAX_PERTURBED_CYCLES, MAX_PERTURBED_POINTS

#: Default relative perturbation of F_X (the thesis: up to 50 %).
DEFAULT_FRACTION = 0.5
#: Relative size below which ``uᵀg`` counts as zero (generator lies in the facet) and below which a
#: singular value of a generator subset counts as zero.
ZERO_TOL = 1e-12


@dataclass(frozen=True)
class PerturbationResult:
    """Outcome of :func:`perturbation_test`.

    Attributes
    ----------
    F_X
        Shape (K, P, m): the perturbed loads.
    T
        Shape (K, P, n): drive forces (NaN where not solved).
    status
        Shape (K, P) int8: distribution status codes (see :mod:`rpmap.forces.distribution`).
    held
        Shape (K, P) bool: signs held (QP solved and verified with the same s).
    """

    F_X: FloatArray
    T: FloatArray
    status: npt.NDArray[np.int8]
    held: npt.NDArray[np.bool_]

    @property
    def fraction_held(self) -> float:
        """Share of (sample, point) pairs where the signs held."""
        return float(np.mean(self.held))

    @property
    def points_always_held(self) -> npt.NDArray[np.bool_]:
        """Shape (P,): the signs held in every sample at that point."""
        return np.all(self.held, axis=0)


def perturb_loads(
    F_X: npt.ArrayLike, fraction: float, samples: int, rng: np.random.Generator
) -> FloatArray:
    """Random loads ``F_X + δ`` with δ uniform in the ball of radius ``fraction·|F_X|``.

    Returns
    -------
    numpy.ndarray
        Shape (samples, P, m).
    """
    F = np.atleast_2d(np.asarray(F_X, dtype=float))
    P, m = F.shape
    direction = rng.normal(size=(samples, P, m))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    radius = fraction * np.linalg.norm(F, axis=-1)[None, :] * rng.random((samples, P)) ** (1.0 / m)
    return F[None] + direction * radius[..., None]


def check_perturbation_size(samples: int, points: int) -> None:
    """Refuse, before anything is allocated, more than :data:`rpmap.limits.MAX_PERTURBED_CYCLES`
    perturbed cycles or more than :data:`rpmap.limits.MAX_PERTURBED_POINTS` cycles × points.

    Raises
    ------
    PoseError
        One line: ``--samples K: K perturbed cycles of P points, more than …``.
    """
    if samples > MAX_PERTURBED_CYCLES or int(samples) * int(points) > MAX_PERTURBED_POINTS:
        raise PoseError(
            f"--samples {samples}: {samples} perturbed cycles of {points} points, more than "
            f"{MAX_PERTURBED_CYCLES} cycles or {MAX_PERTURBED_POINTS} points in all; give fewer "
            "samples (or a coarser cycle)"
        )


def perturbation_test(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    sign: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    *,
    fraction: float = DEFAULT_FRACTION,
    samples: int = 1,
    rng: np.random.Generator | None = None,
    solver: str = DEFAULT_SOLVER,
) -> PerturbationResult:
    """Re-solve the QP with the same s under random load perturbations (thesis Fig. 5.8).

    Parameters
    ----------
    jacobians
        Shape (P, n, m).
    F_X
        Shape (P, m) or (m,): nominal loads (N, N·m).
    sign
        Shape (n,): the sign vector found for the nominal cycle.
    T_min, T_max
        Shape (n,) or scalar.
    fraction
        Perturbation radius relative to |F_X| at each point (0.5 = "up to 50 %").
    samples
        Number K of independent perturbed cycles.
    rng
        Random generator (default ``np.random.default_rng(0)``, reproducible).
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, _ = J.shape
    lo, hi = _as_bounds(T_min, T_max, n)
    s = _as_sign(sign, n)
    if fraction < 0 or samples < 1:
        raise PoseError(f"need fraction ≥ 0 and samples ≥ 1, got {fraction}, {samples}")
    check_perturbation_size(samples, P)
    rng = np.random.default_rng(0) if rng is None else rng
    Fp = perturb_loads(F, fraction, samples, rng)
    T = np.full((samples, P, n), np.nan)
    status = np.empty((samples, P), dtype=np.int8)
    for k in range(samples):
        d = distribute_forces(J, Fp[k], s, lo, hi, solver=solver)
        T[k], status[k] = d.T, d.status
    return PerturbationResult(F_X=Fp, T=T, status=status, held=status == STATUS_SOLVED)


def _candidate_normals(A: FloatArray) -> FloatArray:
    """Unit normals (K, m) of the spans of all rank-(m−1) subsets of the columns of A (m, n)."""
    m, n = A.shape
    if m == 1:
        return np.array([[1.0]])
    normals = []
    scale = max(float(np.max(np.abs(A))), 1e-300)
    for cols in itertools.combinations(range(n), m - 1):
        G = A[:, cols]  # (m, m-1)
        U, sv, _ = np.linalg.svd(G, full_matrices=True)
        if sv[-1] <= ZERO_TOL * scale:
            continue
        normals.append(U[:, -1])
    if not normals:
        return np.zeros((0, m))
    N = np.array(normals)
    return N / np.linalg.norm(N, axis=1, keepdims=True)


def radius_at_point(
    J: FloatArray, F: FloatArray, sign: npt.NDArray[np.int8], lo: FloatArray, hi: FloatArray
) -> tuple[float, FloatArray]:
    """ρ (see module docstring) and the unit normal (m,) of the nearest facet, at one point."""
    A = J.T * sign[None, :]  # (m, n)
    m = A.shape[0]
    if np.linalg.matrix_rank(A) < m:
        return 0.0, np.zeros(m)
    U = _candidate_normals(A)
    U = np.vstack([U, -U])
    proj = U @ A  # (K, n): uᵀ g_i
    scale = max(float(np.max(np.abs(A))), 1e-300)
    bounded = np.isfinite(hi)
    width = np.where(bounded, hi - lo, 0.0)
    positive = proj > ZERO_TOL * scale
    h = proj @ lo + np.sum(np.where(positive, proj, 0.0) * width[None, :], axis=1)
    unbounded = np.any(positive[:, ~bounded], axis=1)
    h = np.where(unbounded, np.inf, h)
    slack = h - U @ F
    i = int(np.argmin(slack))
    if not np.isfinite(slack[i]):
        return float("inf"), np.zeros(m)
    return float(slack[i]), U[i]


def robustness_radius(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    sign: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """Exact robustness radius ρ per point: every |F − F_X| ≤ ρ is producible with signs s.

    Parameters
    ----------
    jacobians
        Shape (P, n, m).
    F_X
        Shape (P, m) or (m,) (N, N·m).
    sign
        Shape (n,).
    T_min, T_max
        Shape (n,) or scalar (T_max may be inf).

    Returns
    -------
    (rho, normal)
        rho (P,) in the units of F_X (mixed N / N·m for planar robots: the Euclidean norm of the
        coordinate vector; +inf when Z(s) is the whole space); normal (P, m): unit outward normal
        of the nearest facet (zeros when rho is 0 or inf).
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, m = J.shape
    lo, hi = _as_bounds(T_min, T_max, n)
    s = _as_sign(sign, n)
    rho = np.full(P, np.nan)
    normal = np.zeros((P, m))
    finite = np.all(np.isfinite(J), axis=(1, 2)) & np.all(np.isfinite(F), axis=1)
    idx = np.flatnonzero(finite)
    if idx.size:
        rho[idx], normal[idx] = _radius_vectorised(J[idx], F[idx], s, lo, hi)
    return rho, normal


def _radius_vectorised(
    J: FloatArray, F: FloatArray, sign: npt.NDArray[np.int8], lo: FloatArray, hi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """:func:`radius_at_point` at every point (J (P, n, m) and F (P, m) finite), same values.

    The candidate normals of all points are built subset by subset with one batched SVD each,
    in the order of :func:`_candidate_normals` (normals, then their negatives), and the first
    smallest slack wins, as there.
    """
    P, n, m = J.shape
    A = np.transpose(J, (0, 2, 1)) * sign[None, None, :]  # (P, m, n)
    rho = np.zeros(P)
    normal = np.zeros((P, m))
    full = np.linalg.matrix_rank(A) == m
    if not np.any(full):
        return rho, normal
    idx = np.flatnonzero(full)
    A = A[idx]
    Q = idx.size
    scale = np.maximum(np.max(np.abs(A), axis=(1, 2)), 1e-300)  # (Q,)
    if m == 1:
        U = np.ones((Q, 1, 1))
        valid = np.ones((Q, 1), dtype=bool)
    else:
        subsets = list(itertools.combinations(range(n), m - 1))
        U = np.zeros((Q, len(subsets), m))
        valid = np.zeros((Q, len(subsets)), dtype=bool)
        for c, cols in enumerate(subsets):
            Uc, sv, _ = np.linalg.svd(A[:, :, list(cols)], full_matrices=True)
            valid[:, c] = sv[:, -1] > ZERO_TOL * scale
            U[:, c] = Uc[:, :, -1]
        U = U / np.linalg.norm(U, axis=2, keepdims=True)
    U = np.concatenate([U, -U], axis=1)  # (Q, 2C, m)
    valid = np.concatenate([valid, valid], axis=1)
    proj = np.einsum("qcm,qmn->qcn", U, A)  # uᵀ g_i
    bounded = np.isfinite(hi)
    width = np.where(bounded, hi - lo, 0.0)
    positive = proj > ZERO_TOL * scale[:, None, None]
    h = proj @ lo + np.sum(np.where(positive, proj, 0.0) * width[None, None, :], axis=2)
    unbounded = np.any(positive[:, :, ~bounded], axis=2)
    h = np.where(unbounded, np.inf, h)
    slack = np.where(valid, h - np.einsum("qcm,qm->qc", U, F[idx]), np.inf)
    has = valid.any(axis=1)
    i = np.argmin(slack, axis=1)
    best = slack[np.arange(Q), i]
    finite_best = np.isfinite(best) & has
    rho[idx] = np.where(finite_best, best, np.where(has, np.inf, 0.0))
    normal[idx[finite_best]] = U[np.flatnonzero(finite_best), i[finite_best]]
    return rho, normal
