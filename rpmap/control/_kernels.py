"""numba kernel of :class:`rpmap.control.distributor.ForceDistributor` (imported on first use:
compiling or loading the cache costs ~0.1-1 s, which nothing should pay at import).

:func:`distribute_kernel` loops over the points of a call (J⁺ given); per point it

1. factors J⁺ = QR (Householder, n x m) and takes the minimum-norm particular solution
   ``T_p = Q₁ R⁻ᵀ F_X`` and the orthonormal basis ``N = Q₂`` (n x r) of null(J⁺ᵀ), so that every
   T with J⁺ᵀT = F_X is ``T = T_p + N z`` and ``TᵀT = T_pᵀT_p + zᵀz``;
2. solves the QP in z, ``min ½ zᵀz`` s.t. ``c_kᵀ z ≥ d_k`` (lower bound of drive i:
   ``c = s_i N_i``, ``d = T_min,i − s_i T_p,i``; upper bound: ``c = −s_i N_i``,
   ``d = s_i T_p,i − T_max,i``) with the dual active-set method of Goldfarb and Idnani, warm
   started from the previous point's active set;
3. when the QP is infeasible, solves the LP ``min t`` s.t. ``c_kᵀ z + t ≥ d_k``, ``t ≥ 0`` (the
   least max bound violation, a dense simplex with Bland's rule) and then the QP again with every
   bound relaxed by that t: the least-norm forces among the least violating ones.

:func:`distribute_poses_kernel` is the same with the poses given: it runs the compiled kinematics
(:func:`rpmap.kinematics._kernels.kinematics_kernel`) into a J⁺ buffer and then
:func:`distribute_kernel`, in one compiled call, so that a control period pays the cost of
entering compiled code once (a call from Python costs more than the octapod's kinematics).

The small helpers are inlined (``inline="always"``): numba counts the references of every array
handed to a real function call, which costs more than the arithmetic of a small problem. The two
solvers (:func:`_dual_active_set`, called up to three times per point, and
:func:`_least_violation`) are real calls: inlining them made the first compile ~1.5× longer
(24 s against 17 s of CPU) for no measurable gain (one call per point on the warm path).
"""

from __future__ import annotations

import math

import numpy as np

from rpmap._numba import njit
from rpmap.kinematics import CONDITIONING_SVD_BELOW
from rpmap.kinematics._kernels import kinematics_kernel
from rpmap.kinematics.compiled import LEG_TOLERANCE_KERNEL

#: Rank test of J⁺: a pose counts as singular when min |R_jj| ≤ RANK_RTOL · max |R_jj|.
RANK_RTOL = 1e-10
#: A constraint normal is independent of the working set's when the squared sine of its angle to
#: their span exceeds LINEAR_TOL (sin > 1e-7).
LINEAR_TOL = 1e-14
#: GI and simplex feasibility tolerance, relative to the force scale of the point.
FEASIBILITY_RTOL = 1e-12
#: Smallest multiplier rate (dimensionless) that can block a dual step.
STEP_TOL = 1e-12
#: Relative pivot tolerance of the least-violation simplex.
PIVOT_TOL = 1e-11
#: The relaxed QP after the LP widens every bound by ``t* (1 + RELAX_RTOL)`` plus the feasibility
#: tolerance, so that it is strictly feasible.
RELAX_RTOL = 1e-9

#: Tolerances of ``ok``, the values of :mod:`rpmap.forces.distribution` (tests check they agree):
#: relative equilibrium residual ``EQUILIBRIUM_TOL``; bounds
#: ``T_min − BOUND_TOL (1 + T_min) ≤ D(s)T ≤ T_max + BOUND_TOL (1 + T_max)``, drive by drive.
EQUILIBRIUM_TOL = 1e-9
BOUND_TOL = 1e-9
#: The active-set method works to ``min(FEASIBILITY_RTOL · scale, GI_BOUND_SHARE · BOUND_TOL)``
#: (but not below rounding, ``ROUNDING · scale``), so that its answer passes the ``ok`` check.
GI_BOUND_SHARE = 0.01
ROUNDING = 8 * 2.220446049250313e-16

