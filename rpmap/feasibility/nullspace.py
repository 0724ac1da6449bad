"""Solver-free anti-backlash test through the null space of J⁺ᵀ (not in the thesis).

Let N be an orthonormal basis of null(J⁺ᵀ), shape (n, r), r = n - rank(J⁺). Every T with
J⁺ᵀ T = 0 is T = N z, so sign vector s is good exactly when the polytope

    Q_s = {z in R^r : T_min,i <= s_i N_i z <= T_max_eff,i  for every drive i}

is not empty. Two methods decide it; both are exact, the first is fast.

Fast method (default; r = 1 and r = 2, full-rank J⁺)
----------------------------------------------------
*Null space without an SVD.* With A = J⁺ᵀ split into its first m columns B and the last r
columns C, ``N = [-B⁻¹C; I]`` (one batched m x m solve, which also returns B⁻¹), then
orthonormalised. For A scaled to unit rows, ``||B⁻¹||_F <= 1 / FAST_SIGMA_MIN`` proves that J⁺
has full rank (σ_min(A) >= σ_min(B) = 1/||B⁻¹||_2); row scaling changes neither N nor, up to the
known factor, B⁻¹, so A is not scaled. Other poses get their basis and rank from an SVD.

*r = 1 (closed form).* T = t N, t > 0 or < 0: s = ±sign(N) is good iff some t > 0 puts every
t |N_i| into [T_min,i, T_max_eff,i]; the two extreme candidates t = max T_min/|N| and
t = min T_max_eff/|N| are checked with the same relative tolerance as the vertex method.

*r = 2 (chambers).* Row i of N vanishes on the line through 0 at angle β_i = α_i + π/2
(α_i = angle of N_i). Sorting the n angles β_i modulo π gives the ≤ n arcs of a half turn; with
their antipodes they are the ≤ 2n chambers of the arrangement, and every sign vector that
is the sign of some N z is the sign vector of one chamber. Per arc (width w, bounded by the
lines of rows L and R) the engine decides:

- *good* when the probe at the arc's middle direction u passes: with a = |N u| (all > 0 there),
  ``max_i T_min,i/a_i * max_i a_i/T_max_eff,i <= 1 + BOX_RTOL`` (then T = t N u with
  t = max T_min/a is a point of Q_s: a proof). The probe is first bounded in O(n) per pose,
  ρ_i sin(w/2) <= a_i <= ρ_i; only arcs that bound cannot settle are probed row by row. The sign
  vector of an arc is read at the middle of the widest arc (>= π/n wide) and carried across the
  sorted boundaries, each of which flips the sign of its own row;
- *not good* when the arc is too thin for any admissible force: every z in the arc is within
  angle w of row L's line, so ``|T_L| <= ρ_L |z| w <= ρ_L H w`` with ρ_L = |N_L| and
  H = |T_max_eff|_2 >= |T| = |z|; if that is below T_min,L (for L or R) no T exists (a proof);
  likewise a row with ρ_i H < T_min,i makes every sign vector not good;
- otherwise (a thin arc that the probe cannot decide: near-degenerate poses) the whole pose
  goes to the vertex method with the same N.

Sign vectors that are no chamber's are not good. The sort and the probe are trusted because a
probed arc is at least ``MIN_PROBE_WIDTH`` wide, far above the rounding of the angles.

Vertex method (the reference; r >= 3, rank-deficient J⁺, undecided arcs)
-----------------------------------------------------------------------
Q_s is bounded (N has orthonormal columns), so when it is not empty it has a vertex,
and a vertex is the solution of r of the bound equations N_i z = ±T_min,i or ±T_max_eff,i with
linearly independent rows N_i. The method therefore solves, for every pose (vectorised), every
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
rest. ``NullspaceEngine(method="vertices")`` uses it everywhere (the tested reference).

Facet method (r >= 3 when it is cheaper: large redundancy, e.g. n = 16)
---------------------------------------------------------------------
:mod:`rpmap.feasibility.facets` decides the same bounded problem from the other side: s is good iff
0 lies in the force zonotope {J⁺ᵀ D(s) T : bounds}, i.e. in the slab of every facet normal, and the
facet normals come from the (m−1)-subsets of generators. Its cost, C(n, m−1)·2^(m−1) marks per pose,
is what makes n = 16 drives (65 536 sign vectors) exact in a fraction of a second per pose. It takes
the generators as an orthonormal basis of range(N)⊥ = range(J⁺) and the same ``BOX_RTOL``.

Both methods see J⁺ with unit columns (A = J⁺ᵀ with unit rows): scaling a drive's column does
not change null(J⁺ᵀ), and the rank test then does not depend on the units of X.
"""

