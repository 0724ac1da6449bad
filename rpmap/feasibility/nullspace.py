"""Solver-free anti-backlash test through the null space of J⁺ᵀ (not in the thesis).

Let N be an orthonormal basis of null(J⁺ᵀ), shape (n, r), r = n - rank(J⁺). Every T with
J⁺ᵀ T = 0 is T = N z, so sign vector s is good exactly when the polytope

    Q_s = {z in R^r : T_min,i <= s_i N_i z <= T_max_eff,i  for every drive i}

is not empty. Q_s is bounded (N has orthonormal columns), so when it is not empty it has a vertex,
and a vertex is the solution of r of the bound equations N_i z = ±T_min,i or ±T_max_eff,i with
linearly independent rows N_i. The engine therefore solves, for every pose (vectorised), every
r-subset of drives and every choice of the right-hand sides (the first one positive: z and -z give
s and -s), and keeps the vertices z whose forces T = N z satisfy *all* n bounds (within the
relative tolerance ``BOX_RTOL``); the good sign vectors are the signs of those T. This is exact:

- no false "good": every reported s comes with a verified point T = N z of the bounded set;
- no missed "good": a non-empty Q_s has a vertex with an independent active subset.

The bounded force ratio (``MAX_FORCE_RATIO`` where T_max is infinite) is what makes degenerate
poses come out right: at a symmetric pose floating point turns exactly parallel rows of N into
rows parallel to ~1e-16, and exact zero rows into ~1e-17; the sliver chambers this creates would
need force ratios ~1e16 and fail the verification, as they should. Subsets whose r x r matrix is
(numerically) singular, relative determinant below ``SUBSET_DET_RTOL``, are skipped: a vertex they
define exactly would need a force ratio far above any bound ratio we accept.

Cost per pose: C(n, r) * 2 * 4**(r-1) candidate vertices times n checks. That is small for the
robots of the thesis (r = 1, 2) and for r up to ~4-5 with n <= 8; ``MAX_CANDIDATES`` guards the
rest.
"""

from __future__ import annotations

import itertools
from math import comb

import numpy as np

from rpmap.errors import SolverError
from rpmap.feasibility.base import (
    MAX_FORCE_RATIO,
    BoolArray,
    DriveBounds,
    FeasibilityResult,
    FloatArray,
    check_jacobians,
)

#: Rank of J⁺ at a pose: number of singular values > RANK_RTOL * the largest one.
RANK_RTOL = 1e-10
#: Relative tolerance of the verification T_min (1 - BOX_RTOL) <= |T_i| <= T_max_eff (1 + BOX_RTOL).
BOX_RTOL = 1e-9
#: r-subsets of rows with |det| / prod(row norms) below this are skipped as singular.
SUBSET_DET_RTOL = 1e-12
#: Refuse poses needing more candidate vertices than this (use the lp engine instead).
MAX_CANDIDATES = 2_000_000
#: Work in chunks of poses of about this many floats (candidates * n per pose).
CHUNK_FLOATS = 2**22


