"""Vectorised fast paths for small redundancy r = n − m: feasibility certificates and the exact QP.

Along a cycle the same two problems are solved at every point p for a sign vector s (4.2.22–23)::

    feasibility:  ∃ T_as:  J⁺ᵀ D(s) T_as = F_X,  T_min ≤ T_as ≤ T_max
    QP (4.2.9):   min T_asᵀT_as  over the same set.

In null-space coordinates ``T_a = T_0 + N y`` (T_0 the minimum-norm solution of J⁺ᵀT = F_X,
N (n, r) an orthonormal basis of ker J⁺ᵀ, both from the SVD of J⁺) the feasible set is the
polyhedron ``{y : T_min,i ≤ s_i (T_0 + N y)_i ≤ T_max,i}`` in r dimensions. It contains no line
(N has full column rank), so when it is non-empty it has a vertex, where r constraints with
independent rows are active: :func:`certify_feasible` enumerates the C(n, r)·2ʳ candidate vertices
of the set *tightened* by :data:`CERTIFICATE_MARGIN`, for all points and sign vectors at once, and
reports those points where one of them satisfies every bound (checked against the original
bounds, equilibrium checked): a certificate that the LP is feasible. It never says "no": points
without a certificate go to the LP (HiGHS) as before, so the verdicts do not change.

The QP objective is ``|T_0|² + |y|²`` (T_0 ⟂ range N). Its unique minimiser y* is the
minimum-norm solution of its own active constraints (KKT), for some set W of at most r drives with
independent rows of N and a choice of bound for each; conversely a feasible point of that form
whose multipliers have the right signs is the minimiser (convexity). :func:`solve_qp_enumeration`
enumerates all Σ_{j≤r} C(n, j)·2ʲ such sets, vectorised over points, and keeps the feasible KKT
point; where none is found (numerical trouble, rank-deficient J⁺) the caller falls back to the
QP solvers.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import numpy.typing as npt

from rpmap._typing import BoolArray, FloatArray

#: Largest number of candidate active sets (vertices or QP active sets) enumerated per point; the
#: fast paths are skipped beyond it (e.g. n = 16, m = 6 has C(16, 10)·2¹⁰ ≈ 8·10⁶ vertices).
MAX_ACTIVE_SETS = 4096
#: A point counts as regular when σ_min/σ_max of J⁺ exceeds this (else: no fast path there).
RANK_TOL = 1e-10
#: A subsystem N_W with a larger condition number is skipped (its vertex is not used).
SUBSYSTEM_COND_MAX = 1e10
#: Certificates use the bounds tightened by ``CERTIFICATE_MARGIN · (1 + |bound|)``: a certified
#: point satisfies the original bounds strictly.
CERTIFICATE_MARGIN = 1e-9
#: Equilibrium of a certificate / QP solution: ``‖J⁺ᵀT − F‖∞ ≤ FAST_EQUILIBRIUM_TOL · scale``
#: (scale as in :data:`rpmap.forces.distribution.EQUILIBRIUM_TOL`).
FAST_EQUILIBRIUM_TOL = 1e-9
#: KKT multipliers count as non-negative above ``−KKT_TOL · (1 + ‖T‖∞)``.
KKT_TOL = 1e-9
#: Elements of a (points × candidates × drives) work array processed at once.
WORK_ELEMENTS = 2_000_000


def nullspace_frames(
    jacobians: FloatArray, F_X: FloatArray
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Minimum-norm forces and an orthonormal null-space basis at every point.

    Parameters
    ----------
    jacobians
        Shape (P, n, m): J⁺ (row k is drive k).
    F_X
        Shape (P, m): load (N, N·m).

    Returns
    -------
    (T0, N, regular)
        T0 (P, n): the T of least norm with J⁺ᵀT = F_X; N (P, n, r): orthonormal columns spanning
        ker J⁺ᵀ; regular (P,): J⁺ has full rank m and finite entries (T0, N are 0 elsewhere).
    """
    P, n, m = jacobians.shape
    T0 = np.zeros((P, n))
    N = np.zeros((P, n, n - m))
    regular = np.all(np.isfinite(jacobians), axis=(1, 2)) & np.all(np.isfinite(F_X), axis=1)
    if not np.any(regular):
        return T0, N, regular
    idx = np.flatnonzero(regular)
    U, sv, Vt = np.linalg.svd(jacobians[idx], full_matrices=True)  # J = U Σ Vᵀ
    ok = sv[:, -1] > RANK_TOL * sv[:, 0]
    regular[idx[~ok]] = False
    idx, U, sv, Vt = idx[ok], U[ok], sv[ok], Vt[ok]
    # J⁺ᵀ T = V Σ U₁ᵀ T = F  ⇒  T0 = U₁ Σ⁻¹ Vᵀ F
    coef = np.einsum("pij,pj->pi", Vt, F_X[idx]) / sv
    T0[idx] = np.einsum("pkj,pj->pk", U[:, :, :m], coef)
    N[idx] = U[:, :, m:]
    return T0, N, regular


