"""Search for one sign vector that serves a whole cycle (thesis 4.2.2.2–4.2.2.3).

A sign vector ``s`` serves the cycle when the QP (4.2.9) — equivalently its constraint set, an LP
feasibility problem — is feasible at every point p::

    ∃ T_as:  J⁺_pᵀ D(s) T_as = F_X,p ,   T_min ≤ T_as ≤ T_max.

Candidate sets (4.2.2.3):

- **A** (:func:`candidate_set_a`): at a point, for each (n−m)-subset Z of drives set ``T_j = 0``
  for j ∈ Z (4.2.11) and solve the square rest ``J⁺_Cᵀ T_C = F_X`` (C the other m drives); every
  unique solution gives the signs of the m entries in C, and every filling ±1 of the zeros (and of
  entries of T_C that come out zero) is a candidate. It misses nothing: if s is feasible at p,
  the polyhedron ``{T : J⁺ᵀT = F_X, D(s)T ≥ 0}`` is non-empty and pointed (it lies in an orthant),
  so it has a vertex; a vertex has n linearly independent active constraints — the m equalities
  and ≥ n−m zero entries — hence it is the unique solution for some (n−m)-subset Z with a
  non-singular square rest, and its non-zero entries carry the signs of s. T_min > 0 and T_max
  only shrink the feasible set, so A ⊇ {s feasible at p}. (Where J⁺ has rank < m at p, or F_X = 0,
  the argument needs no basis: we then return all 2ⁿ vectors for that point.)
- **B** (:func:`candidate_set_b`): the most frequent sign vectors of the minimum-norm solutions
  (4.2.12) along the cycle, plus their one-entry neighbours. Fast, may miss.

Exact set (:func:`find_sign_vectors` with ``method="exact"``): the set of s feasible at every
point is the intersection of the per-point feasible sets. We build it incrementally, without
enumerating 2ⁿ LPs: (1) the intersection over all points of the (cheap, linear-algebra-only)
supersets A_p — a superset of the answer; (2) each surviving candidate is tested by an LP at each
point, visiting points in a coarse-to-fine order (0, P/2, P/4, 3P/4, …) so that a failing
candidate is usually dropped after a few LPs. The result is exact up to the LP's verdicts: a
candidate whose LP is undecided at some point is reported as undecided, never dropped silently.
Most LPs of step (2) say "feasible"; they are replaced by vectorised certificates
(:func:`rpmap.forces.vertex.certify_feasible`: a verified vertex of the feasible set, for small
n − m), and the LP runs only where no certificate is found — the verdicts are the LP's.

When no single s works, :func:`plan_sign_switches` splits the cycle into the fewest intervals each
served by one s: greedily take, from the current point, the sign vector with the longest feasible
run (optimal for the number of switches by the usual exchange argument: any other choice ends no
later), then move each switch to the point of the overlap of consecutive intervals where |F_X| is
smallest. :func:`violations` measures how far a sign vector misses at each point: the LP minimum of
the bound relaxation δ ≥ 0 with ``T_min − δ ≤ T_as ≤ T_max + δ`` (N or N·m).

Sign-vector indices follow the contract: drive i has sign −1 iff bit (n−1−i) of k is set.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.optimize import linprog

from rpmap._typing import FloatArray, IntArray
from rpmap.errors import PoseError
from rpmap.forces.distribution import (
    DEFAULT_SOLVER,
    STATUS_SOLVED,
    DistributionResult,
    _as_bounds,
    _as_inputs,
    distribute_forces_many,
    lp_feasible,
    minimum_norm_forces,
)
from rpmap.forces.vertex import certify_feasible
from rpmap.signs import (
    admissible_mask,
    drive_bits,
    sign_index,
    sign_matrix,
    sign_string,
    sign_vector,
)

#: An entry of a basic solution with ``|T_j| ≤ ZERO_TOL · max|T|`` counts as zero (both signs kept).
ZERO_TOL = 1e-9
#: A square (m×m) subsystem of candidate set A with a larger condition number counts as singular.
SQUARE_COND_MAX = 1e12
#: Largest n for which per-point masks over all 2ⁿ sign vectors are built.
MAX_DRIVES = 20
#: Objectives for choosing among the feasible sign vectors.
OBJECTIVES = ("peak", "energy")


def _check_n(n: int) -> None:
    if n > MAX_DRIVES:
        raise PoseError(f"sign-vector search supports up to {MAX_DRIVES} drives, got n = {n}")


def candidate_mask_a(jacobians: npt.ArrayLike, F_X: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Candidate set A (4.2.10–4.2.11) at every point, as a mask.

    Parameters
    ----------
    jacobians
        Shape (P, n, m): J⁺ per point.
    F_X
        Shape (P, m) or (m,): load per point (N, N·m).

    Returns
    -------
    numpy.ndarray
        Shape (P, 2ⁿ) bool: ``mask[p, k]`` — sign vector k is in A at point p. All True at points
        where no m×m subsystem is regular (rank-deficient J⁺) or F_X = 0.
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, m = J.shape
    _check_n(n)
    S = 2**n
    mask = np.zeros((P, S), dtype=bool)
    any_basis = np.zeros(P, dtype=bool)
    weights = drive_bits(n)
    for combination in itertools.combinations(range(n), m):
        C = np.array(combination)
        Z = np.setdiff1d(np.arange(n), C)
        A = np.transpose(J[:, C, :], (0, 2, 1))  # (P, m, m): J⁺_Cᵀ
        with np.errstate(all="ignore"):
            cond = np.linalg.cond(A)
        regular = np.isfinite(cond) & (cond < SQUARE_COND_MAX)
        if not np.any(regular):
            continue
        idx = np.flatnonzero(regular)
        any_basis[idx] = True
        T_C = np.linalg.solve(A[idx], F[idx][..., None])[..., 0]  # (K, m)
        scale = np.max(np.abs(T_C), axis=1, keepdims=True)
        zero = np.abs(T_C) <= ZERO_TOL * scale
        base = np.sum(np.where((T_C < 0) & ~zero, weights[C][None, :], 0), axis=1)  # (K,)
        clean = ~np.any(zero, axis=1)
        # Fillings of the zeroed drives Z, vectorised over points with no extra zero.
        fills = np.array(
            [
                sum(int(w) for w, b in zip(weights[Z], bits, strict=True) if b)
                for bits in itertools.product((0, 1), repeat=len(Z))
            ],
            dtype=np.int64,
        )
        ci = idx[clean]
        mask[ci[:, None], base[clean][:, None] + fills[None, :]] = True
        # Points where some entry of T_C is zero as well: fill those bits too.
        for j in np.flatnonzero(~clean):
            free_w = list(weights[Z]) + list(weights[C][zero[j]])
            for bits in itertools.product((0, 1), repeat=len(free_w)):
                k = int(base[j]) + sum(int(w) for w, b in zip(free_w, bits, strict=True) if b)
                mask[idx[j], k] = True
    zero_load = np.all(F == 0, axis=1)
    mask[~any_basis | zero_load] = True
    return mask


def candidate_set_a(
    jacobians: npt.ArrayLike, F_X: npt.ArrayLike, points: npt.ArrayLike = (0,)
) -> IntArray:
    """Candidate set A at the chosen points (intersection when several), sorted indices.

    Parameters
    ----------
    jacobians
        Shape (P, n, m).
    F_X
        Shape (P, m) or (m,).
    points
        Indices of the points where A is built; the thesis builds it at one point and suggests
        intersecting with further points.
    """
    J, F = _as_inputs(jacobians, F_X)
    pts = np.atleast_1d(np.asarray(points, dtype=np.int64))
    mask = candidate_mask_a(J[pts], F[pts])
    return np.flatnonzero(np.all(mask, axis=0)).astype(np.int64)


def intersect_candidate_sets_a(
    jacobians: npt.ArrayLike, F_X: npt.ArrayLike, chunk: int = 64
) -> IntArray:
    """Intersection over all points of candidate set A, in chunks of points (bounded memory).

    A superset of the sign vectors feasible along the whole cycle; sorted indices.
    """
    J, F = _as_inputs(jacobians, F_X)
    keep = np.ones(2 ** J.shape[1], dtype=bool)
    for start in range(0, J.shape[0], chunk):
        keep &= np.all(candidate_mask_a(J[start : start + chunk], F[start : start + chunk]), axis=0)
        if not keep.any():
            break
    return np.flatnonzero(keep).astype(np.int64)


def candidate_set_b(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    n_most_frequent: int = 3,
    neighbours: bool = True,
) -> IntArray:
    """Candidate set B: most frequent signs of the minimum-norm solutions (4.2.12), + neighbours.

    Parameters
    ----------
    jacobians
        Shape (P, n, m).
    F_X
        Shape (P, m) or (m,).
    n_most_frequent
        How many of the most frequent sign vectors to take (ties broken by lower index).
    neighbours
        Add every sign vector that differs from a taken one in one entry.

    Returns
    -------
    numpy.ndarray
        Sorted indices. Entries of exactly zero count as '+'.
    """
    J, F = _as_inputs(jacobians, F_X)
    n = J.shape[1]
    T = minimum_norm_forces(J, F)
    ok = np.all(np.isfinite(T), axis=1)
    if not np.any(ok):
        return np.zeros(0, dtype=np.int64)
    k = sign_index(T[ok])
    values, counts = np.unique(k, return_counts=True)
    order = np.lexsort((values, -counts))
    chosen = set(int(v) for v in values[order[:n_most_frequent]])
    if neighbours:
        chosen |= {c ^ (1 << i) for c in chosen for i in range(n)}
    return np.array(sorted(chosen), dtype=np.int64)


def coarse_to_fine_order(P: int) -> IntArray:
    """Point indices 0, P/2, P/4, 3P/4, … (every index once): failing candidates drop early."""
    order: list[int] = []
    seen = np.zeros(P, dtype=bool)
    step = 1 << max(0, int(np.ceil(np.log2(max(P, 1)))))
    while step >= 1:
        for p in range(0, P, step):
            if not seen[p]:
                seen[p] = True
                order.append(p)
        step //= 2
    return np.array(order, dtype=np.int64)


def violations(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    sign: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
) -> FloatArray:
    """Minimal bound relaxation δ per point for sign s (0 where s is feasible).

    ``δ_p = min δ ≥ 0  s.t.  ∃ T_as: J⁺ᵀD(s)T_as = F_X, T_min − δ ≤ T_as ≤ T_max + δ`` (N, N·m).
    δ > T_min,i for the drive that limits means that drive would have to change sign.

    Returns
    -------
    numpy.ndarray
        Shape (P,); NaN where the LP fails (e.g. F_X outside the range of J⁺ᵀ at a singular point).
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, m = J.shape
    lo, hi = _as_bounds(T_min, T_max, n)
    s = np.asarray(sign, dtype=float)
    finite_hi = np.isfinite(hi)
    # variables [T_as (n), δ]; -T_as - δ ≤ -lo ; T_as - δ ≤ hi (finite only)
    A_ub = np.vstack(
        [
            np.hstack([-np.eye(n), -np.ones((n, 1))]),
            np.hstack([np.eye(n)[finite_hi], -np.ones((int(finite_hi.sum()), 1))]),
        ]
    )
    b_ub = np.concatenate([-lo, hi[finite_hi]])
    c = np.zeros(n + 1)
    c[-1] = 1.0
    out = np.full(P, np.nan)
    for p in range(P):
        A_eq = np.hstack([J[p].T * s[None, :], np.zeros((m, 1))])
        res = linprog(
            c,
            A_ub=A_ub,
            b_ub=b_ub,
            A_eq=A_eq,
            b_eq=F[p],
            bounds=[(None, None)] * n + [(0, None)],
            method="highs",
        )
        if res.status == 0:
            out[p] = max(0.0, float(res.fun))
    return out


