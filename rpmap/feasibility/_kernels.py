"""numba kernels of the nullspace engine's fast method (r = 1 closed form, r = 2 chambers).

The same decisions as :func:`rpmap.feasibility.nullspace.null_space_bases_fast`,
:func:`~rpmap.feasibility.nullspace.good_half_r1` and :func:`~rpmap.feasibility.nullspace.good_half_r2`
(read their docstrings for the mathematics), written as passes over all poses — the bases, then
the decisions — that write the packed good bits of the whole table (s and −s) directly. A pose the
fast method cannot decide — a basis not proven full rank, a thin arc the probe cannot settle — is
flagged and left to the numpy engine. Imported on first use (numba compiles or loads its cache).

Each pass keeps its loop over poses inside one function, and the helpers it calls per pose take
and return scalars only: numba counts the references of every array handed to a function, with
atomic instructions that cost more than the arithmetic of a small pose. The passes are separate
entry points, called in turn from :meth:`rpmap.feasibility.nullspace.NullspaceEngine.test_packed`
(:func:`null_bases`, then :func:`decide_r1` or :func:`decide_r2`): a run compiles only the
decision its robot needs, and no wrapper that would compile both again.
"""

from __future__ import annotations

import math

import numpy as np

from rpmap._numba import njit


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _pair_bytes(code, S):
    """Byte index and bit mask of canonical sign code ``code`` and of its mirror S − 1 − code."""
    mirror = S - 1 - code
    return code >> 3, np.uint8(1 << (code & 7)), mirror >> 3, np.uint8(1 << (mirror & 7))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _arc_middle(ac, as_, bc, bs):
    """Unit direction halfway from unit a to unit b (counter-clockwise, less than a half turn)."""
    hc = bc - ac
    hs = bs - as_
    uc = bc + ac
    us = bs + as_
    chord2 = hc * hc + hs * hs
    sum2 = uc * uc + us * us
    if sum2 >= chord2:  # up to a quarter turn: the normalised sum
        inv = 1.0 / math.sqrt(sum2)
        return uc * inv, us * inv
    inv = 1.0 / math.sqrt(chord2)  # wider: the chord turned back a quarter turn
    return hs * inv, -hc * inv