STATUS_OPTIMAL = 0
STATUS_INFEASIBLE = 1
STATUS_FAILED = 2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _undefined(out, pt, n):
    """No forces at point pt: T NaN, not ok, violation inf."""
    for i in range(n):
        out[pt, i] = math.nan
    out[pt, n] = 0.0
    out[pt, n + 1] = math.inf


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _factor(C, W, nW, r, L):
    """Cholesky factor L (lower) of G = A_W A_Wᵀ in place; False when A_W is (nearly) dependent."""
    for a in range(nW):
        for b in range(a + 1):
            acc = 0.0
            for c in range(r):
                acc += C[W[a], c] * C[W[b], c]
            L[a, b] = acc
    for j in range(nW):
        g = L[j, j]
        diag = g
        for k in range(j):
            diag -= L[j, k] * L[j, k]
        if not diag > LINEAR_TOL * g:
            return False
        L[j, j] = math.sqrt(diag)
        for i in range(j + 1, nW):
            acc = L[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _chol_solve(L, nW, b, x):
    """x = (L Lᵀ)⁻¹ b."""
    for i in range(nW):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * x[k]
        x[i] = acc / L[i, i]
    for i in range(nW - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, nW):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _warm_start(C, d, valid, r, W, nW, u, z, in_w, L, q):
    """Turn a guessed working set W into a GI starting pair: the minimiser z of ½|z|² on
    {c_jᵀz = d_j, j ∈ W} with multipliers u ≥ 0 (z = A_Wᵀu). Constraints no longer valid, a
    dependent set, or negative multipliers shrink W (the most negative first). Returns |W|."""
    k = 0
    for a in range(nW):
        if valid[W[a]] and not in_w[W[a]]:
            W[k] = W[a]
            in_w[W[a]] = True
            k += 1
    nW = k
    while nW > 0:
        if not _factor(C, W, nW, r, L):
            for a in range(nW):
                in_w[W[a]] = False
            nW = 0
            break
        for a in range(nW):
            q[a] = d[W[a]]
        _chol_solve(L, nW, q, u)
        worst = -1
        most = 0.0
        for a in range(nW):
            if u[a] < most:
                most = u[a]
                worst = a
        if worst < 0:
            break
        in_w[W[worst]] = False
        for a in range(worst, nW - 1):
            W[a] = W[a + 1]
        nW -= 1
    for c in range(r):
        acc = 0.0
        for a in range(nW):
            acc += u[a] * C[W[a], c]
        z[c] = acc
    return nW


@njit(cache=True, nogil=True, error_model="numpy")
def _dual_active_set(C, d, valid, K, r, W, nW, u, z, in_w, ftol, L, q, rv, s, max_iter):
    """Goldfarb–Idnani for ``min ½|z|²`` s.t. ``c_kᵀz ≥ d_k`` (k valid), from a starting pair
    (W, u ≥ 0, z = A_Wᵀu with W active). Returns (status, |W|).

    Each major step picks the most violated constraint p and moves z along the projection s of
    c_p onto the complement of span(A_W) while the multipliers of W change at rate −G⁻¹A_W c_p;
    a multiplier reaching 0 drops its constraint (partial step), reaching c_pᵀz = d_p adds p
    (full step, the objective strictly grows). No step possible: the constraints are infeasible.
    On exit with STATUS_OPTIMAL every valid constraint holds to ``ftol`` and u ≥ 0: KKT.
    """
    it = 0
    while True:
        p = -1
        worst = ftol
        for k in range(K):
            if valid[k] and not in_w[k]:
                v = d[k]
                for c in range(r):
                    v -= C[k, c] * z[c]
                if v > worst:
                    worst = v
                    p = k
        if p < 0:
            return STATUS_OPTIMAL, nW
        u_p = 0.0
        while True:
            it += 1
            if it > max_iter:
                return STATUS_FAILED, nW
            if not _factor(C, W, nW, r, L):
                return STATUS_FAILED, nW
            for a in range(nW):
                acc = 0.0
                for c in range(r):
                    acc += C[W[a], c] * C[p, c]
                q[a] = acc
            _chol_solve(L, nW, q, rv)
            ss = 0.0
            cc = 0.0
            v_p = d[p]
            for c in range(r):
                acc = C[p, c]
                for a in range(nW):
                    acc -= rv[a] * C[W[a], c]
                s[c] = acc
                ss += acc * acc
                cc += C[p, c] * C[p, c]
                v_p -= C[p, c] * z[c]
            t1 = math.inf
            if ss > LINEAR_TOL * cc:
                t1 = max(v_p, 0.0) / ss
            t2 = math.inf
            block = -1
            for a in range(nW):
                if rv[a] > STEP_TOL:
                    ratio = u[a] / rv[a]
                    if ratio < t2:
                        t2 = ratio
                        block = a
            if t1 == math.inf and t2 == math.inf:
                return STATUS_INFEASIBLE, nW
            t = min(t1, t2)
            if t1 < math.inf:
                for c in range(r):
                    z[c] += t * s[c]
            for a in range(nW):
                u[a] -= t * rv[a]
            u_p += t
            if t1 <= t2:  # full step: p joins the working set
                W[nW] = p
                u[nW] = u_p
                in_w[p] = True
                nW += 1
                break
            in_w[W[block]] = False  # partial step: the blocking constraint leaves
            for a in range(block, nW - 1):
                W[a] = W[a + 1]
                u[a] = u[a + 1]
            nW -= 1


@njit(cache=True, nogil=True, error_model="numpy")
def _least_violation(C, d, valid, K, r, tab, basis, x, z):
    """LP ``min t`` s.t. ``c_kᵀz + t ≥ d_k`` (k valid), ``t ≥ 0``: writes z, returns t
    (NaN when the simplex fails).

    With ``t0 = max(0, max d)`` and ``t = t0 − w``, ``z = z⁺ − z⁻`` it is the standard form
    ``max w`` s.t. ``−c_kᵀz⁺ + c_kᵀz⁻ + w ≤ t0 − d_k``, ``w ≤ t0``, all variables ≥ 0, whose
    right-hand sides are ≥ 0: the slack basis is feasible. Dense tableau, Bland's rule (no
    cycling), bounded (w ≤ t0).
    """
    t0 = 0.0
    rows = 0
    for k in range(K):
        if valid[k]:
            rows += 1
            if d[k] > t0:
                t0 = d[k]
    R = rows + 1
    nv = 2 * r + 1
    ncol = nv + R + 1
    rhs = ncol - 1
    for i in range(R + 1):
        for j in range(ncol):
            tab[i, j] = 0.0
    i = 0
    for k in range(K):
        if valid[k]:
            for c in range(r):
                tab[i, c] = -C[k, c]
                tab[i, r + c] = C[k, c]
            tab[i, 2 * r] = 1.0
            tab[i, nv + i] = 1.0
            tab[i, rhs] = t0 - d[k]
            basis[i] = nv + i
            i += 1
    tab[rows, 2 * r] = 1.0
    tab[rows, nv + rows] = 1.0
    tab[rows, rhs] = t0
    basis[rows] = nv + rows
    tab[R, 2 * r] = -1.0  # objective row: reduced costs of max w
    scale = max(t0, 1e-300)
    for _ in range(50 * (R + nv)):
        enter = -1
        for j in range(nv + R):
            if tab[R, j] < -PIVOT_TOL:
                enter = j
                break
        if enter < 0:
            for j in range(nv):
                x[j] = 0.0
            for i in range(R):
                if basis[i] < nv:
                    x[basis[i]] = tab[i, rhs]
            for c in range(r):
                z[c] = x[c] - x[r + c]
            return max(t0 - x[2 * r], 0.0)
        leave = -1
        best = math.inf
        for i in range(R):
            a = tab[i, enter]
            if a > PIVOT_TOL:
                ratio = max(tab[i, rhs], 0.0) / a
                if leave < 0 or ratio < best - PIVOT_TOL * scale:
                    best = ratio
                    leave = i
                elif ratio <= best + PIVOT_TOL * scale and basis[i] < basis[leave]:
                    best = min(best, ratio)
                    leave = i  # Bland: among ties the smallest basic variable leaves
        if leave < 0:  # unbounded: impossible (w ≤ t0) unless rounding broke the tableau
            return math.nan
        piv = tab[leave, enter]
        for j in range(ncol):
            tab[leave, j] /= piv
        for i in range(R + 1):
            if i != leave:
                f = tab[i, enter]
                if f != 0.0:
                    for j in range(ncol):
                        tab[i, j] -= f * tab[leave, j]
        basis[leave] = enter
    return math.nan


def work_sizes(n: int, m: int) -> tuple[int, int]:
    """Lengths of the float and int work arrays :func:`distribute_kernel` needs for n, m."""
    r = n - m
    r1 = max(r, 1)
    K = 2 * n
    floats = (
        n * m + 2 * m + 3 * n + n * r1 + K * r1 + 6 * K + 3 * r1 + r1 * r1
        + (K + 2) * (2 * r + 1 + K + 2) + 2 * r + 1
    )
    ints = K + 1 + K + (K + 1) + 2 * K
    return floats, ints


@njit(cache=True, nogil=True, error_model="numpy")
def distribute_kernel(J, F, params, mode, iwork, work, out):
    """Drive forces at every point of a call; see the module docstring.

    Parameters
    ----------
    J : (P, n, m) J⁺; F : (P, m) F_X; params : (3, n) rows s (±1.0), T_min, T_max (inf allowed)
    bounding D(s)T; mode : 0 minimum norm (no bounds), 1 the QP; iwork : int64 work of
    :func:`work_sizes`, whose first 2n + 1 entries carry the working set from call to call
    (entries 0..2n−1 the set, entry 2n its size; read, then overwritten by the last point
    solved); work : float64 work of :func:`work_sizes`; out : (P, n + 2) T, ok (1.0 / 0.0) and
    the violation.
    """
    P, n, m = J.shape
    r = n - m
    r1 = max(r, 1)
    K = 2 * n
    sign = params[0]
    lo = params[1]
    hi = params[2]
    eq_tol = EQUILIBRIUM_TOL
    bound_tol = BOUND_TOL
    o = 0
    A = work[o:o + n * m].reshape((n, m))
    o += n * m
    beta = work[o:o + m]
    o += m
    Rd = work[o:o + m]
    o += m
    y = work[o:o + n]
    o += n
    Tp = work[o:o + n]
    o += n
    T = work[o:o + n]
    o += n
    N = work[o:o + n * r1].reshape((n, r1))
    o += n * r1
    C = work[o:o + K * r1].reshape((K, r1))
    o += K * r1
    d = work[o:o + K]
    o += K
    dr = work[o:o + K]
    o += K
    u = work[o:o + K]
    o += K
    q = work[o:o + K]
    o += K
    rv = work[o:o + K]
    o += K
    o += K  # spare
    z = work[o:o + r1]
    o += r1
    zl = work[o:o + r1]
    o += r1
    s = work[o:o + r1]
    o += r1
    L = work[o:o + r1 * r1].reshape((r1, r1))
    o += r1 * r1
    ncol = 2 * r + 1 + K + 2
    tab = work[o:o + (K + 2) * ncol].reshape((K + 2, ncol))
    o += (K + 2) * ncol
    xlp = work[o:o + 2 * r + 1]
    W = iwork[0:K]
    o = K + 1
    Wk = iwork[o:o + K]
    o += K
    basis = iwork[o:o + K + 1]
    o += K + 1
    valid = iwork[o:o + K]
    o += K
    in_w = iwork[o:o + K]
    max_iter = 20 * (K + r) + 100
    empty = np.int64(0)  # a cold start's working-set size (not the literal 0: one compile only)
    for pt in range(P):
        finite = True
        for j in range(m):
            if not math.isfinite(F[pt, j]):
                finite = False
            for i in range(n):
                if not math.isfinite(J[pt, i, j]):
                    finite = False
        if not finite:
            _undefined(out, pt, n)
            continue
        # Householder QR of J⁺ (n x m): column j's reflector in A[j:, j] (v), R's diagonal in Rd
        for i in range(n):
            for j in range(m):
                A[i, j] = J[pt, i, j]
        big = 0.0
        small = math.inf
        for j in range(m):
            norm2 = 0.0
            for i in range(j, n):
                norm2 += A[i, j] * A[i, j]
            norm = math.sqrt(norm2)
            alpha = -norm if A[j, j] >= 0.0 else norm
            A[j, j] -= alpha
            vv = norm2 - 2.0 * alpha * (A[j, j] + alpha) + alpha * alpha  # |x - alpha e|²
            beta[j] = 2.0 / vv if vv > 0.0 else 0.0
            Rd[j] = alpha
            for k in range(j + 1, m):
                acc = 0.0
                for i in range(j, n):
                    acc += A[i, j] * A[i, k]
                acc *= beta[j]
                for i in range(j, n):
                    A[i, k] -= acc * A[i, j]
            big = max(big, abs(alpha))
            small = min(small, abs(alpha))
        if not small > RANK_RTOL * big:
            _undefined(out, pt, n)
            continue
        # Rᵀ y = F (R: strict upper part in A[j, k], k > j; diagonal Rd)
        for j in range(m):
            acc = F[pt, j]
            for i in range(j):
                acc -= A[i, j] * y[i]
            y[j] = acc / Rd[j]
        for i in range(m, n):
            y[i] = 0.0
        # T_p = Q [y; 0], N = Q [0; I]: Q = H_0 … H_{m-1} applied last reflector first
        for i in range(n):
            Tp[i] = y[i]
        for c in range(r):
            for i in range(n):
                N[i, c] = 0.0
            N[m + c, c] = 1.0
        for j in range(m - 1, -1, -1):
            acc = 0.0
            for i in range(j, n):
                acc += A[i, j] * Tp[i]
            acc *= beta[j]
            for i in range(j, n):
                Tp[i] -= acc * A[i, j]
            for c in range(r):
                acc = 0.0
                for i in range(j, n):
                    acc += A[i, j] * N[i, c]
                acc *= beta[j]
                for i in range(j, n):
                    N[i, c] -= acc * A[i, j]
        scale = 0.0
        for i in range(n):
            scale = max(scale, abs(Tp[i]), lo[i])
            if math.isfinite(hi[i]):
                scale = max(scale, hi[i])
        for i in range(n):
            T[i] = Tp[i]
        if mode == 1 and r > 0:
            for i in range(n):
                for c in range(r):
                    C[i, c] = sign[i] * N[i, c]
                    C[n + i, c] = -sign[i] * N[i, c]
                d[i] = lo[i] - sign[i] * Tp[i]
                d[n + i] = sign[i] * Tp[i] - hi[i]
                valid[i] = True
                valid[n + i] = math.isfinite(hi[i])
            for k in range(K):
                in_w[k] = False
            ftol = max(min(FEASIBILITY_RTOL * scale, GI_BOUND_SHARE * bound_tol),
                       ROUNDING * scale, 1e-300)
            nW = iwork[K]
            for a in range(nW):
                Wk[a] = W[a]
            nW = _warm_start(C, d, valid, r, Wk, nW, u, z, in_w, L, q)
            status, nW = _dual_active_set(
                C, d, valid, K, r, Wk, nW, u, z, in_w, ftol, L, q, rv, s, max_iter
            )
            if status == STATUS_FAILED:  # cold start
                for k in range(K):
                    in_w[k] = False
                for c in range(r):
                    z[c] = 0.0
                status, nW = _dual_active_set(
                    C, d, valid, K, r, Wk, empty, u, z, in_w, ftol, L, q, rv, s, max_iter
                )
            if status != STATUS_OPTIMAL:  # least violation, then least norm at that violation
                t_least = _least_violation(C, d, valid, K, r, tab, basis, xlp, zl)
                if math.isfinite(t_least):
                    relax = t_least * (1.0 + RELAX_RTOL) + 10.0 * ftol
                    for k in range(K):
                        dr[k] = d[k] - relax
                        in_w[k] = False
                    for c in range(r):
                        z[c] = 0.0
                    status, nW = _dual_active_set(
                        C, dr, valid, K, r, Wk, empty, u, z, in_w, ftol, L, q, rv, s, max_iter
                    )
                    if status != STATUS_OPTIMAL:
                        nW = 0
                        for c in range(r):
                            z[c] = zl[c]
                else:
                    nW = 0
            for a in range(nW):
                W[a] = Wk[a]
            iwork[K] = nW
            for i in range(n):
                acc = Tp[i]
                for c in range(r):
                    acc += N[i, c] * z[c]
                T[i] = acc
        # verification: equilibrium J⁺ᵀT = F and (mode 1) the bounds
        eq_scale = 0.0
        eq_err = 0.0
        for j in range(m):
            acc = 0.0
            mag = 0.0
            for i in range(n):
                acc += J[pt, i, j] * T[i]
                mag += abs(J[pt, i, j] * T[i])
            eq_scale = max(eq_scale, mag, abs(F[pt, j]))
            eq_err = max(eq_err, abs(acc - F[pt, j]))
        ok = eq_err <= eq_tol * max(eq_scale, 1e-300)
        viol = 0.0
        if mode == 1:
            for i in range(n):
                sT = sign[i] * T[i]
                viol = max(viol, lo[i] - sT, sT - hi[i])
                if lo[i] - sT > bound_tol * (1.0 + lo[i]):
                    ok = False
                if sT - hi[i] > bound_tol * (1.0 + abs(hi[i])):
                    ok = False
        for i in range(n):
            out[pt, i] = T[i]
        out[pt, n] = 1.0 if ok else 0.0
        out[pt, n + 1] = 0.0 if ok else (viol if math.isfinite(viol) else math.inf)


@njit(cache=True, nogil=True, error_model="numpy")
def distribute_poses_kernel(
    poses, platform, dim, kinds, base, anchor, legs, scale, F, params, mode, iwork, work, J, out
):
    """:func:`distribute_kernel` at poses (P, m) instead of J⁺: the robot's arrays are those of
    :class:`rpmap.kinematics.compiled.CompiledRobot` (platform … scale), J (P, n, m) receives J⁺
    (NaN rows where a leg does not close, which give NaN forces)."""
    reachable = np.empty(poses.shape[0], dtype=np.bool_)
    kinematics_kernel(  # an empty conditioning array: J⁺ only
        poses, platform, dim, kinds, base, anchor, legs, scale, LEG_TOLERANCE_KERNEL,
        CONDITIONING_SVD_BELOW, reachable, J, np.empty(0),
    )
    distribute_kernel(J, F, params, mode, iwork, work, out)