@dataclass(frozen=True)
class SignFailure:
    """How one sign vector misses the cycle.

    Attributes
    ----------
    sign_index
        Index of the sign vector.
    n_feasible
        Number of points where it is feasible.
    failing_points
        Indices (K,) of the points where the LP says infeasible.
    violation
        Shape (K,): minimal bound relaxation δ at those points (see :func:`violations`).
    """

    sign_index: int
    n_feasible: int
    failing_points: IntArray
    violation: FloatArray


@dataclass(frozen=True)
class SignInterval:
    """Points ``start ≤ p < stop`` served by sign vector ``sign_index`` (−1: none works)."""

    start: int
    stop: int
    sign_index: int


@dataclass(frozen=True)
class SignSearchResult:
    """Outcome of :func:`find_sign_vectors`.

    Attributes
    ----------
    n
        Number of drives.
    method
        "exact", "A" or "B".
    candidates
        Sorted indices of the candidates that were tested.
    feasible
        Indices of the sign vectors feasible (LP) at every point, sorted.
    undecided
        Indices never refuted but undecided by the LP at some point.
    objective
        "peak" (max |T| over the cycle, N) or "energy" (Σ_p T_pᵀT_p, N²).
    objective_values
        Shape like ``feasible``: objective of each feasible sign vector from the QP solutions
        (inf where the QP was not solved and verified at every point).
    chosen
        Index of the feasible sign vector with the smallest objective, or None.
    distribution
        QP solution along the cycle for ``chosen`` (None if nothing chosen).
    failures
        When nothing is feasible: the best candidates (most feasible points) and where they fail.
    """

    n: int
    method: str
    candidates: IntArray
    feasible: IntArray
    undecided: IntArray
    objective: str
    objective_values: FloatArray
    chosen: int | None
    distribution: DistributionResult | None
    failures: tuple[SignFailure, ...] = field(default=())

    def sign_strings(self) -> list[str]:
        """Feasible sign vectors as '+-' strings."""
        return [sign_string(int(k), self.n) for k in self.feasible]