@njit(cache=True, nogil=True, error_model="numpy")
def null_bases(J, sigma_min, N, proven):
    """Bases N (P, n, r) of null(J⁺ᵀ) where proven[t]: r = 2 orthonormal, r = 1 of any length.

    With B the first m columns of A = J⁺ᵀ and C the rest, null(A) is spanned by [−B⁻¹C; I]. B⁻¹
    from the adjugate for m <= 3, else from an LU factorisation with partial pivoting. The basis
    is proven full rank when ||B⁻¹ D||_F σ_min <= 1, D = the row norms of A (the columns of J⁺).
    """
    P, n, m = J.shape
    r = n - m
    LU = np.empty((m, m))
    X = np.empty((m, r + m))  # B⁻¹ [C, I]
    for t in range(P):
        proven[t] = False
        # B[i, j] = A[i, j] = J⁺[j, i]; C[i, c] = J⁺[m + c, i]
        if m <= 3:
            if m == 1:
                det = J[t, 0, 0]
                if not (det != 0.0 and math.isfinite(det)):
                    continue
                X[0, r] = 1.0 / det
            elif m == 2:
                b00, b01, b10, b11 = J[t, 0, 0], J[t, 1, 0], J[t, 0, 1], J[t, 1, 1]
                det = b00 * b11 - b01 * b10
                if not (det != 0.0 and math.isfinite(det)):
                    continue
                inv = 1.0 / det
                X[0, r], X[0, r + 1] = b11 * inv, -b01 * inv
                X[1, r], X[1, r + 1] = -b10 * inv, b00 * inv
            else:
                b00, b01, b02 = J[t, 0, 0], J[t, 1, 0], J[t, 2, 0]
                b10, b11, b12 = J[t, 0, 1], J[t, 1, 1], J[t, 2, 1]
                b20, b21, b22 = J[t, 0, 2], J[t, 1, 2], J[t, 2, 2]
                c00 = b11 * b22 - b12 * b21
                c01 = b12 * b20 - b10 * b22
                c02 = b10 * b21 - b11 * b20
                det = b00 * c00 + b01 * c01 + b02 * c02
                if not (det != 0.0 and math.isfinite(det)):
                    continue
                inv = 1.0 / det
                X[0, r], X[1, r], X[2, r] = c00 * inv, c01 * inv, c02 * inv
                X[0, r + 1] = (b02 * b21 - b01 * b22) * inv
                X[1, r + 1] = (b00 * b22 - b02 * b20) * inv
                X[2, r + 1] = (b01 * b20 - b00 * b21) * inv
                X[0, r + 2] = (b01 * b12 - b02 * b11) * inv
                X[1, r + 2] = (b02 * b10 - b00 * b12) * inv
                X[2, r + 2] = (b00 * b11 - b01 * b10) * inv
            for i in range(m):  # B⁻¹C
                for c in range(r):
                    acc = 0.0
                    for j in range(m):
                        acc += X[i, r + j] * J[t, m + c, j]
                    X[i, c] = acc
        else:
            for i in range(m):
                for j in range(m):
                    LU[i, j] = J[t, j, i]
                for j in range(r):
                    X[i, j] = J[t, m + j, i]
                for j in range(m):
                    X[i, r + j] = 1.0 if i == j else 0.0
            singular = False
            for k in range(m):  # LU with partial pivoting, applied to X as it goes
                p = k
                big = abs(LU[k, k])
                for i in range(k + 1, m):
                    if abs(LU[i, k]) > big:
                        big = abs(LU[i, k])
                        p = i
                if not big > 0.0:
                    singular = True
                    break
                if p != k:
                    for j in range(m):
                        LU[k, j], LU[p, j] = LU[p, j], LU[k, j]
                    for j in range(r + m):
                        X[k, j], X[p, j] = X[p, j], X[k, j]
                inv_pivot = 1.0 / LU[k, k]  # as LAPACK's dgetf2: scale by the reciprocal pivot
                for i in range(k + 1, m):
                    f = LU[i, k] * inv_pivot
                    LU[i, k] = f
                    for j in range(k + 1, m):
                        LU[i, j] -= f * LU[k, j]
                    for j in range(r + m):
                        X[i, j] -= f * X[k, j]
            if singular:
                continue
            for i in range(m):
                LU[i, i] = 1.0 / LU[i, i]  # one division per row, not per right-hand side
            for j in range(r + m):  # back substitution: X <- B⁻¹ X
                for i in range(m - 1, -1, -1):
                    acc = X[i, j]
                    for k in range(i + 1, m):
                        acc -= LU[i, k] * X[k, j]
                    X[i, j] = acc * LU[i, i]
        # the rank proof, squared
        inv2 = 0.0
        for j in range(m):
            norm2 = 0.0
            for k in range(n):
                norm2 += J[t, k, j] * J[t, k, j]
            col2 = 0.0
            for i in range(m):
                col2 += X[i, r + j] * X[i, r + j]
            inv2 += col2 * norm2
        if not (math.isfinite(inv2) and inv2 * (sigma_min * sigma_min) <= 1.0):
            continue
        for c in range(r):
            for i in range(m):
                N[t, i, c] = -X[i, c]
            for i in range(r):
                N[t, m + i, c] = 1.0 if i == c else 0.0
        if r == 2:  # Gram-Schmidt, re-orthogonalised once (r = 1: the direction is enough)
            s = 0.0
            for i in range(n):
                s += N[t, i, 0] * N[t, i, 0]
            s = 1.0 / math.sqrt(s)
            for i in range(n):
                N[t, i, 0] *= s
            for _ in range(2):
                dot = 0.0
                for i in range(n):
                    dot += N[t, i, 0] * N[t, i, 1]
                for i in range(n):
                    N[t, i, 1] -= dot * N[t, i, 0]
            s = 0.0
            for i in range(n):
                s += N[t, i, 1] * N[t, i, 1]
            s = 1.0 / math.sqrt(s)
            for i in range(n):
                N[t, i, 1] *= s
        proven[t] = True


