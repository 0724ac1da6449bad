"""Anti-backlash load capacity: how much load is left at a pose for a fixed sign vector.

For a sign vector s and a pose X the loads the robot can produce with the backlash closed,
``T_min <= D(s) T_a <= T_max``, form the *wrench zonotope*

    W_s(X) = { J⁺ᵀ D(s) T_as : T_min <= T_as <= T_max }
           = c_s + Σ_i [-half_i, half_i] g_i,     g_i = s_i J⁺_i (row i of J⁺, as an m-vector),

with ``c_s = Σ_i mid_i g_i``, ``mid = (T_min + T_max)/2``, ``half = (T_max - T_min)/2``
(statics F_e = J⁺ᵀ T_a, thesis 4.1.3). The *capacity margin* of a required load set L (a load F,
enlarged by a ball of radius r and/or a box of half-widths b) is

    margin = min over the facets (unit normals c) of W_s of  h_W(c) - c·F - h_B(c),

where ``h_W(c) = c·c_s + Σ_i half_i |c·g_i|`` is the support function of the zonotope and
``h_B(c) = r + Σ_j b_j |c_j|`` that of the enlargement (hyperplane shifting, as for the
wrench-feasible workspace of cable robots). Properties:

- margin > 0 exactly when L lies in the interior of W_s, and then it is the radius of the
  largest ball that can be added to every load of L (L ⊕ B(margin) ⊂ W_s): the load reserve in N
  (or N·m, or weighted units, see below) — the Euclidean distance of F to the boundary of
  W_s ⊖ L;
- margin < 0 when some load of L cannot be produced with signs s; then -margin is the largest
  violation of a facet inequality, a lower bound of the distance of F to W_s ⊖ L (equal to it
  when the nearest point lies inside a facet);
- margin at F = 0 (no load) is > 0 exactly when s is *strictly* good (some T_as strictly inside
  its bounds balances to zero, thesis 4.2.17/4.2.21), >= 0 exactly when it is good — the zero
  contour of the margin at no load is the boundary of the anti-backlash area of s.

Facets. A zonotope in R^m has its facet normals among the normals of the hyperplanes spanned by
(m-1)-subsets of its generators. The normal of a subset is its generalised cross product
(cofactors of the m x (m-1) matrix of the subset; for m >= 4 with few redundant drives, more
cheaply through the null space of J⁺ᵀ, see :func:`facet_normals`), which is multilinear:
changing the signs s only flips normals, so the normals are computed once per pose, for every
sign vector at once; the support of W_s along ±c then costs one matrix product. Subsets
whose generators are (nearly) dependent — parallel rows of J⁺ at symmetric poses — give no facet
and are skipped (``DEGENERATE_SUBSET_TOLERANCE``).

Weights. Force and moment coordinates are made comparable by weights w (m,): the margin is
measured in the norm ``‖diag(w) F‖₂`` (e.g. w = 1 for forces in N and 1/ℓ for moments in N·m
with a characteristic length ℓ in m: the margin is then in N). Box half-widths b are given in load
units (N, N·m) and weighted like the loads; the ball radius r is in the weighted norm.

Degenerate poses. Where J⁺ has rank < m (σ_min/σ_max < ``RANK_TOLERANCE``, or no (m-1)-subset
of rows is independent) the zonotope is flat, no ball fits in it and some loads cannot be
produced at all: the margin is **-inf** for every sign vector.

Unbounded drives. With T_max = inf the zonotope is unbounded; as in :mod:`rpmap.feasibility` the
effective upper bound is ``MAX_FORCE_RATIO * T_min`` there (margins then scale with that
arbitrary bound: give a finite T_max for a load capacity in physical units).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rpmap._typing import FloatArray
from rpmap.errors import PoseError, RpmapError
from rpmap.feasibility import DriveBounds
from rpmap.feasibility.facets import generalised_cross
from rpmap.robot import Robot

#: An (m-1)-subset of generators spans no facet when the norm of its generalised cross product
#: is below this times the product of the generators' norms (the sines of the angles between
#: them); exactly parallel rows give ~1e-16, so this only catches genuine dependence.
DEGENERATE_SUBSET_TOLERANCE = 1e-12
#: The zonotope is flat (margin -inf) when σ_min/σ_max of the weighted J⁺ is below this.
RANK_TOLERANCE = 1e-12
#: Largest number of (pose, facet, sign vector) entries evaluated in one vectorised block
#: (float64: 8 bytes each, a few temporaries of 2 MiB): cache-sized, which is 1.6x faster per
#: pose than blocks of 2^22 entries (32 MiB temporaries streamed through memory, and two
#: workers competing for it); the margins are the same for any block size.
BLOCK_ENTRIES = 1 << 18

__all__ = [
    "BLOCK_ENTRIES",
    "DEGENERATE_SUBSET_TOLERANCE",
    "RANK_TOLERANCE",
    "CapacityOptions",
    "CapacityResult",
    "LoadSet",
    "best_signs",
    "capacity_attrs",
    "capacity_for_chunk",
    "capacity_margin",
    "check_load",
    "check_weights",
    "effective_upper_bounds",
    "evaluate_capacity",
    "facet_normals",
    "generalised_cross",
    "margin_unit",
]


@dataclass(frozen=True)
class LoadSet:
    """The loads a pose must support: ``F ⊕ B(ball) ⊕ box(half_widths)``.

    Attributes
    ----------
    F
        Shape (m,) or (P, m): the nominal load F_e (N for length coordinates, N·m for angles);
        the environment's load on the platform, produced by ``J⁺ᵀ T_a``.
    ball
        Radius >= 0 of a ball around F, in the weighted norm (see the module docstring).
    box
        Shape (m,) >= 0 or None: half-widths of a box of loads around F, in load units.
    """

    F: FloatArray | None = None
    ball: float = 0.0
    box: FloatArray | None = None

    def as_attrs(self) -> dict[str, object]:
        """JSON-friendly description (stored with results)."""
        return {
            "F": None if self.F is None else np.asarray(self.F, dtype=float).tolist(),
            "ball": float(self.ball),
            "box": None if self.box is None else np.asarray(self.box, dtype=float).tolist(),
        }


@dataclass(frozen=True)
class CapacityOptions:
    """What a map computes capacity margins for (``rpmap areas --capacity``, ``rpmap capacity``).

    Attributes
    ----------
    load
        The loads to support (None: none, F = 0).
    weights
        Shape (m,): weights of the load norm (None: unit weights).
    """

    load: LoadSet | None = None
    weights: FloatArray | None = None


@dataclass(frozen=True)
class CapacityResult:
    """Capacity margins of every sign vector at every pose and the best sign vector per pose.

    Attributes
    ----------
    margin
        Shape (P, S): capacity margin (weighted load units; N for point platforms, see
        :func:`margin_unit`); -inf at rank-deficient poses, NaN at untested poses.
    best_sign
        Shape (P,) int32: sign index with the largest margin (lowest index among ties), -1 where
        no margin is finite.
    best_margin
        Shape (P,): that largest margin (the backlash-free payload reserve of the pose); -inf /
        NaN as ``margin``.
    """

    margin: FloatArray
    best_sign: npt.NDArray[np.int32]
    best_margin: FloatArray


def effective_upper_bounds(T_min: npt.ArrayLike, T_max: npt.ArrayLike) -> FloatArray:
    """T_max where finite, ``MAX_FORCE_RATIO * T_min`` where infinite (as the feasibility engines).

    Parameters
    ----------
    T_min, T_max
        Shape (n,): drive force bounds (N or N·m), 0 < T_min <= T_max, T_max may be inf.

    Raises
    ------
    RpmapError
        For bounds :class:`rpmap.feasibility.DriveBounds` refuses.
    """

    bounds = DriveBounds(np.asarray(T_min, dtype=np.float64), np.asarray(T_max, dtype=np.float64))
    return np.asarray(bounds.T_max_eff, dtype=np.float64)


def check_weights(weights: npt.ArrayLike | None, m: int) -> FloatArray:
    """Shape (m,): the load-norm weights (None: ones; one value: all equal); raises PoseError
    unless finite and > 0."""
    if weights is None:
        return np.ones(m)
    w = np.asarray(weights, dtype=float).reshape(-1)
    if w.size == 1:
        w = np.full(m, float(w[0]))
    if w.size != m:
        raise PoseError(f"capacity weights: expected {m} values, got {w.size}")
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise PoseError(f"capacity weights must be finite and > 0, got {w.tolist()}")
    return w


def check_load(
    load: LoadSet | npt.ArrayLike | None, P: int, m: int
) -> tuple[FloatArray, float, FloatArray]:
    """(F (P, m), ball radius, box half-widths (m,)) in load units; raises PoseError for a
    wrong shape, non-finite or negative values."""
    if load is None:
        load = LoadSet()
    elif not isinstance(load, LoadSet):
        load = LoadSet(F=np.asarray(load, dtype=float))
    F = np.zeros((P, m)) if load.F is None else np.asarray(load.F, dtype=float)
    if F.ndim == 1:
        F = np.broadcast_to(F, (P, F.size))
    if F.shape != (P, m):
        raise PoseError(f"load F must have shape ({m},) or ({P}, {m}), got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise PoseError("load F must be finite")
    ball = float(load.ball)
    if not (math.isfinite(ball) and ball >= 0):
        raise PoseError(f"load ball radius must be finite and >= 0, got {load.ball}")
    box = np.zeros(m) if load.box is None else np.asarray(load.box, dtype=float).reshape(-1)
    if box.size == 1 and m > 1:
        box = np.full(m, float(box[0]))
    if box.shape != (m,) or not (np.all(np.isfinite(box)) and np.all(box >= 0)):
        raise PoseError(f"load box half-widths must be {m} finite values >= 0, got {box.tolist()}")
    return F, ball, box


def facet_normals(
    generators: FloatArray, method: str = "auto"
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Unit normals of the hyperplanes spanned by every (m-1)-subset of the generators.

    Parameters
    ----------
    generators
        Shape (P, n, m): row i is generator i (here the weighted row i of J⁺, sign +1).
    method
        ``"primal"``: the generalised cross product of the subset's m-1 generators (m
        determinants of size m-1); ``"dual"``: through N, an orthonormal basis of null(Gᵀ)
        (n x r, r = n - m) — the vector a = G c vanishes on the subset I and satisfies Nᵀ a = 0,
        so on the complement K (r+1 drives) it is the generalised cross product of N_K (r+1
        determinants of size r), and c = V Σ⁻¹ Uᵀ a (Gale duality); valid only where G has full
        rank m. ``"auto"``: dual when m >= 4 and r < m - 1 (the octapod: r = 2, m = 6; about
        half the time of primal), else primal.

    Returns
    -------
    normals
        Shape (P, Q, m), Q = C(n, m-1), subsets in ``itertools.combinations`` order: unit normals
        (zeros where degenerate; arbitrary at poses where G has rank < m, which the callers
        treat as flat).
    valid
        Shape (P, Q) bool: the subset spans a hyperplane — primal: the volume of the subset's
        generators relative to the product of their norms, dual: the norm of the cross product
        of N_K (N orthonormal), above ``DEGENERATE_SUBSET_TOLERANCE``.
    """
    G = np.asarray(generators, dtype=float)
    P, n, m = G.shape
    if m == 1:
        return np.ones((P, 1, 1)), np.ones((P, 1), dtype=bool)
    r = n - m
    if method == "auto":
        # closed-form cross products for m <= 3; determinants of the smaller size otherwise
        method = "dual" if m >= 4 and 0 <= r < m - 1 else "primal"
    subsets = np.array(list(itertools.combinations(range(n), m - 1)), dtype=np.int64)
    if method == "primal":
        B = G[:, subsets, :]  # (P, Q, m-1, m): rows are the subset's generators
        cof = generalised_cross(np.swapaxes(B, -1, -2))
        scale = np.prod(np.linalg.norm(B, axis=-1), axis=-1)
    elif method == "dual":
        if r < 0:
            raise PoseError(f"dual facet normals need n >= m, got n={n}, m={m}")
        complements = np.array(
            [[i for i in range(n) if i not in set(I)] for I in subsets], dtype=np.int64
        )
        U, sigma, Vt = np.linalg.svd(G, full_matrices=True)  # G = U Σ Vᵀ
        N = U[:, :, m:]  # (P, n, r) orthonormal basis of null(Gᵀ)
        N_K = N[:, complements, :]  # (P, Q, r+1, r)
        a_K = generalised_cross(N_K)  # (P, Q, r+1)
        # c = V Σ⁻¹ U_mᵀ a with a zero outside K
        Um_K = U[:, complements, :m]  # (P, Q, r+1, m)
        y = np.einsum("pqkm,pqk->pqm", Um_K, a_K)
        safe = np.where(sigma > 0, sigma, 1.0)
        cof = np.einsum("pmj,pqm->pqj", Vt, y / safe[:, None, :])
        norm_a = np.linalg.norm(a_K, axis=-1)
        # N is orthonormal: its minors are O(1), exact dependence gives ~1e-16 (an absolute
        # test: a relative one fails where N_K itself is ~0, e.g. parallel rows in I)
        valid_dual = norm_a > DEGENERATE_SUBSET_TOLERANCE
        norm = np.linalg.norm(cof, axis=-1)
        valid = valid_dual & (norm > 0)
        normals = np.where(valid[..., None], cof / np.where(valid, norm, 1.0)[..., None], 0.0)
        return normals, valid
    else:
        raise PoseError(f"facet method must be 'auto', 'primal' or 'dual', got {method!r}")
    norm = np.linalg.norm(cof, axis=-1)
    valid = norm > DEGENERATE_SUBSET_TOLERANCE * scale
    normals = np.where(valid[..., None], cof / np.where(valid, norm, 1.0)[..., None], 0.0)
    return normals, valid