#: Points per block of the coarse-to-fine candidate filter (doubling from the first block): the
#: vectorised certificates of a block are computed only for the candidates still alive.
FIRST_BLOCK = 8


def _filter_candidates(
    J: FloatArray, F: FloatArray, candidates: IntArray, lo: FloatArray, hi: FloatArray
) -> tuple[IntArray, IntArray, dict[int, list[int]]]:
    """Test candidates at points in coarse-to-fine order; drop at the first infeasible point.

    Points are visited in blocks (8, 16, 32, … points of the coarse-to-fine order); in a block,
    :func:`rpmap.forces.vertex.certify_feasible` certifies (vectorised) the (candidate, point)
    pairs it can, and the LP decides the others — the verdicts are the LP's.
    """

    P, n, _ = J.shape
    alive = {int(k): True for k in candidates}
    undecided: set[int] = set()
    refuted_at: dict[int, list[int]] = {}
    order = coarse_to_fine_order(P)
    size = FIRST_BLOCK
    start = 0
    while start < P:
        block = order[start : start + size]
        start += size
        size *= 2
        live = [k for k, a in alive.items() if a]
        if not live:
            break
        live_signs = np.array([sign_vector(k, n) for k in live])
        certified = certify_feasible(J[block], F[block], live_signs, lo, hi)  # (K, len(block))
        for b, p in enumerate(block):
            for i, k in enumerate(live):
                if not alive[k] or certified[i, b]:
                    continue
                verdict = lp_feasible(J[p].T * live_signs[i][None, :], F[p], lo, hi)
                if verdict is False:
                    alive[k] = False
                    refuted_at.setdefault(k, []).append(int(p))
                elif verdict is None:
                    undecided.add(k)
    feasible = np.array(
        sorted(k for k, a in alive.items() if a and k not in undecided), dtype=np.int64
    )
    und = np.array(sorted(k for k in undecided if alive[k]), dtype=np.int64)
    return feasible, und, refuted_at