@njit(cache=True, nogil=True, error_model="numpy")
def decide_r1(N, proven, lo, hi, box_rtol, bits):
    """r = 1: T = τ N with |τ N_i| in [lo_i, hi_i] for all i; sets the good bits (s and −s).

    τ must be at least max lo_i / |N_i| (row k) or at most min hi_i / |N_i| (row h): the ratios
    are compared by cross-multiplying, with no division.
    """
    P, n, _ = N.shape
    S = 1 << n
    top = 1 << (n - 1)
    for t in range(P):
        if not proven[t]:
            continue
        k = 0
        h = 0
        zero = False
        for i in range(n):
            a = abs(N[t, i, 0])
            if not a > 0.0:
                zero = True  # a drive without force along the only direction: nothing is good
                break
            if lo[i] * abs(N[t, k, 0]) > lo[k] * a:
                k = i
            if hi[i] * abs(N[t, h, 0]) < hi[h] * a:
                h = i
        if zero:
            continue
        ak = abs(N[t, k, 0])
        ah = abs(N[t, h, 0])
        fits_low = True
        fits_high = True
        code = 0  # signs of N; canonical (drive 0 '+') below
        for i in range(n):
            a = abs(N[t, i, 0])
            fits_low = fits_low and lo[k] * a <= hi[i] * (1.0 + box_rtol) * ak
            fits_high = fits_high and hi[h] * a >= lo[i] * (1.0 - box_rtol) * ah
            if N[t, i, 0] < 0.0:
                code |= 1 << (n - 1 - i)
        if fits_low or fits_high:
            if code & top:
                code ^= S - 1
            b1, m1, b2, m2 = _pair_bytes(code, S)
            bits[t, b1] |= m1
            bits[t, b2] |= m2