from __future__ import annotations

import itertools
from math import comb

import numpy as np

from rpmap._typing import JsonValue
from rpmap.errors import SolverError
from rpmap.feasibility.base import (
    MAX_FORCE_RATIO,
    BoolArray,
    DriveBounds,
    FeasibilityResult,
    FloatArray,
    check_jacobians,
    normalised_equality_rows,
)
from rpmap.feasibility.facets import facet_work, good_half_facets
from rpmap.signs import drive_bits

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
#: Fast method: the SVD-free basis is used where 1/||B⁻¹||_F >= this (J⁺ᵀ with unit rows), which
#: proves σ_min/σ_max >= FAST_SIGMA_MIN / sqrt(m), far above RANK_RTOL.
FAST_SIGMA_MIN = 1e-6
#: Fast method, r = 2: arcs narrower than this (rad) are never probed (decided by the thin-arc
#: bound or by the vertex method); the angles are exact to ~1e-15 rad.
MIN_PROBE_WIDTH = 1e-11
#: Fast method, r = 2: arcs at least this wide (rad) may be decided by the quick probe bound,
#: their sign vectors propagated from the widest arc (the sort is exact far above 1e-13 rad).
QUICK_PROBE_WIDTH = 1e-9
#: Fast method, r = 2: added to every arc width (rad) in the thin-arc bound, for rounding.
ANGLE_EPS = 1e-13
#: Fast method: poses per vectorised block (memory ~ a few kB per pose).
FAST_BLOCK = 4096

METHODS = ("fast", "vertices")
#: Seconds per pose of a map (kinematics included) with the compiled kernels / with numpy, on the
#: reference machine (benchmarks/RESULTS.md), rounded up: estimates, not promises.
SECONDS_PER_POSE = {True: 3e-6, False: 1.5e-5}
#: n - m > 2 (numpy vertex or facet method): seconds per pose, and per unit of the cheaper
#: method's work (:func:`_facets_are_cheaper`); within x1.5 of test_canonical on random J⁺ for
#: 5 ≤ n ≤ 12, r = 3..5 (x1.7 for n = 10, m = 6; benchmarks/RESULTS.md).
SECONDS_PER_POSE_R3 = 6e-6
SECONDS_PER_WORK_R3 = 1e-7