def feasibility_mask(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    candidates: npt.ArrayLike | None = None,
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Exact per-point feasible sets: LP at every point for every A_p candidate.

    Parameters
    ----------
    candidates
        Optional indices to restrict to (default: all of A_p at each point).

    Returns
    -------
    (feasible, undecided)
        Two (P, 2ⁿ) bool masks.
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, _ = J.shape
    lo, hi = _as_bounds(T_min, T_max, n)
    cand = candidate_mask_a(J, F)
    if candidates is not None:
        keep = np.zeros(2**n, dtype=bool)
        keep[np.asarray(candidates, dtype=np.int64)] = True
        cand &= keep[None, :]

    feasible = np.zeros_like(cand)
    undecided = np.zeros_like(cand)
    S = sign_matrix(n)
    columns = np.flatnonzero(cand.any(axis=0))
    feasible[:, columns] = certify_feasible(J, F, S[columns], lo, hi).T & cand[:, columns]
    for p in range(P):
        for k in np.flatnonzero(cand[p] & ~feasible[p]):
            verdict = lp_feasible(J[p].T * S[k][None, :], F[p], lo, hi)
            feasible[p, k] = verdict is True
            undecided[p, k] = verdict is None
    return feasible, undecided


def _objective(result: DistributionResult, objective: str) -> float:
    if not np.all(result.status == STATUS_SOLVED):
        return float("inf")
    if objective == "peak":
        return float(np.max(np.abs(result.T)))
    return float(np.sum(result.T**2))


def find_sign_vectors(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    *,
    method: str = "exact",
    objective: str = "peak",
    point: int = 0,
    n_most_frequent: int = 3,
    n_failures: int = 3,
    solver: str = DEFAULT_SOLVER,
    fixed_signs: npt.ArrayLike | None = None,
) -> SignSearchResult:
    """All sign vectors serving the whole cycle, and the best one by an objective (alg. 4.2.2.2).

    Parameters
    ----------
    jacobians
        Shape (P, n, m): J⁺ along the cycle.
    F_X
        Shape (P, m) or (m,): load F_X along the cycle (N, N·m).
    T_min, T_max
        Shape (n,) or scalar: bounds on D(s)T (T_max may be inf).
    method
        "exact" (intersection of A over all points, then LP filtering: exact), "A" (candidate set
        A at ``point``, then LP filtering: also exact, slower), "B" (candidate set B, may miss).
    objective
        "peak" (smallest max |T| over the cycle) or "energy" (smallest Σ TᵀT).
    point
        Point for method "A".
    n_most_frequent
        For method "B".
    n_failures
        How many best-but-failing candidates to analyse when nothing is feasible.
    solver
        QP solver for the distribution of the feasible candidates.
    fixed_signs
        Shape (n,): drives whose force sign is fixed (+1, −1; 0 free, a cable's +1); only the
        sign vectors that agree with it are candidates. None: all drives free.
    """
    J, F = _as_inputs(jacobians, F_X)
    P, n, _ = J.shape
    _check_n(n)
    lo, hi = _as_bounds(T_min, T_max, n)
    if objective not in OBJECTIVES:
        raise PoseError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    if method == "exact":
        candidates = intersect_candidate_sets_a(J, F)
    elif method == "A":
        if not 0 <= point < P:
            raise PoseError(f"point must be in [0, {P}), got {point}")
        candidates = candidate_set_a(J, F, (point,))
    elif method == "B":
        candidates = candidate_set_b(J, F, n_most_frequent=n_most_frequent)
    else:
        raise PoseError(f"method must be 'exact', 'A' or 'B', got {method!r}")
    if fixed_signs is not None:
        candidates = candidates[admissible_mask(fixed_signs)[candidates]]
    feasible, undecided, _ = _filter_candidates(J, F, candidates, lo, hi)
    values = np.full(feasible.shape, np.inf)
    results: list[DistributionResult] = distribute_forces_many(
        J, F, [sign_vector(int(k), n) for k in feasible], lo, hi, solver=solver
    )
    for i, res in enumerate(results):
        values[i] = _objective(res, objective)
    chosen = None
    distribution = None
    if feasible.size and np.any(np.isfinite(values)):
        i = int(np.argmin(values))
        chosen, distribution = int(feasible[i]), results[i]
    failures: tuple[SignFailure, ...] = ()
    if feasible.size == 0:
        mask = None
        if fixed_signs is not None:
            mask, _ = feasibility_mask(J, F, lo, hi)
            mask &= admissible_mask(fixed_signs)
        failures = analyse_failures(J, F, lo, hi, n_failures=n_failures, feasible_mask=mask)
    return SignSearchResult(
        n=n,
        method=method,
        candidates=candidates,
        feasible=feasible,
        undecided=undecided,
        objective=objective,
        objective_values=values,
        chosen=chosen,
        distribution=distribution,
        failures=failures,
    )


def analyse_failures(
    jacobians: npt.ArrayLike,
    F_X: npt.ArrayLike,
    T_min: npt.ArrayLike,
    T_max: npt.ArrayLike,
    n_failures: int = 3,
    feasible_mask: npt.NDArray[np.bool_] | None = None,
) -> tuple[SignFailure, ...]:
    """The sign vectors feasible at the most points, with where and by how much they fail."""
    J, F = _as_inputs(jacobians, F_X)
    n = J.shape[1]
    if feasible_mask is None:
        feasible_mask, _ = feasibility_mask(J, F, T_min, T_max)
    counts = feasible_mask.sum(axis=0)
    order = np.lexsort((np.arange(counts.size), -counts))[:n_failures]
    out = []
    for k in order:
        if counts[k] == 0:
            break
        failing = np.flatnonzero(~feasible_mask[:, k])
        delta = violations(J[failing], F[failing], sign_vector(int(k), n), T_min, T_max)
        out.append(SignFailure(int(k), int(counts[k]), failing.astype(np.int64), delta))
    return tuple(out)


def plan_sign_switches(
    feasible_mask: npt.NDArray[np.bool_], F_X: npt.ArrayLike
) -> tuple[SignInterval, ...]:
    """Fewest sign switches along the cycle (greedy longest run), switches where |F_X| is smallest.

    Parameters
    ----------
    feasible_mask
        Shape (P, S) bool: sign vector k feasible at point p (e.g. from :func:`feasibility_mask`).
    F_X
        Shape (P, m): load; a switch is placed, within the overlap of the two intervals, at the
        point with the smallest Euclidean |F_X|.

    Returns
    -------
    tuple of SignInterval
        Consecutive, covering [0, P). A run of points where no sign vector is feasible forms an
        interval of its own with ``sign_index = -1``.
    """
    mask = np.asarray(feasible_mask, dtype=bool)
    P = mask.shape[0]
    F = np.asarray(F_X, dtype=float).reshape(P, -1)
    norm = np.linalg.norm(F, axis=1)
    # run[p, k] = number of consecutive feasible points of k starting at p
    run = np.zeros(mask.shape, dtype=np.int64)
    run[P - 1] = mask[P - 1]
    for p in range(P - 2, -1, -1):
        run[p] = np.where(mask[p], run[p + 1] + 1, 0)
    intervals: list[list[int]] = []  # [start, stop, k]
    p = 0
    while p < P:
        if not mask[p].any():
            if intervals and intervals[-1][2] == -1:
                intervals[-1][1] = p + 1  # one gap for consecutive hopeless points
            else:
                intervals.append([p, p + 1, -1])
            p += 1
            continue
        k = int(np.argmax(run[p]))
        stop = p + int(run[p, k])
        if intervals and intervals[-1][2] >= 0:
            # move the switch back into the overlap, to the smallest |F_X|
            prev = intervals[-1]
            q_min = p
            while q_min - 1 > prev[0] and mask[q_min - 1, k]:
                q_min -= 1
            q = q_min + int(np.argmin(norm[q_min : p + 1]))
            prev[1] = q
            p_start = q
        else:
            p_start = p
        intervals.append([p_start, stop, k])
        p = stop
    return tuple(SignInterval(a, b, k) for a, b, k in intervals)