def _residual_ok(J: FloatArray, T: FloatArray, F: FloatArray) -> BoolArray:
    """Relative equilibrium check, vectorised: J (P, n, m), T (P, K, n), F (P, m) → (P, K)."""
    JT = np.einsum("pkm,pqk->pqm", J, T)
    load = np.einsum("pkm,pqk->pqm", np.abs(J), np.abs(T))
    scale = np.maximum(np.max(np.abs(F), axis=1)[:, None], np.max(load, axis=2))
    scale = np.maximum(scale, 1e-300)
    err = np.max(np.abs(JT - F[:, None, :]), axis=2)
    return err <= FAST_EQUILIBRIUM_TOL * scale


def _bound_choices(lo: FloatArray, hi: FloatArray, drives: tuple[int, ...]) -> FloatArray:
    """All (lo | hi) value combinations on ``drives`` (finite hi only): shape (B, len(drives))."""
    if not drives:
        return np.zeros((1, 0))
    options = [[lo[i]] + ([hi[i]] if np.isfinite(hi[i]) and hi[i] > lo[i] else []) for i in drives]
    return np.array(list(itertools.product(*options)), dtype=float).reshape(-1, len(drives))


def count_vertex_sets(n: int, m: int) -> int:
    """Number of candidate vertices C(n, r)·2ʳ enumerated by :func:`certify_feasible`."""
    r = n - m
    return math.comb(n, r) * 2**r


def count_qp_sets(n: int, m: int) -> int:
    """Number of candidate active sets Σ_{j≤r} C(n, j)·2ʲ enumerated by the exact QP."""
    return sum(math.comb(n, j) * 2**j for j in range(n - m + 1))


def certify_feasible(
    jacobians: FloatArray,
    F_X: FloatArray,
    signs: npt.NDArray[np.int8],
    T_min: FloatArray,
    T_max: FloatArray,
) -> BoolArray:
    """Points where each sign vector is certainly feasible (a verified vertex), vectorised.

    Parameters
    ----------
    jacobians
        Shape (P, n, m).
    F_X
        Shape (P, m) (N, N·m).
    signs
        Shape (K, n) of ±1: the sign vectors to certify.
    T_min, T_max
        Shape (n,): bounds on T_as (T_max may be inf).

    Returns
    -------
    numpy.ndarray
        Shape (K, P) bool: True where a point T with ``J⁺ᵀT = F_X`` (relative residual
        ≤ :data:`FAST_EQUILIBRIUM_TOL`) and ``T_min ≤ s·T ≤ T_max`` was found. False means
        "not certified" (ask the LP), never "infeasible". All False when the enumeration would
        exceed :data:`MAX_ACTIVE_SETS`.
    """
    J = np.asarray(jacobians, dtype=float)
    F = np.asarray(F_X, dtype=float)
    S = np.asarray(signs, dtype=float).reshape(-1, J.shape[1])
    P, n, m = J.shape
    K = S.shape[0]
    out = np.zeros((K, P), dtype=bool)
    r = n - m
    if K == 0 or P == 0 or r < 0 or count_vertex_sets(n, m) > MAX_ACTIVE_SETS:
        return out
    lo = np.asarray(T_min, dtype=float)
    hi = np.asarray(T_max, dtype=float)
    tight_lo = lo + CERTIFICATE_MARGIN * (1 + np.abs(lo))
    hi_f = np.where(np.isfinite(hi), hi, 0.0)
    tight_hi = np.where(np.isfinite(hi), hi_f - CERTIFICATE_MARGIN * (1 + np.abs(hi_f)), np.inf)
    T0, N, regular = nullspace_frames(J, F)
    with np.errstate(over="ignore", invalid="ignore"):  # huge bounds: inf/NaN never pass a test
        _certify_loop(J, F, S, lo, hi, tight_lo, tight_hi, T0, N, regular, out)
    return out


