"""numba kernel of the nullspace engine's fast method (r = 1 closed form, r = 2 chambers), per pose.

The same decisions as :func:`rpmap.feasibility.nullspace.null_space_bases_fast`,
:func:`~rpmap.feasibility.nullspace.good_half_r1` and :func:`~rpmap.feasibility.nullspace.good_half_r2`
(read their docstrings for the mathematics), written as one loop over poses that writes the packed
good bits of the whole table (s and −s) directly. A pose the fast method cannot decide — a basis
not proven full rank, a thin arc the probe cannot settle — is flagged and left to the numpy engine.
Imported on first use (numba compiles or loads its cache).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _set_pair(bits, t, code, S):
    """Set the good bits of canonical sign code ``code`` and of its mirror S − 1 − code."""
    bits[t, code >> 3] |= np.uint8(1 << (code & 7))
    mirror = S - 1 - code
    bits[t, mirror >> 3] |= np.uint8(1 << (mirror & 7))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _small_inverse_basis(Jt, n, m, r, sigma_min, B, rhs, N):
    """_null_basis for m <= 3: B⁻¹ = adj(B) / det(B) into rhs[:, r:], then B⁻¹C into rhs[:, :r]."""
    for i in range(m):
        for j in range(m):
            B[i, j] = Jt[j, i]
    if m == 1:
        det = B[0, 0]
        if not (det != 0.0 and math.isfinite(det)):
            return False
        rhs[0, r] = 1.0 / det
    elif m == 2:
        det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
        if not (det != 0.0 and math.isfinite(det)):
            return False
        inv = 1.0 / det
        rhs[0, r] = B[1, 1] * inv
        rhs[0, r + 1] = -B[0, 1] * inv
        rhs[1, r] = -B[1, 0] * inv
        rhs[1, r + 1] = B[0, 0] * inv
    else:
        c00 = B[1, 1] * B[2, 2] - B[1, 2] * B[2, 1]
        c01 = B[1, 2] * B[2, 0] - B[1, 0] * B[2, 2]
        c02 = B[1, 0] * B[2, 1] - B[1, 1] * B[2, 0]
        det = B[0, 0] * c00 + B[0, 1] * c01 + B[0, 2] * c02
        if not (det != 0.0 and math.isfinite(det)):
            return False
        inv = 1.0 / det
        rhs[0, r] = c00 * inv
        rhs[1, r] = c01 * inv
        rhs[2, r] = c02 * inv
        rhs[0, r + 1] = (B[0, 2] * B[2, 1] - B[0, 1] * B[2, 2]) * inv
        rhs[1, r + 1] = (B[0, 0] * B[2, 2] - B[0, 2] * B[2, 0]) * inv
        rhs[2, r + 1] = (B[0, 1] * B[2, 0] - B[0, 0] * B[2, 1]) * inv
        rhs[0, r + 2] = (B[0, 1] * B[1, 2] - B[0, 2] * B[1, 1]) * inv
        rhs[1, r + 2] = (B[0, 2] * B[1, 0] - B[0, 0] * B[1, 2]) * inv
        rhs[2, r + 2] = (B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]) * inv
    for i in range(m):  # B⁻¹C, C[j, c] = A[j, m + c] = J⁺[m + c, j]
        for c in range(r):
            acc = 0.0
            for j in range(m):
                acc += rhs[i, r + j] * Jt[m + c, j]
            rhs[i, c] = acc
    return _basis_from_solution(Jt, n, m, r, sigma_min, rhs, N)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _basis_from_solution(Jt, n, m, r, sigma_min, rhs, N):
    """From rhs = B⁻¹[C, I]: the rank proof, then N = orthonormalised [-B⁻¹C; I]."""
    # rank proof for A with unit rows: ||B⁻¹ D||_F, D = the row norms of A (columns of J⁺)
    inv2 = 0.0
    for j in range(m):
        norm2 = 0.0
        for k in range(n):
            norm2 += Jt[k, j] * Jt[k, j]
        rn = math.sqrt(norm2)
        for i in range(m):
            x = rhs[i, r + j] * rn
            inv2 += x * x
    if not (math.isfinite(inv2) and math.sqrt(inv2) * sigma_min <= 1.0):
        return False
    for c in range(r):
        for i in range(m):
            N[i, c] = -rhs[i, c]
        for i in range(r):
            N[m + i, c] = 1.0 if i == c else 0.0
    # orthonormalise: r = 1 normalise; r = 2 Gram-Schmidt, re-orthogonalised once
    s = 0.0
    for i in range(n):
        s += N[i, 0] * N[i, 0]
    s = 1.0 / math.sqrt(s)
    for i in range(n):
        N[i, 0] *= s
    if r == 2:
        for _ in range(2):
            dot = 0.0
            for i in range(n):
                dot += N[i, 0] * N[i, 1]
            for i in range(n):
                N[i, 1] -= dot * N[i, 0]
        s = 0.0
        for i in range(n):
            s += N[i, 1] * N[i, 1]
        s = 1.0 / math.sqrt(s)
        for i in range(n):
            N[i, 1] *= s
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _null_basis(Jt, n, m, r, sigma_min, LU, rhs, piv, N):
    """Orthonormal null-space basis N (n, r) of Jtᵀ (J⁺ᵀ) by an LU solve; False if not proven."""
    # B = first m columns of A = J⁺ᵀ, i.e. B[i, j] = J⁺[j, i]; rhs = [A[:, m:], I]
    for i in range(m):
        for j in range(m):
            LU[i, j] = Jt[j, i]
        for j in range(r):
            rhs[i, j] = Jt[m + j, i]
        for j in range(m):
            rhs[i, r + j] = 1.0 if i == j else 0.0
    if m <= 3:  # small B: its inverse from the adjugate, B⁻¹[C, I] directly (no pivoting loops)
        return _small_inverse_basis(Jt, n, m, r, sigma_min, LU, rhs, N)
    for k in range(m):  # LU with partial pivoting, applied to rhs as it goes
        p = k
        big = abs(LU[k, k])
        for i in range(k + 1, m):
            if abs(LU[i, k]) > big:
                big = abs(LU[i, k])
                p = i
        if not big > 0.0:
            return False
        piv[k] = p
        if p != k:
            for j in range(m):
                LU[k, j], LU[p, j] = LU[p, j], LU[k, j]
            for j in range(r + m):
                rhs[k, j], rhs[p, j] = rhs[p, j], rhs[k, j]
        inv_pivot = 1.0 / LU[k, k]  # as LAPACK's dgetf2: scale by the reciprocal pivot
        for i in range(k + 1, m):
            f = LU[i, k] * inv_pivot
            LU[i, k] = f
            for j in range(k + 1, m):
                LU[i, j] -= f * LU[k, j]
            for j in range(r + m):
                rhs[i, j] -= f * rhs[k, j]
    for i in range(m):
        LU[i, i] = 1.0 / LU[i, i]  # the diagonal's reciprocals: one division per row, not per rhs
    for j in range(r + m):  # back substitution: rhs <- B⁻¹ rhs
        for i in range(m - 1, -1, -1):
            acc = rhs[i, j]
            for k in range(i + 1, m):
                acc -= LU[i, k] * rhs[k, j]
            rhs[i, j] = acc * LU[i, i]
    return _basis_from_solution(Jt, n, m, r, sigma_min, rhs, N)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _canonical_code(v, n):
    """Canonical sign code (drive 0 '+') of the signs of v: drive i '-' sets bit n - 1 - i."""
    flip = v[0] < 0.0
    code = 0
    for i in range(n):
        if (v[i] < 0.0) != flip:
            code |= 1 << (n - 1 - i)
    return code


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _decide_r1(N, n, lo, hi, box_rtol, bits, t, S):
    t_low = -np.inf
    t_high = np.inf
    for i in range(n):
        a = abs(N[i, 0])
        if not a > 0.0:
            return
        inv_a = 1.0 / a
        t_low = max(t_low, lo[i] * inv_a)
        t_high = min(t_high, hi[i] * inv_a)
    fits_low = True
    fits_high = True
    for i in range(n):
        a = abs(N[i, 0])
        fits_low = fits_low and t_low * a <= hi[i] * (1.0 + box_rtol)
        fits_high = fits_high and t_high * a >= lo[i] * (1.0 - box_rtol)
    if fits_low or fits_high:
        _set_pair(bits, t, _canonical_code(N[:, 0], n), S)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _decide_r2(
    N, n, lo, lo_tol, hi, H, box_rtol, quick_width, min_width, angle_eps, bits, t, S, work, order,
    v,
):
    """Chamber method at one pose; False when the pose must go to the vertex method."""
    rho = work[0]
    beta = work[1]
    width = work[2]
    for i in range(n):
        rho[i] = math.sqrt(N[i, 0] * N[i, 0] + N[i, 1] * N[i, 1])  # |N_i| <= 1: no overflow
        if rho[i] * H < lo_tol[i]:
            return True  # a row too short for T_min: no sign vector is good (decided)
        x = math.atan2(N[i, 1], N[i, 0]) + 0.5 * math.pi
        # np.mod(x, π) for x in [-π/2, 3π/2] (fmod is exact there, then shifted into [0, π))
        if x < 0.0:
            x += math.pi
        elif x >= math.pi:
            x -= math.pi
        beta[i] = x
    for i in range(n):  # insertion sort of the zero-line angles
        order[i] = i
    for i in range(1, n):
        j = i
        while j > 0 and beta[order[j - 1]] > beta[order[j]]:
            order[j - 1], order[j] = order[j], order[j - 1]
            j -= 1
    for k in range(n - 1):
        width[k] = beta[order[k + 1]] - beta[order[k]]
    width[n - 1] = beta[order[0]] + math.pi - beta[order[n - 1]]
    max_rho_hi = 0.0
    min_rho_lo = np.inf
    for i in range(n):
        max_rho_hi = max(max_rho_hi, rho[i] / hi[i])
        min_rho_lo = min(min_rho_lo, rho[i] / lo[i])
    need_sin = max_rho_hi / min_rho_lo  # the quick probe of an arc needs sin(w/2) >= about this
    widest = 0
    for k in range(1, n):
        if width[k] > width[widest]:
            widest = k
    # code of arc k = code of arc 0 ^ (xor of the row bits crossed at start[1..k])
    before_widest = 0
    for k in range(1, widest + 1):
        before_widest ^= 1 << (n - 1 - order[k])
    theta = beta[order[widest]] + 0.5 * width[widest]
    ct, st = math.cos(theta), math.sin(theta)
    code_widest = 0
    for i in range(n):
        if N[i, 0] * ct + N[i, 1] * st < 0.0:
            code_widest |= 1 << (n - 1 - i)
    base = code_widest ^ before_widest
    top = 1 << (n - 1)
    before = 0
    for k in range(n):
        if k > 0:
            before ^= 1 << (n - 1 - order[k])
        w = width[k]
        left = order[k]
        right = order[(k + 1) % n]
        room = (w + angle_eps) * H
        thin = room * rho[left] < lo_tol[left] or room * rho[right] < lo_tol[right]
        quick = False
        if w >= quick_width:
            half = 0.5 * w
            # sin(half) >= half - half³/6: twice the needed sine passes without computing it
            if half * (1.0 - half * half / 6.0) >= 2.0 * need_sin:
                quick = True
            elif half >= 0.5 * need_sin:
                quick = max_rho_hi / (math.sin(half) * min_rho_lo) <= 1.0 + box_rtol
        if quick:
            code = base ^ before
            if code & top:
                code ^= (top << 1) - 1
            _set_pair(bits, t, code, S)
            continue
        if thin:
            continue
        if not w >= min_width:
            return False
        theta = beta[left] + 0.5 * w
        ct, st = math.cos(theta), math.sin(theta)
        max_hi = 0.0
        min_lo = np.inf
        for i in range(n):
            v[i] = N[i, 0] * ct + N[i, 1] * st
            a = abs(v[i])
            max_hi = max(max_hi, a / hi[i])
            min_lo = min(min_lo, a / lo[i])
        if not max_hi / min_lo <= 1.0 + box_rtol:
            return False
        _set_pair(bits, t, _canonical_code(v, n), S)
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def nullspace_kernel(
    J, lo, hi, box_rtol, sigma_min, quick_width, min_width, angle_eps, bits, fallback,
):
    """Packed good bits (P, ceil(2**n / 8)) of poses J (P, n, m), r = n - m in {1, 2}.

    ``bits`` must be zeroed by the caller; ``fallback[t]`` is set True where the pose is left to
    the numpy engine (its bits are then zero).
    """
    P, n, m = J.shape
    r = n - m
    S = 1 << n
    LU = np.empty((m, m))
    rhs = np.empty((m, r + m))
    piv = np.empty(m, dtype=np.int64)
    N = np.empty((n, r))
    work = np.empty((3, n))
    order = np.empty(n, dtype=np.int64)
    v = np.empty(n)
    lo_tol = lo * (1.0 - box_rtol)
    H = 0.0
    for i in range(n):
        H += (hi[i] * (1.0 + box_rtol)) ** 2
    H = math.sqrt(H)
    for t in range(P):
        if not _null_basis(J[t], n, m, r, sigma_min, LU, rhs, piv, N):
            fallback[t] = True
            continue
        if r == 1:
            _decide_r1(N, n, lo, hi, box_rtol, bits, t, S)
        elif not _decide_r2(
            N, n, lo, lo_tol, hi, H, box_rtol, quick_width, min_width, angle_eps, bits, t, S,
            work, order, v,
        ):
            fallback[t] = True
            for b in range(bits.shape[1]):
                bits[t, b] = 0
