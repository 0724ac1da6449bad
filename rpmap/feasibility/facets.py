"""The anti-backlash test through the facets of the force zonotope: exact for any redundancy.

Sign vector s is good at a pose when 0 ∈ W_s = {J⁺ᵀ D(s) T : lo ≤ T ≤ hi}. W_s is a zonotope with
generators s_i J⁺_i (the rows of J⁺), centre Σ mid_i s_i J⁺_i and half-widths half_i = (hi − lo)/2;
when J⁺ has rank m it is full-dimensional and equals the intersection of its facet slabs. Every
facet normal c is orthogonal to m − 1 independent rows of J⁺ (the generalised cross product of an
(m−1)-subset), and the slab of c contains 0 iff

    |Σ_i s_i mid_i a_i| ≤ Σ_i half_i |a_i|,     a_i = c · J⁺_i.

So s is *not* good iff for some subset's c, with σ = ±1 the sign agreeing with the centre,
s_i = σ sign(a_i) on all entries except a set F of flipped ones with
``Σ_F 2 mid_i |a_i| < Σ_i lo_i |a_i|``. Entries too light to matter (zero or tiny a_i: the subset's
own rows at least) are free; the others are fixed. The bad sign vectors of one facet are therefore a
base index plus every combination of the free bits, marked without a solver — the cost grows with
C(n, m−1) · 2^(m−1) instead of the number of sign vectors or of vertices of the force polytope, which
makes it the method for large redundancy r = n − m (e.g. n = 16 drives on 6 DOF).

Bounds are relaxed by ``BOX_RTOL`` as in the vertex method (a sign vector is good when it is
feasible within that relative tolerance), so the two methods decide the same problem.
"""

from __future__ import annotations

from itertools import combinations
from math import comb

import numpy as np

from rpmap._typing import BoolArray, FloatArray
from rpmap.errors import PoseError, SolverError
from rpmap.signs import drive_bits

#: Bounds are relaxed by this relative amount (the vertex method's BOX_RTOL).
BOX_RTOL = 1e-9
#: An (m−1)-subset whose normal has |c| below this (relative to the product of its rows' norms) is
#: rank-deficient and defines no facet.
SUBSET_RTOL = 1e-12
#: Subsets per vectorised block.
SUBSET_BLOCK = 64
#: Above this many free entries in one facet, the marking of 2^free sign vectors is refused.
MAX_FREE = 22


def generalised_cross(M: FloatArray) -> FloatArray:
    """Generalised cross product of the k columns of each (k+1) x k matrix.

    Parameters
    ----------
    M
        Shape (..., k+1, k).

    Returns
    -------
    numpy.ndarray
        Shape (..., k+1): ``c_j = (-1)^j det(M without row j)``, orthogonal to every column of M,
        of norm the k-volume of the columns (0 exactly when they are dependent); ones for k = 0.
    """
    M = np.asarray(M, dtype=float)
    k = M.shape[-1]
    if M.shape[-2] != k + 1:
        raise PoseError(f"generalised cross product needs (k+1, k) matrices, got {M.shape[-2:]}")
    if k == 0:
        return np.ones(M.shape[:-1])
    if k == 1:
        return np.stack([M[..., 1, 0], -M[..., 0, 0]], axis=-1)
    if k == 2:
        return np.cross(M[..., 0], M[..., 1])
    out = np.empty(M.shape[:-1])
    for j in range(k + 1):
        rows = [i for i in range(k + 1) if i != j]
        out[..., j] = (-1) ** j * np.linalg.det(M[..., rows, :])
    return out