def null_space_bases(J: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Orthonormal bases of null(J⁺ᵀ) for a batch of poses.

    Parameters
    ----------
    J
        Shape (P, n, m): J⁺ = dΦ/dX per pose.

    Returns
    -------
    U, rank
        ``U`` (P, n, n) left singular vectors of J⁺; at pose p the columns ``rank[p]:`` of
        ``U[p]`` are an orthonormal basis of null(J⁺ᵀ). ``rank`` (P,) int numerical rank of J⁺
        (singular values above ``RANK_RTOL`` times the largest).
    """
    U, sv, _ = np.linalg.svd(J, full_matrices=True)
    largest = sv[:, :1]
    rank = np.count_nonzero(sv > RANK_RTOL * np.where(largest > 0, largest, np.inf), axis=1)
    return U, rank


def _candidate_layout(
    n: int, r: int, lo: FloatArray, hi: FloatArray
) -> tuple[np.ndarray, FloatArray]:
    """Subsets (C, r) and right-hand sides (C, r, Q) of the candidate vertex equations."""
    subsets = np.array(list(itertools.combinations(range(n), r)), dtype=np.intp)
    # code per equation: 0 -> +T_min, 1 -> +T_max, 2 -> -T_min, 3 -> -T_max; the first equation
    # of a subset is positive (z and -z give s and -s, only the canonical one is needed).
    codes = np.array(list(itertools.product(range(2), *[range(4)] * (r - 1))), dtype=np.intp)
    values = np.stack([lo, hi, -lo, -hi])  # (4, n)
    rhs = values[codes[None, :, :], subsets[:, None, :]]  # (C, Q, r)
    return subsets, np.swapaxes(rhs, 1, 2)  # (C, r, Q)


def _good_half_full_rank(N: FloatArray, lo: FloatArray, hi: FloatArray) -> BoolArray:
    """Canonical-half good table (P, 2**(n-1)) for poses sharing the null-space dimension r."""
    P, n, r = N.shape
    half = np.zeros((P, 2 ** (n - 1)), dtype=bool)
    if P == 0:
        return half
    n_candidates = comb(n, r) * 2 * 4 ** (r - 1)
    if n_candidates > MAX_CANDIDATES:
        raise SolverError(
            f"nullspace engine: null space of dimension {r} with {n} drives needs "
            f"{n_candidates} candidate vertices per pose (limit {MAX_CANDIDATES}); use --engine lp"
        )
    subsets, rhs = _candidate_layout(n, r, lo, hi)
    lo_tol = lo * (1.0 - BOX_RTOL)
    hi_tol = hi * (1.0 + BOX_RTOL)
    weights = np.int64(1) << np.arange(n - 1, -1, -1, dtype=np.int64)
    chunk = max(1, CHUNK_FLOATS // (n_candidates * n))
    eye = np.eye(r)
    for start in range(0, P, chunk):
        Nc = N[start : start + chunk]  # (p, n, r)
        M = Nc[:, subsets, :]  # (p, C, r, r): rows of the chosen drives
        scale = np.prod(np.linalg.norm(M, axis=3), axis=2)
        det = np.linalg.det(M)
        invertible = np.abs(det) > SUBSET_DET_RTOL * scale  # (p, C)
        M_inv = np.linalg.inv(np.where(invertible[..., None, None], M, eye))
        # forces at the candidate vertices: T = N M⁻¹ rhs, shape (p, C, n, Q)
        T = (Nc[:, None, :, :] @ M_inv) @ rhs
        size = np.abs(T)
        ok = np.all((size >= lo_tol[:, None]) & (size <= hi_tol[:, None]), axis=2)
        ok &= invertible[..., None]
        p_idx, c_idx, q_idx = np.nonzero(ok)
        if p_idx.size == 0:
            continue
        negative = T[p_idx, c_idx, :, q_idx] < 0  # (K, n)
        negative ^= negative[:, :1]  # canonical: drive 0 '+'
        half[start + p_idx, negative @ weights] = True
    return half


class NullspaceEngine:
    """Exact anti-backlash test without a solver per sign vector (default engine).

    Parameters
    ----------
    solver
        Must be None: this engine uses no solver (given so every engine has the same signature).
    """

    name = "nullspace"
    solver = ""

    def __init__(self, solver: str | None = None) -> None:
        if solver is not None:
            raise SolverError(
                f"engine 'nullspace' uses no solver, got solver={solver!r}; "
                "choose --engine lp or qp to pick a solver"
            )

    @property
    def tolerances(self) -> dict[str, float]:
        """The named tolerances this engine decides with (for result-file metadata)."""
        return {
            "MAX_FORCE_RATIO": MAX_FORCE_RATIO,
            "RANK_RTOL": RANK_RTOL,
            "BOX_RTOL": BOX_RTOL,
            "SUBSET_DET_RTOL": SUBSET_DET_RTOL,
        }

    def test(self, jacobians: FloatArray, bounds: DriveBounds) -> FeasibilityResult:
        """Decide every sign vector at every pose.

        Parameters
        ----------
        jacobians
            Shape (P, n, m): J⁺ = dΦ/dX at each pose, finite (masked poses removed).
        bounds
            Drive bounds T_min, T_max (n,).

        Returns
        -------
        FeasibilityResult
            ``good`` (P, 2**n), ``undecided`` all False (the test is exact).
        """
        J = check_jacobians(jacobians, bounds)
        P, n, _ = J.shape
        scale = float(np.max(bounds.T_max_eff))
        lo = bounds.T_min / scale
        hi = bounds.T_max_eff / scale
        half = np.zeros((P, 2 ** (n - 1)), dtype=bool)
        U, rank = null_space_bases(J)
        for rho in np.unique(rank):
            poses = np.flatnonzero(rank == rho)
            if rho == 0:  # J⁺ = 0: every T satisfies the equality, every s is good
                half[poses] = True
                continue
            half[poses] = _good_half_full_rank(U[poses][:, :, rho:], lo, hi)
        undecided = np.zeros_like(half)
        ranks = {int(k): int(c) for k, c in zip(*np.unique(rank, return_counts=True), strict=True)}
        return FeasibilityResult.from_canonical(
            half, undecided, engine=self.name, stats={"poses_by_rank": ranks}
        )