def null_space_bases(J: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Orthonormal bases of null(J⁺ᵀ) for a batch of poses, by SVD.

    Parameters
    ----------
    J
        Shape (P, n, m): J⁺ = dΦ/dX per pose (the engine passes it with unit columns).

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


def null_space_bases_fast(
    A: FloatArray, row_norms: FloatArray | None = None
) -> tuple[FloatArray, BoolArray]:
    """Orthonormal bases of null(A) without an SVD, where they are proven full rank.

    Parameters
    ----------
    A
        Shape (P, m, n), m < n: J⁺ᵀ (any row scaling: it does not change null(A)).
    row_norms
        Shape (P, m): the norms of the rows of A (None: A has unit rows). The rank proof is made
        for A with unit rows, D⁻¹A with D = diag(row_norms), whose B⁻¹ is B⁻¹D; so A need not
        be scaled.

    Returns
    -------
    N, ok
        ``N`` (P, n, r), r = n - m: orthonormal columns spanning null(A) where ``ok`` (P,) is
        True (A has full rank m, proven by ``1/||B⁻¹||_F >= FAST_SIGMA_MIN`` for B = the first m
        columns of A with unit rows); undefined (finite) elsewhere.
    """
    P, m, n = A.shape
    r = n - m
    B = A[:, :, :m]
    rhs = np.concatenate([A[:, :, m:], np.broadcast_to(np.eye(m), (P, m, m))], axis=2)
    try:
        X = np.linalg.solve(B, rhs)
    except np.linalg.LinAlgError:  # some B exactly singular: solve the others
        singular = ~(np.abs(np.linalg.det(B)) > 0)
        X = np.linalg.solve(np.where(singular[:, None, None], np.eye(m), B), rhs)
        X[singular] = 0.0
    else:
        singular = np.zeros(P, dtype=bool)
    with np.errstate(over="ignore", invalid="ignore"):
        B_inv = X[:, :, r:] if row_norms is None else X[:, :, r:] * row_norms[:, None, :]
        inv_norm = np.sqrt(np.einsum("pij,pij->p", B_inv, B_inv))
        ok = ~singular & np.isfinite(X).all(axis=(1, 2)) & (inv_norm * FAST_SIGMA_MIN <= 1.0)
    X = np.where(ok[:, None, None], X[:, :, :r], 0.0)
    N = np.concatenate([-X, np.broadcast_to(np.eye(r), (P, r, r))], axis=1)  # (P, n, r)
    return _orthonormalise(N), ok


def _orthonormalise(N: FloatArray) -> FloatArray:
    """Orthonormal columns spanning the columns of N (P, n, r), each of full rank r."""
    r = N.shape[2]
    if r == 1:
        return N / np.linalg.norm(N, axis=1, keepdims=True)
    if r == 2:  # Gram-Schmidt, the second column re-orthogonalised once ("twice is enough")
        q1 = N[:, :, 0] / np.linalg.norm(N[:, :, 0], axis=1, keepdims=True)
        v = N[:, :, 1]
        for _ in range(2):
            v = v - np.einsum("pi,pi->p", q1, v)[:, None] * q1
        q2 = v / np.linalg.norm(v, axis=1, keepdims=True)
        return np.stack([q1, q2], axis=2)
    return np.linalg.qr(N)[0]


def _sign_codes(negative: BoolArray) -> np.ndarray:
    """Canonical half-table index of sign vectors given as ``negative`` (..., n) bool."""
    negative = negative ^ negative[..., :1]  # canonical: drive 0 '+'
    return negative.astype(np.int64) @ drive_bits(negative.shape[-1])


def good_half_r1(N: FloatArray, lo: FloatArray, hi: FloatArray) -> BoolArray:
    """Closed form for r = 1: canonical-half good table (P, 2**(n-1)); N (P, n, 1) unit columns."""
    P, n, _ = N.shape
    c = N[:, :, 0]
    a = np.abs(c)
    half = np.zeros((P, 2 ** (n - 1)), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_low = np.max(lo / a, axis=1)  # smallest t meeting every lower bound
        t_high = np.min(hi / a, axis=1)  # largest t meeting every upper bound
        fits_low = np.all(t_low[:, None] * a <= hi * (1.0 + BOX_RTOL), axis=1)
        fits_high = np.all(t_high[:, None] * a >= lo * (1.0 - BOX_RTOL), axis=1)
    good = np.all(a > 0, axis=1) & (fits_low | fits_high)
    rows = np.flatnonzero(good)
    half[rows, _sign_codes(c[rows] < 0)] = True
    return half


def good_half_r2(N: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[BoolArray, BoolArray]:
    """Chamber method for r = 2 (see the module docstring).

    Parameters
    ----------
    N
        Shape (P, n, 2): orthonormal bases of null(J⁺ᵀ).
    lo, hi
        Shape (n,): T_min and T_max_eff (scaled alike).

    Returns
    -------
    half, undecided
        ``half`` (P, 2**(n-1)) canonical-half good table where decided; ``undecided`` (P,) poses
        the fast method leaves to the vertex method (their rows of ``half`` are False).
    """
    P, n, _ = N.shape
    half = np.zeros((P, 2 ** (n - 1)), dtype=bool)
    lo_tol = lo * (1.0 - BOX_RTOL)
    H = float(np.linalg.norm(hi * (1.0 + BOX_RTOL)))
    rho = np.hypot(N[:, :, 0], N[:, :, 1])  # (P, n)
    dead = np.any(rho * H < lo_tol, axis=1)  # a row too short for T_min: nothing is good
    # angle of each row's zero line, modulo a half turn
    beta = np.mod(np.arctan2(N[:, :, 1], N[:, :, 0]) + 0.5 * np.pi, np.pi)
    order = np.argsort(beta, axis=1)
    start = np.take_along_axis(beta, order, axis=1)  # (P, n) sorted
    width = np.diff(start, axis=1, append=start[:, :1] + np.pi)  # arc k: start[k] .. start[k+1]
    left = order
    right = np.roll(order, -1, axis=1)
    thin_room = (width + ANGLE_EPS) * H
    thin = (thin_room * np.take_along_axis(rho, left, axis=1) < lo_tol[left]) | (
        thin_room * np.take_along_axis(rho, right, axis=1) < lo_tol[right]
    )
    middle = start + 0.5 * width
    # Quick probe, O(n) per pose: at the middle of arc k every a_i = |N_i u_k| lies in
    # [ρ_i sin(w_k/2), ρ_i], so max(T_min/a) * max(a/T_max) <= max(ρ/T_max) / (sin(w_k/2)
    # min(ρ/T_min)); when that bound is <= 1 the probe passes without computing the a_i.
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.max(rho / hi, axis=1)[:, None] / (
            np.sin(0.5 * width) * np.min(rho / lo, axis=1)[:, None]
        )
    quick = (width >= QUICK_PROBE_WIDTH) & (bound <= 1.0 + BOX_RTOL)
    # the other arcs that are neither proven thin nor quick: the full probe
    full = ~quick & ~thin & (width >= MIN_PROBE_WIDTH) & ~dead[:, None]
    probed = quick.copy()
    p_full, k_full = np.nonzero(full)
    codes_full = np.zeros(0, dtype=np.int64)
    if p_full.size:
        theta = middle[p_full, k_full]
        v = N[p_full, :, 0] * np.cos(theta)[:, None] + N[p_full, :, 1] * np.sin(theta)[:, None]
        a = np.abs(v)  # (K, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            need = np.max(a / hi, axis=1) / np.min(a / lo, axis=1)
        passed = need <= 1.0 + BOX_RTOL  # nan (some a_i = 0) fails
        probed[p_full[passed], k_full[passed]] = True
        codes_full = _sign_codes(v[passed] < 0)
        p_full, k_full = p_full[passed], k_full[passed]
    undecided = ~dead & ~np.all(probed | thin, axis=1)
    keep = ~(dead | undecided)
    # Codes of the quick arcs: the signs at the middle of the widest arc (>= π/n wide, so
    # exact), then each boundary crossed flips the sign of its row.
    p_quick, k_quick = np.nonzero(quick & keep[:, None])
    if p_quick.size:
        widest = np.argmax(width, axis=1)
        theta = np.take_along_axis(middle, widest[:, None], axis=1)
        v_widest = N[:, :, 0] * np.cos(theta) + N[:, :, 1] * np.sin(theta)  # (P, n)
        code_widest = (v_widest < 0).astype(np.int64) @ drive_bits(n)
        flips = drive_bits(n)[order]  # crossing start[k] flips row order[k]
        flips[:, 0] = 0
        before = np.bitwise_xor.accumulate(flips, axis=1)  # code(arc k) = code(arc 0) ^ before[k]
        base = code_widest ^ np.take_along_axis(before, widest[:, None], axis=1)[:, 0]
        codes = base[p_quick] ^ before[p_quick, k_quick]
        top = np.int64(1) << (n - 1)
        codes = np.where(codes & top, codes ^ ((top << 1) - 1), codes)  # canonical: drive 0 '+'
        half[p_quick, codes] = True
    if p_full.size:
        rows = keep[p_full]
        half[p_full[rows], codes_full[rows]] = True
    return half, undecided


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


def good_half_vertices(N: FloatArray, lo: FloatArray, hi: FloatArray) -> BoolArray:
    """Vertex method: canonical-half good table (P, 2**(n-1)); N (P, n, r) orthonormal bases."""
    P, n, r = N.shape
    half = np.zeros((P, 2 ** (n - 1)), dtype=bool)
    if P == 0:
        return half
    n_candidates = vertex_candidates(n, r)
    if n_candidates > MAX_CANDIDATES:
        raise SolverError(
            f"nullspace engine: null space of dimension {r} with {n} drives needs "
            f"{n_candidates} candidate vertices per pose (limit {MAX_CANDIDATES}); use --engine lp"
        )
    subsets, rhs = _candidate_layout(n, r, lo, hi)
    lo_tol = lo * (1.0 - BOX_RTOL)
    hi_tol = hi * (1.0 + BOX_RTOL)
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
        half[start + p_idx, _sign_codes(T[p_idx, c_idx, :, q_idx] < 0)] = True
    return half


def vertex_candidates(n: int, r: int) -> int:
    """Candidate vertices per pose of the vertex method, its work: C(n, r)·2·4^(r−1)."""
    return comb(n, r) * 2 * 4 ** (r - 1)


def _facets_are_cheaper(n: int, r: int) -> bool:
    """Whether the facet method (work ~ C(n, m−1)·2^(m−1)) beats the vertex method
    (:func:`vertex_candidates`) for n drives and redundancy r; m = n − r."""
    return facet_work(n, n - r) < vertex_candidates(n, r)


def _orthogonal_complement(N: FloatArray) -> FloatArray:
    """(P, n, m) orthonormal bases of range(N)⊥ = range(J⁺): the facet method's generators."""
    P, n, r = N.shape
    Q, _ = np.linalg.qr(N, mode="complete")
    return Q[:, :, r:]


def _good_half_of_basis(
    N: FloatArray, lo: FloatArray, hi: FloatArray, method: str, counts: dict[str, int]
) -> BoolArray:
    """Canonical-half table for poses with orthonormal null-space bases N (P, n, r)."""
    P, n, r = N.shape
    if method != "vertices" and r > 2 and _facets_are_cheaper(n, r):
        counts["facets"] += P
        return good_half_facets(_orthogonal_complement(N), lo, hi)
    if method == "vertices" or r > 2:
        counts["vertices"] += P
        return good_half_vertices(N, lo, hi)
    if r == 1:
        counts["closed_form"] += N.shape[0]
        return good_half_r1(N, lo, hi)
    half, undecided = good_half_r2(N, lo, hi)
    counts["chambers"] += N.shape[0] - int(undecided.sum())
    if undecided.any():
        counts["vertices"] += int(undecided.sum())
        half[undecided] = good_half_vertices(N[undecided], lo, hi)
    return half


class NullspaceEngine:
    """Exact anti-backlash test without a solver per sign vector (default engine).

    Parameters
    ----------
    solver
        Must be None: this engine uses no solver (given so every engine has the same signature).
    method
        ``"fast"`` (default): SVD-free bases, closed form (r = 1) and chambers (r = 2), the vertex
        method where those cannot decide; ``"vertices"``: the vertex method everywhere (the
        reference the fast method is tested against). Both are exact and give the same answers.
    compiled
        Let :meth:`test_packed` use the numba kernel of the fast method
        (:mod:`rpmap.feasibility._kernels`); False: the numpy code only (the tested reference).
    """

    name = "nullspace"
    solver = ""

    def __init__(
        self, solver: str | None = None, method: str = "fast", compiled: bool = True
    ) -> None:
        if solver is not None:
            raise SolverError(
                f"engine 'nullspace' uses no solver, got solver={solver!r}; "
                "choose --engine lp or qp to pick a solver"
            )
        if method not in METHODS:
            raise SolverError(f"nullspace engine: method must be one of {METHODS}, got {method!r}")
        self.method = method
        self.compiled = compiled

    max_force_ratio = MAX_FORCE_RATIO

    def settings(self) -> dict[str, JsonValue]:
        """The method and the named tolerances this engine decides with (map provenance)."""
        return {
            "method": self.method,
            "MAX_FORCE_RATIO": MAX_FORCE_RATIO,
            "RANK_RTOL": RANK_RTOL,
            "BOX_RTOL": BOX_RTOL,
            "SUBSET_DET_RTOL": SUBSET_DET_RTOL,
            "FAST_SIGMA_MIN": FAST_SIGMA_MIN,
            "MIN_PROBE_WIDTH": MIN_PROBE_WIDTH,
            "QUICK_PROBE_WIDTH": QUICK_PROBE_WIDTH,
            "ANGLE_EPS": ANGLE_EPS,
        }

    def seconds_per_pose(self, n: int, m: int, compiled: bool = True) -> float:
        """Per pose, kinematics included (benchmarks/RESULTS.md, rounded up): 3 µs with the
        compiled kernels, 15 µs with numpy, growing as 2**(n − 8) beyond 8 drives; for
        n − m > 2 plus 6 µs and 0.1 µs per unit of work of the vertex or facet method, whichever
        is cheaper (C(n, r)·2·4^(r−1) candidate vertices, or :func:`facet_work`)."""
        seconds = SECONDS_PER_POSE[bool(compiled)] * max(1.0, 2.0 ** (n - 8))
        r = n - m
        if r > 2:
            work = min(vertex_candidates(n, r), facet_work(n, m))
            seconds += SECONDS_PER_POSE_R3 + SECONDS_PER_WORK_R3 * work
        return seconds

    def solves_per_pose(self, n: int) -> int:
        """0: no solver problem, every sign vector is decided at once."""
        return 0

    def test_canonical(self, jacobians: FloatArray, bounds: DriveBounds) -> tuple[BoolArray, dict]:
        """The canonical half (P, 2**(n-1)) of the good table and statistics; see :meth:`test`."""
        J = check_jacobians(jacobians, bounds)
        P, n, m = J.shape
        scale = float(np.max(bounds.T_max_eff))
        lo = bounds.T_min / scale
        hi = bounds.T_max_eff / scale
        half = np.zeros((P, 2 ** (n - 1)), dtype=bool)
        counts = {"closed_form": 0, "chambers": 0, "vertices": 0, "facets": 0, "svd": 0}
        slow = np.arange(P)
        if self.method == "fast" and n - m <= 2:
            slow_parts = []
            for start in range(0, P, FAST_BLOCK):
                stop = min(start + FAST_BLOCK, P)
                Jb = J[start:stop]
                N, ok = null_space_bases_fast(
                    np.swapaxes(Jb, 1, 2), np.sqrt(np.einsum("pkj,pkj->pj", Jb, Jb))
                )
                rows = np.flatnonzero(ok)
                half[start + rows] = _good_half_of_basis(N[rows], lo, hi, self.method, counts)
                slow_parts.append(start + np.flatnonzero(~ok))
            slow = np.concatenate(slow_parts) if slow_parts else slow[:0]
        ranks: dict[int, int] = {}
        if slow.size:
            counts["svd"] = int(slow.size)
            A = normalised_equality_rows(J[slow])  # (P', m, n): J⁺ᵀ with unit rows
            U, rank = null_space_bases(np.swapaxes(A, 1, 2))
            for rho in np.unique(rank):
                poses = np.flatnonzero(rank == rho)
                ranks[int(rho)] = int(poses.size)
                if rho == 0:  # J⁺ = 0: every T satisfies the equality, every s is good
                    half[slow[poses]] = True
                    continue
                half[slow[poses]] = _good_half_of_basis(
                    U[poses][:, :, rho:], lo, hi, self.method, counts
                )
        ranks[m] = ranks.get(m, 0) + (P - int(slow.size))  # the fast bases proved rank m
        ranks = {k: c for k, c in sorted(ranks.items()) if c}
        return half, {"poses_by_rank": ranks, "poses_by_method": counts}

    def runs_in_threads(self, n: int, m: int) -> bool:
        """Whether :meth:`test_packed` runs the compiled (nogil) kernel for n drives and m
        coordinates."""
        return self.compiled and self.method == "fast" and 1 <= n - m <= 2

    def test_packed(self, jacobians: FloatArray, bounds: DriveBounds) -> np.ndarray:
        """The whole good table, bit-packed: (P, ceil(2**n / 8)) uint8, bit order "little"
        (bit k of the row is sign vector k); the same answers as :meth:`test`.

        With the compiled kernel (:meth:`runs_in_threads`) the fast method runs per pose in numba and
        only the poses it leaves undecided go through :meth:`test_canonical`.
        """
        J = check_jacobians(jacobians, bounds)
        P, n, m = J.shape
        S = 2**n
        if not self.runs_in_threads(n, m):
            half, _ = self.test_canonical(J, bounds)
            return np.packbits(np.concatenate([half, half[:, ::-1]], axis=1), axis=-1,
                               bitorder="little")
        from rpmap.feasibility import _kernels

        scale = float(np.max(bounds.T_max_eff))
        lo = np.ascontiguousarray(bounds.T_min / scale, dtype=np.float64)
        hi = np.ascontiguousarray(bounds.T_max_eff / scale, dtype=np.float64)
        bits = np.zeros((P, -(-S // 8)), dtype=np.uint8)
        N = np.empty((P, n, n - m))
        proven = np.empty(P, dtype=np.bool_)
        _kernels.null_bases(np.ascontiguousarray(J, dtype=np.float64), FAST_SIGMA_MIN, N, proven)
        fallback = ~proven  # left to the numpy engine (bits 0): no proven basis, or undecided
        if n - m == 1:
            _kernels.decide_r1(N, proven, lo, hi, BOX_RTOL, bits)
        else:
            _kernels.decide_r2(
                N, proven, lo, hi, BOX_RTOL, QUICK_PROBE_WIDTH, MIN_PROBE_WIDTH, ANGLE_EPS, bits,
                fallback,
            )
        slow = np.flatnonzero(fallback)
        if slow.size:
            half, _ = self.test_canonical(J[slow], bounds)
            bits[slow] = np.packbits(np.concatenate([half, half[:, ::-1]], axis=1), axis=-1,
                                     bitorder="little")
        return bits

    def test_bits(
        self,
        jacobians: FloatArray,
        bounds: DriveBounds,
        compiled: bool = True,
        admissible: BoolArray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Good and undecided tables bit-packed (P, ceil(2**n / 8)) uint8, undecided all 0:
        :meth:`test_packed` when ``compiled``, else the numpy :meth:`test_canonical`.
        ``admissible`` is not used: the engine decides every sign vector at once (the caller
        clears the bits of the others)."""
        if compiled:
            good = self.test_packed(jacobians, bounds)
        else:
            half, _ = self.test_canonical(jacobians, bounds)
            good = np.packbits(np.concatenate([half, half[:, ::-1]], axis=1), axis=-1,
                               bitorder="little")
        return good, np.zeros_like(good)

    def test(
        self, jacobians: FloatArray, bounds: DriveBounds, admissible: BoolArray | None = None
    ) -> FeasibilityResult:
        """Decide every sign vector at every pose.

        Parameters
        ----------
        jacobians
            Shape (P, n, m): J⁺ = dΦ/dX at each pose, finite (masked poses removed).
        bounds
            Drive bounds T_min, T_max (n,).
        admissible
            Not used (see :meth:`test_bits`): every sign vector is decided.

        Returns
        -------
        FeasibilityResult
            ``good`` (P, 2**n), ``undecided`` all False (the test is exact).
        """
        half, stats = self.test_canonical(jacobians, bounds)
        undecided = np.zeros_like(half)
        return FeasibilityResult.from_canonical(half, undecided, engine=self.name, stats=stats)