def _normals(rows: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Unit normals to (m−1) rows in R^m: (…, m−1, m) → (…, m), valid (…,)."""
    c = generalised_cross(np.swapaxes(rows, -1, -2))
    norm = np.linalg.norm(c, axis=-1)
    scale = np.prod(np.linalg.norm(rows, axis=-1), axis=-1)
    valid = norm > SUBSET_RTOL * np.maximum(scale, np.finfo(float).tiny)
    return c / np.where(valid, norm, 1.0)[..., None], valid


def _submask_offsets(bits: list[int]) -> np.ndarray:
    """All sums of subsets of the given bit values (2^len)."""
    offsets = np.zeros(1, dtype=np.int64)
    for b in bits:
        offsets = np.concatenate([offsets, offsets + b])
    return offsets


def bad_sign_vectors(J: FloatArray, lo: FloatArray, hi: FloatArray) -> BoolArray:
    """(P, 2**n) bool: sign vectors that are *not* good (index rule of :mod:`rpmap.signs`).

    Parameters
    ----------
    J
        (P, n, m) J⁺ of rank m at every pose (the caller masks singular poses).
    lo, hi
        (n,) bounds 0 < lo ≤ hi < inf (T_min and the effective T_max).
    """
    P, n, m = J.shape
    S = 2**n
    lo_r = lo * (1.0 - BOX_RTOL)
    hi_r = hi * (1.0 + BOX_RTOL)
    mid2 = lo_r + hi_r  # 2 · mid
    bit = drive_bits(n)
    bad = np.zeros((P, S), dtype=bool)
    subsets = list(combinations(range(n), m - 1))
    for start in range(0, len(subsets), SUBSET_BLOCK):
        chunk = subsets[start : start + SUBSET_BLOCK]
        block = np.array(chunk, dtype=np.int64).reshape(len(chunk), m - 1)
        K = block.shape[0]
        c, valid = _normals(J[:, block])  # (P, K, m)
        a = np.einsum("pnm,pkm->pkn", J, c)  # (P, K, n)
        a[:, np.arange(K)[:, None], block] = 0.0  # exactly orthogonal by construction
        scale = np.abs(a).max(axis=-1, keepdims=True)
        a /= np.where(scale > 0, scale, 1.0)
        weight = mid2 * np.abs(a)  # cost of flipping entry i
        allowed = np.einsum("pkn,n->pk", np.abs(a), lo_r)  # D = Σ lo |a|
        light = weight < allowed[..., None]
        simple = valid & ((weight * light).sum(axis=-1) < allowed)
        base = ((a < 0) & ~light).astype(np.int64) @ bit  # σ = +1: s_i = sign(a_i)
        free = light.astype(np.int64) @ bit
        subset_bits = bit[block].sum(axis=1)  # the generic free set: the subset's own rows
        generic = simple & (free == subset_bits[None, :])
        for k in range(K):
            poses = np.flatnonzero(generic[:, k])
            if poses.size:
                idx = base[poses, k][:, None] + _submask_offsets(list(bit[block[k]]))[None, :]
                bad[poses[:, None], idx] = True
                bad[poses[:, None], S - 1 - idx] = True
        for p, k in zip(*np.nonzero(valid & ~generic), strict=True):
            _mark_exact(bad[p], a[p, k], weight[p, k], allowed[p, k], bit, S)
    return bad


def _mark_exact(
    bad: BoolArray, a: FloatArray, weight: FloatArray, allowed: float, bit: np.ndarray, S: int
) -> None:
    """Mark the bad sign vectors of one facet with light entries: every flip set F of light
    entries with Σ_F weight < allowed (enumerated depth-first, heaviest first, pruned by sum)."""
    light = np.flatnonzero(weight < allowed)
    heavy_negative = (a < 0) & (weight >= allowed)
    base = int(bit[heavy_negative].sum())
    if light.size > MAX_FREE:

        raise SolverError(
            f"a facet with {light.size} free drives would mark 2^{light.size} sign vectors; "
            "use --engine lp"
        )
    order = light[np.argsort(-weight[light])]
    # light entries start at sign(a_i) (or + where a_i = 0); flipping costs weight_i
    start_index = base + int(bit[order][a[order] < 0].sum())
    stack = [(0, start_index, 0.0)]
    marked = []
    while stack:
        pos, index, used = stack.pop()
        if pos == order.size:
            marked.append(index)
            continue
        i = order[pos]
        stack.append((pos + 1, index, used))
        if used + weight[i] < allowed:
            flipped = index - int(bit[i]) if a[i] < 0 else index + int(bit[i])
            stack.append((pos + 1, flipped, used + weight[i]))
    idx = np.array(marked, dtype=np.int64)
    bad[idx] = True
    bad[S - 1 - idx] = True


def good_half_facets(J: FloatArray, lo: FloatArray, hi: FloatArray) -> BoolArray:
    """(P, 2**(n−1)) bool: good canonical sign vectors (drive 0 '+'), see the module docstring."""
    n = J.shape[1]
    return ~bad_sign_vectors(J, lo, hi)[:, : 2 ** (n - 1)]


def facet_work(n: int, m: int) -> int:
    """Marks per pose of the facet method (for choosing between methods)."""

    return comb(n, m - 1) * 2 ** (m - 1) * 2