@njit(cache=True, nogil=True, error_model="numpy")
def decide_r2(N, proven, lo, hi, box_rtol, quick_width, min_width, angle_eps, bits, fallback):
    """r = 2, the chamber method: sets the good bits, or ``fallback[t]`` for the vertex method.

    The numpy reference's decisions, computed without its angles: row i's zero line is the unit
    direction u_i ⟂ N_i in the upper half-plane; the lines are sorted by cross products, and the
    arc k from u_a to u_b has sin(w_k/2) = |u_b − u_a| / 2 (compared squared). Only the widest arc
    and the arcs the quick bound does not settle need their middle, or their angle.
    """
    P, n, _ = N.shape
    S = 1 << n
    top = 1 << (n - 1)
    rho = np.empty(n)
    uc = np.empty(n)
    us = np.empty(n)
    chord2 = np.empty(n)  # |u_b − u_a|² = 4 sin²(w/2) of arc k
    order = np.empty(n, dtype=np.int64)
    inv_lo = 1.0 / lo
    inv_hi = 1.0 / hi
    lo_tol = lo * (1.0 - box_rtol)
    H = 0.0  # the largest |T| in the box
    for i in range(n):
        H += (hi[i] * (1.0 + box_rtol)) ** 2
    H = math.sqrt(H)
    sin_quick = math.sin(0.5 * quick_width)
    sin_min = math.sin(0.5 * min_width)
    for t in range(P):
        if not proven[t]:
            continue
        dead = False
        for i in range(n):
            rho[i] = math.sqrt(N[t, i, 0] ** 2 + N[t, i, 1] ** 2)  # <= 1: no overflow
            if rho[i] * H < lo_tol[i]:
                dead = True  # a row too short for T_min: no sign vector is good (decided)
                break
            inv = 1.0 / rho[i]
            c = -N[t, i, 1] * inv
            s = N[t, i, 0] * inv
            if s < 0.0 or (s == 0.0 and c < 0.0):  # the line's direction in [0, π)
                c = -c
                s = -s
            uc[i] = c
            us[i] = s
        if dead:
            continue
        for i in range(n):  # insertion sort by angle: a before b when a × b > 0
            order[i] = i
        for i in range(1, n):
            j = i
            while j > 0:
                a = order[j - 1]
                b = order[j]
                if uc[a] * us[b] - us[a] * uc[b] >= 0.0:
                    break
                order[j - 1] = b
                order[j] = a
                j -= 1
        widest = 0
        for k in range(n):  # arc k from line order[k] to order[k + 1] (the last to −order[0])
            a = order[k]
            if k + 1 < n:
                bc = uc[order[k + 1]]
                bs = us[order[k + 1]]
            else:
                bc = -uc[order[0]]
                bs = -us[order[0]]
            chord2[k] = (bc - uc[a]) ** 2 + (bs - us[a]) ** 2
            if chord2[k] > chord2[widest]:
                widest = k
        max_rho_hi = 0.0
        min_rho_lo = np.inf
        for i in range(n):
            max_rho_hi = max(max_rho_hi, rho[i] * inv_hi[i])
            min_rho_lo = min(min_rho_lo, rho[i] * inv_lo[i])
        # the quick probe (see good_half_r2) passes when sin(w/2) >= max_rho_hi / min_rho_lo
        need = max_rho_hi / (min_rho_lo * (1.0 + box_rtol))
        quick2 = 4.0 * max(need * need, sin_quick * sin_quick)
        # code of arc k = code of arc 0 ^ (xor of the row bits crossed at start[1..k]); the
        # signs at the middle of the widest arc (>= π/n wide) are exact
        before_widest = 0
        for k in range(1, widest + 1):
            before_widest ^= 1 << (n - 1 - order[k])
        a = order[widest]
        b = order[(widest + 1) % n]
        sign_b = 1.0 if widest + 1 < n else -1.0
        mc, ms = _arc_middle(uc[a], us[a], sign_b * uc[b], sign_b * us[b])
        base = 0
        for i in range(n):
            if N[t, i, 0] * mc + N[t, i, 1] * ms < 0.0:
                base |= 1 << (n - 1 - i)
        base ^= before_widest
        before = 0
        for k in range(n):
            if k > 0:
                before ^= 1 << (n - 1 - order[k])
            code = -1
            if chord2[k] >= quick2:
                code = base ^ before
            else:
                left = order[k]
                right = order[(k + 1) % n]
                sh = 0.5 * math.sqrt(chord2[k])
                room = (2.0 * math.asin(min(sh, 1.0)) + angle_eps) * H
                if room * rho[left] < lo_tol[left] or room * rho[right] < lo_tol[right]:
                    continue  # thin: no good sign vector fits
                if not sh >= sin_min:
                    fallback[t] = True
                    break
                sign_b = 1.0 if k + 1 < n else -1.0
                mc, ms = _arc_middle(uc[left], us[left], sign_b * uc[right], sign_b * us[right])
                max_hi = 0.0
                min_lo = np.inf
                code = 0
                for i in range(n):
                    v = N[t, i, 0] * mc + N[t, i, 1] * ms
                    x = abs(v)
                    max_hi = max(max_hi, x * inv_hi[i])
                    min_lo = min(min_lo, x * inv_lo[i])
                    if v < 0.0:
                        code |= 1 << (n - 1 - i)
                if not max_hi / min_lo <= 1.0 + box_rtol:
                    fallback[t] = True
                    break
            if code & top:  # canonical: drive 0 '+'
                code ^= S - 1
            b1, m1, b2, m2 = _pair_bytes(code, S)
            bits[t, b1] |= m1
            bits[t, b2] |= m2
        if fallback[t]:
            for j in range(bits.shape[1]):
                bits[t, j] = 0