def capacity_margin(
    jacobians: npt.ArrayLike,
    signs: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    load: LoadSet | npt.ArrayLike | None = None,
    weights: npt.ArrayLike | None = None,
    facet_method: str = "auto",
) -> FloatArray:
    """Capacity margin of every sign vector at every pose (hyperplane shifting, exact).

    Parameters
    ----------
    jacobians
        Shape (P, n, m): J⁺ = dΦ/dX at P poses (finite; mask unreachable poses first).
    signs
        Shape (S, n): sign vectors (+1/-1), e.g. :func:`rpmap.signs.sign_matrix`.
    T_min, T_max
        Shape (n,): bounds of T_as = D(s) T_a (N or N·m), 0 < T_min <= T_max; infinite T_max is
        replaced by ``MAX_FORCE_RATIO * T_min`` (see :func:`effective_upper_bounds`).
    load
        The required loads: None (F = 0), an (m,) or (P, m) load F, or a :class:`LoadSet`.
    weights
        Shape (m,) > 0 or None (ones): the margin is measured in ``‖diag(weights) F‖₂``.
    facet_method
        How the facet normals are computed, see :func:`facet_normals` (same result).

    Returns
    -------
    numpy.ndarray
        Shape (P, S) float64: the margin (module docstring), -inf where J⁺ is rank-deficient.

    Raises
    ------
    PoseError
        Malformed shapes, non-finite Jacobians or loads, bad weights.
    RpmapError
        Bad drive bounds.
    """
    J = np.asarray(jacobians, dtype=float)
    if J.ndim != 3:
        raise PoseError(f"jacobians must have shape (P, n, m), got {J.shape}")
    P, n, m = J.shape
    if m < 1 or n < 1:
        raise PoseError(f"jacobians must have n >= 1 drives and m >= 1 coordinates, got {J.shape}")
    if not np.all(np.isfinite(J)):
        raise PoseError("jacobians must be finite; mask unreachable poses before")
    s = np.asarray(signs)
    if s.ndim != 2 or s.shape[1] != n or not np.all(np.abs(s) == 1):
        raise PoseError(f"signs must have shape (S, {n}) with entries +1/-1, got {s.shape}")
    s = s.astype(float)
    T_min = np.asarray(T_min, dtype=float).reshape(-1)
    if T_min.size == 1 and n > 1:
        T_min = np.full(n, float(T_min[0]))
    if T_min.size != n:
        raise RpmapError(f"drive bounds: {T_min.size} values of T_min for {n} drives")
    T_max = np.asarray(T_max, dtype=float).reshape(-1)
    if T_max.size == 1 and n > 1:
        T_max = np.full(n, float(T_max[0]))
    if T_max.size != n:
        raise RpmapError(f"drive bounds: {T_max.size} values of T_max for {n} drives")
    T_hi = effective_upper_bounds(T_min, T_max)
    mid = 0.5 * (T_min + T_hi)
    half = 0.5 * (T_hi - T_min)
    w = check_weights(weights, m)
    F, ball, box = check_load(load, P, m)

    G = J * w[None, None, :]  # weighted generators with s = +1: g_i = diag(w) J⁺_i
    margin = np.full((P, len(s)), np.inf)
    if P == 0 or len(s) == 0:
        return margin
    if n < m:  # fewer drives than coordinates: W_s is flat at every pose
        margin[:] = -np.inf
        return margin
    sv = np.linalg.svd(G, compute_uv=False)
    flat = sv[:, -1] <= RANK_TOLERANCE * sv[:, 0]
    normals, valid = facet_normals(G, facet_method)  # (P, Q, m), (P, Q)
    Q = normals.shape[1]
    A = np.einsum("pqm,pnm->pqn", normals, G)  # c·g_i for s = +1, (P, Q, n)
    # support half-width of W along ±c (independent of s), minus the enlargement's support
    H = np.abs(A) @ half - ball - np.abs(normals) @ (w * box)
    cF = np.einsum("pqm,pm->pq", normals, F * w)
    H = np.where(valid, H, np.inf)
    # [c·g_i mid_i | -c·F]: one product with [s, 1] gives c·centre(W_s) - c·F
    S = len(s)
    lhs = np.concatenate([A * mid, -cF[..., None]], axis=2).reshape(P * Q, n + 1)
    rhs = np.concatenate([s.T, np.ones((1, S))], axis=0)  # (n + 1, S)
    pose_block = max(1, BLOCK_ENTRIES // max(1, Q * S))
    # one block's products, reused: a new 2 MiB array per block is a fresh mmap for glibc, and
    # its page faults cost 10 % of a capacity map's time (benchmarks/RESULTS.md)
    buffer = np.empty((min(P, pose_block) * Q, S))
    for p0 in range(0, P, pose_block):
        p1 = min(P, p0 + pose_block)
        # one 2-D matrix product (BLAS) per block: (p·Q, n+1) @ (n+1, S)
        flat_value = buffer[: (p1 - p0) * Q]
        np.matmul(lhs[p0 * Q : p1 * Q], rhs, out=flat_value)
        value = flat_value.reshape(p1 - p0, Q, S)
        # min over ±c of h_W(±c) - (±c)·F - h_B(c) = H - |c·centre - c·F|
        np.abs(value, out=value)
        np.subtract(value, H[p0:p1, :, None], out=value)
        block = margin[p0:p1]
        np.max(value, axis=1, out=block)
        np.negative(block, out=block)
    flat |= ~valid.any(axis=1)
    margin[flat] = -np.inf
    return margin


def best_signs(margin: FloatArray) -> tuple[npt.NDArray[np.int32], FloatArray]:
    """Best sign vector per pose by capacity margin.

    Parameters
    ----------
    margin
        Shape (P, S): margins, NaN for untested poses.

    Returns
    -------
    best_sign
        Shape (P,) int32: argmax over S (lowest index among ties: with F = 0, where s and -s tie,
        the canonical one), -1 where no margin is finite.
    best_margin
        Shape (P,): the maximum (NaN for untested poses, -inf for rank-deficient ones).
    """
    margin = np.asarray(margin, dtype=float)
    P = margin.shape[0]
    untested = np.all(np.isnan(margin), axis=1) if margin.shape[1] else np.ones(P, dtype=bool)
    filled = np.where(np.isnan(margin), -np.inf, margin)
    best = filled.argmax(axis=1).astype(np.int32) if margin.shape[1] else np.zeros(P, np.int32)
    best_margin = filled[np.arange(P), best] if margin.shape[1] else np.full(P, -np.inf)
    best_margin = np.where(untested, np.nan, best_margin)
    best = np.where(np.isfinite(best_margin), best, -1).astype(np.int32)
    return best, best_margin


def margin_unit(
    angular: tuple[bool, ...] | list[bool], weights: npt.ArrayLike | None = None
) -> str:
    """Unit of the capacity margin for coordinates of kind ``angular`` and ``weights``.

    "N" for length coordinates only, "N·m" for angles only (unit weights), else a description of
    the weighted norm.
    """
    angular = [bool(a) for a in angular]
    unit_weights = weights is None or np.allclose(np.asarray(weights, dtype=float), 1.0)
    if unit_weights and not any(angular):
        return "N"
    if unit_weights and all(angular):
        return "N·m"
    return "weighted (‖diag(w)·F‖, F in N and N·m)"


def capacity_for_chunk(
    robot: Robot,
    jacobians: npt.ArrayLike,
    signs: npt.ArrayLike,
    load: LoadSet | npt.ArrayLike | None = None,
    weights: npt.ArrayLike | None = None,
    tested: npt.ArrayLike | None = None,
    T_min: npt.ArrayLike | None = None,
    T_max: npt.ArrayLike | None = None,
) -> dict[str, np.ndarray]:
    """Capacity datasets of one chunk of a map, ready to store (called from :mod:`rpmap.jobs`).

    Parameters
    ----------
    robot
        Provides ``T_min``, ``T_max`` (n,) unless given explicitly.
    jacobians
        Shape (P, n, m): J⁺ at the chunk's poses; rows of untested poses may be NaN.
    signs
        Shape (S, n) int8 sign matrix; rows that disagree with ``robot.fixed_signs`` (a
        cable's +1) get margin NaN.
    load, weights
        As :func:`capacity_margin`.
    tested
        Shape (P,) bool: poses to evaluate (reachable, non-singular); None: every pose with a
        finite Jacobian.
    T_min, T_max
        Override ``robot.T_min`` / ``robot.T_max``.

    Returns
    -------
    dict
        ``"margin"`` (P, S) float32 (NaN untested), ``"best_sign"`` (P,) int32 (-1 none),
        ``"best_margin"`` (P,) float32 — the datasets /capacity/margin, /capacity/best_sign,
        /capacity/best_margin.
    """
    J = np.asarray(jacobians, dtype=float)
    P = J.shape[0]
    S = int(np.shape(signs)[0])
    if tested is None:
        tested = np.all(np.isfinite(J), axis=(1, 2))
    tested = np.asarray(tested, dtype=bool).reshape(P)
    T_min = robot.T_min if T_min is None else T_min
    T_max = robot.T_max if T_max is None else T_max
    if load is not None and not isinstance(load, LoadSet):
        load = LoadSet(F=np.asarray(load, dtype=float))
    if load is not None and load.F is not None and np.ndim(load.F) == 2:
        load = LoadSet(F=np.asarray(load.F)[tested], ball=load.ball, box=load.box)
    fixed = np.asarray(getattr(robot, "fixed_signs", np.zeros(J.shape[1])), dtype=np.int8)
    # sign vectors that disagree with a fixed drive sign are not evaluated (margin NaN)
    allowed = np.all((fixed == 0) | (np.asarray(signs) == fixed), axis=1)
    if tested.all() and allowed.all():  # a map's usual chunk: no copy into a NaN table
        margin = capacity_margin(J, np.asarray(signs), T_min, T_max, load, weights)
    else:
        margin = np.full((P, S), np.nan)
        if tested.any() and allowed.any():
            margin[np.ix_(tested, allowed)] = capacity_margin(
                J[tested], np.asarray(signs)[allowed], T_min, T_max, load, weights
            )
    best, best_margin = best_signs(margin)
    return {
        "margin": margin.astype(np.float32),
        "best_sign": best,
        "best_margin": best_margin.astype(np.float32),
    }


def evaluate_capacity(
    jacobians: npt.ArrayLike,
    signs: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    load: LoadSet | npt.ArrayLike | None = None,
    weights: npt.ArrayLike | None = None,
) -> CapacityResult:
    """:func:`capacity_margin` plus :func:`best_signs` in one result."""
    margin = capacity_margin(jacobians, signs, T_min, T_max, load, weights)
    best, best_margin = best_signs(margin)
    return CapacityResult(margin=margin, best_sign=best, best_margin=best_margin)


def capacity_attrs(
    angular: tuple[bool, ...], load: LoadSet | None, weights: npt.ArrayLike | None
) -> dict[str, object]:
    """Attributes of /capacity/margin: unit, weights (m,), load (dict), method, tolerances.

    Parameters
    ----------
    angular
        ``robot.angular``: per coordinate, whether it is an angle.
    load, weights
        As given to :func:`capacity_margin` (None: no load, unit weights).
    """
    w = check_weights(weights, len(angular))
    return {
        "unit": margin_unit(tuple(angular), w),
        "weights": w,
        "load": (load if load is not None else LoadSet()).as_attrs(),
        "method": "hyperplane shifting over the (m-1)-subsets of the generators s_i J⁺_i",
        "tolerances": {
            "DEGENERATE_SUBSET_TOLERANCE": DEGENERATE_SUBSET_TOLERANCE,
            "RANK_TOLERANCE": RANK_TOLERANCE,
        },
    }