def _certify_loop(J, F, S, lo, hi, tight_lo, tight_hi, T0, N, regular, out) -> None:
    """The vertex enumeration of :func:`certify_feasible`; fills ``out`` (K, P) in place."""
    P, n, m = J.shape
    K = S.shape[0]
    r = n - m
    subsets = list(itertools.combinations(range(n), r))
    for Z in subsets:
        Zi = list(Z)
        choices = _bound_choices(tight_lo, tight_hi, Z)  # (B, r)
        if choices.shape[0] == 0:
            continue
        todo = regular & ~np.all(out, axis=0)
        if not np.any(todo):
            break
        idx = np.flatnonzero(todo)
        if r:
            NZ = N[idx][:, Zi, :]  # (p, r, r)
            with np.errstate(all="ignore"):
                cond = np.linalg.cond(NZ)
            good = np.isfinite(cond) & (cond < SUBSYSTEM_COND_MAX)
            idx, NZ = idx[good], NZ[good]
            if idx.size == 0:
                continue
            M = np.einsum("pkr,prq->pkq", N[idx], np.linalg.inv(NZ))  # (p, n, r): N N_Z⁻¹
            base = T0[idx] - np.einsum("pkq,pq->pk", M, T0[idx][:, Zi])
        else:
            M = np.zeros((idx.size, n, 0))
            base = T0[idx]
        # values on Z: s_Z ⊙ b_Z for every sign vector and bound choice → (K·B, r)
        V = (S[:, None, Zi] * choices[None, :, :]).reshape(K * choices.shape[0], r)
        owner = np.repeat(np.arange(K), choices.shape[0])
        step = max(1, WORK_ELEMENTS // max(1, V.shape[0] * n))
        for a in range(0, idx.size, step):
            sl = slice(a, a + step)
            T = base[sl][:, None, :] + np.einsum("pkq,vq->pvk", M[sl], V)  # (p, K·B, n)
            Tas = T * S[owner][None, :, :]
            inside = np.all((Tas >= lo) & (Tas <= hi), axis=2)  # (p, K·B)
            if not np.any(inside):
                continue
            pp, vv = np.nonzero(inside)
            ok = _residual_ok(J[idx[sl]][pp], T[pp, vv][:, None, :], F[idx[sl]][pp])[:, 0]
            out[owner[vv[ok]], idx[sl][pp[ok]]] = True


def _small_spd_condition(G: FloatArray) -> FloatArray:
    """Condition numbers (p,) of symmetric positive semi-definite matrices G (p, j, j), j ≥ 1."""
    j = G.shape[1]
    if j == 1:
        return np.where(G[:, 0, 0] > 0, 1.0, np.inf)
    w = np.linalg.eigvalsh(G)  # ascending
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(w[:, 0] > 0, w[:, -1] / w[:, 0], np.inf)


def solve_qp_enumeration(
    jacobians: FloatArray,
    F_X: FloatArray,
    signs: npt.NDArray[np.int8],
    T_min: FloatArray,
    T_max: FloatArray,
    bound_tol: float,
) -> tuple[FloatArray, BoolArray]:
    """The QP (4.2.9) at every point by enumeration of active sets (small r), vectorised.

    Parameters
    ----------
    jacobians
        Shape (P, n, m).
    F_X
        Shape (P, m).
    signs
        Shape (n,) or (K, n) of ±1: one or several sign vectors (the active-set algebra is shared).
    T_min, T_max
        Shape (n,): bounds on ``D(s)T`` (T_max may be inf).
    bound_tol
        Relative bound tolerance of a verified solution
        (:data:`rpmap.forces.distribution.BOUND_TOL`).

    Returns
    -------
    (T, solved)
        T (K, P, n) (or (P, n) for one sign vector of shape (n,)): drive forces T_a (N, N·m), NaN
        where not solved; solved (K, P) (or (P,)): a feasible KKT point was found and verified
        (equilibrium, bounds). Unsolved points are not infeasible: ask the QP solvers / LP.
    """
    J = np.asarray(jacobians, dtype=float)
    F = np.asarray(F_X, dtype=float)
    S_in = np.asarray(signs, dtype=float)
    single = S_in.ndim == 1
    S = S_in.reshape(-1, J.shape[1])
    P, n, m = J.shape
    K = S.shape[0]
    r = n - m
    T_out = np.full((K, P, n), np.nan)
    solved = np.zeros((K, P), dtype=bool)

    def result():
        return (T_out[0], solved[0]) if single else (T_out, solved)

    if P == 0 or K == 0 or r < 0 or count_qp_sets(n, m) > MAX_ACTIVE_SETS:
        return result()
    lo = np.asarray(T_min, dtype=float)
    hi = np.asarray(T_max, dtype=float)
    finite = np.isfinite(hi)
    hi_f = np.where(finite, hi, 0.0)
    lo_ok = lo - bound_tol * (1 + lo)
    hi_ok = np.where(finite, hi_f + bound_tol * (1 + np.abs(hi_f)), np.inf)
    T0, N, regular = nullspace_frames(J, F)
    reg = np.flatnonzero(regular)
    if reg.size == 0:
        return result()
    best = np.full((K, P), np.inf)  # |y|² of the best feasible KKT point
    with np.errstate(over="ignore", invalid="ignore"):  # huge bounds: inf/NaN never pass a test
        _enumerate_active_sets(S, lo, hi, lo_ok, hi_ok, T0, N, reg, best, T_out)
    kk, pp = np.nonzero(np.isfinite(best))
    if kk.size:
        ok = _residual_ok(J[pp], T_out[kk, pp][:, None, :], F[pp])[:, 0]
        solved[kk[ok], pp[ok]] = True
    T_out[~solved] = np.nan
    return result()


def _enumerate_active_sets(S, lo, hi, lo_ok, hi_ok, T0, N, reg, best, T_out) -> None:
    """The active-set loop of :func:`solve_qp_enumeration`; updates ``best`` and ``T_out``."""
    K = S.shape[0]
    n, r = N.shape[1], N.shape[2]
    for j in range(r + 1):
        for W in itertools.combinations(range(n), j):
            Wi = list(W)
            idx = reg
            choices = _bound_choices(lo, hi, W)  # (B, j): bound value of each drive in W
            B = choices.shape[0]
            upper = choices != lo[Wi][None, :]  # (B, j): the drive is at its upper bound
            if j:
                NW = N[idx][:, Wi, :]  # (p, j, r)
                G = np.einsum("pjr,pkr->pjk", NW, NW)
                good = _small_spd_condition(G) < SUBSYSTEM_COND_MAX
                idx, NW, G = idx[good], NW[good], G[good]
                if idx.size == 0:
                    continue
                Ginv = np.linalg.inv(G)
            step = max(1, WORK_ELEMENTS // max(1, idx.size * B * n))
            for k0 in range(0, K, step):
                Sk = S[k0 : k0 + step]  # (k, n)
                if j:
                    # N_W y = s_W b_W − T0_W, y = N_Wᵀ λ: the least-norm y on those constraints
                    c = Sk[None, :, None, Wi] * choices[None, None] - T0[idx][:, None, None, Wi]
                    lam = np.einsum("pjl,pkbl->pkbj", Ginv, c)  # (p, k, B, j)
                    y = np.einsum("pjr,pkbj->pkbr", NW, lam)  # (p, k, B, r)
                    mu = np.where(upper[None, None], -1.0, 1.0) * Sk[None, :, None, Wi] * lam
                else:
                    y = np.zeros((idx.size, Sk.shape[0], 1, r))
                    mu = np.zeros((idx.size, Sk.shape[0], 1, 0))
                T = T0[idx][:, None, None, :] + np.einsum("pnr,pkbr->pkbn", N[idx], y)
                Tas = T * Sk[None, :, None, :]
                scale = 1 + np.max(np.abs(T), axis=3)
                kkt = np.all(mu >= -KKT_TOL * scale[..., None], axis=3)
                feasible = np.all((Tas >= lo_ok) & (Tas <= hi_ok), axis=3)
                cost = np.where(kkt & feasible, np.sum(y**2, axis=3), np.inf)  # (p, k, B)
                b = np.argmin(cost, axis=2)  # (p, k)
                cb = np.take_along_axis(cost, b[..., None], axis=2)[..., 0]
                ks = np.arange(k0, k0 + Sk.shape[0])
                better = cb < best[ks][:, idx].T  # (p, k)
                if np.any(better):
                    pp, kk = np.nonzero(better)
                    best[ks[kk], idx[pp]] = cb[pp, kk]
                    T_out[ks[kk], idx[pp]] = T[pp, kk, b[pp, kk]]
