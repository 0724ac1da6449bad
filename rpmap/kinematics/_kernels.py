"""numba kernels of :mod:`rpmap.kinematics.compiled` (imported on first use: compiling or loading
the cache costs ~0.1-0.3 s, which commands that draw no map should not pay).

The per-leg arithmetic is each leg kind's kernel function, plain Python in the kind's file
(loading a robot imports no numba); here it is compiled, and the dispatch on the kinds'
``kernel_code``. numba's cache does not see changes to those files: after
editing a kind's kernel function, delete ``rpmap/kinematics/__pycache__/*.nbi`` (CONTRIBUTING.md).
"""

from __future__ import annotations

import math

import numpy as np

from rpmap._numba import njit
from rpmap.robot.legs import rotary, rotary_spatial, slider, telescopic
from rpmap.robot.legs.cable import CableLeg
from rpmap.robot.legs.rotary import RotaryLeg
from rpmap.robot.legs.rotary_spatial import SpatialRotaryLeg
from rpmap.robot.legs.slider import SliderLeg
from rpmap.robot.legs.telescopic import TelescopicLeg

# the kinds' kernel functions, plain Python in their files (loading a robot imports no numba),
# compiled here, inlined into the dispatch
_leg_kernel = njit(cache=True, nogil=True, error_model="numpy", inline="always")
rotary_kernel = _leg_kernel(rotary.rotary_kernel)
rotary3d_kernel = _leg_kernel(rotary_spatial.rotary3d_kernel)
slider_kernel = _leg_kernel(slider.slider_kernel)
telescopic_kernel = _leg_kernel(telescopic.telescopic_kernel)

# the dispatch's codes (numba freezes globals into the compiled code); robots with other legs go
# to the numpy kinematics (rpmap.kinematics.compiled)
ROTARY = RotaryLeg.kernel_code
SLIDER = SliderLeg.kernel_code
TELESCOPIC = TelescopicLeg.kernel_code
ROTARY3D = SpatialRotaryLeg.kernel_code
CABLE = CableLeg.kernel_code
KERNEL_CODES = frozenset({ROTARY, SLIDER, TELESCOPIC, ROTARY3D, CABLE})


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _rotate(v, axis, c, s):
    """Rotate the 3-vector v in place about base axis ``axis`` (as platform._rotate_about)."""
    if axis == 0:
        i, j = 1, 2
    elif axis == 1:
        i, j = 2, 0
    else:
        i, j = 0, 1
    vi = v[i]
    vj = v[j]
    v[i] = c * vi - s * vj
    v[j] = s * vi + c * vj


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _cross_axis(axis, v, out):
    """out = e_axis x v."""
    if axis == 0:
        i, j = 1, 2
    elif axis == 1:
        i, j = 2, 0
    else:
        i, j = 0, 1
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    out[i] = -v[j]
    out[j] = v[i]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _tridiagonalise(A, m, d, e, v, pvec):
    """Householder reduction of the symmetric m x m matrix A (overwritten) to tridiagonal form:
    diagonal d (m,), off-diagonal e (m,), e[i] couples d[i] and d[i + 1], e[m - 1] = 0;
    v, pvec (m,) work space."""
    for k in range(m - 2):
        norm2 = 0.0
        for i in range(k + 1, m):
            norm2 += A[i, k] * A[i, k]
        norm = math.sqrt(norm2)
        d[k] = A[k, k]
        if norm == 0.0:
            e[k] = 0.0
            continue
        alpha = -norm if A[k + 1, k] >= 0.0 else norm
        for i in range(k + 1, m):
            v[i] = A[i, k]
        v[k + 1] -= alpha
        vv = 0.0
        for i in range(k + 1, m):
            vv += v[i] * v[i]
        e[k] = alpha
        if vv == 0.0:
            continue
        beta = 2.0 / vv
        vp = 0.0
        for i in range(k + 1, m):  # p = beta A v on the trailing block
            acc = 0.0
            for j in range(k + 1, m):
                acc += A[i, j] * v[j]
            pvec[i] = beta * acc
            vp += v[i] * pvec[i]
        K = 0.5 * beta * vp
        for i in range(k + 1, m):
            pvec[i] -= K * v[i]  # q = p - K v
        for i in range(k + 1, m):  # A <- A - v qT - q vT
            for j in range(k + 1, m):
                A[i, j] -= v[i] * pvec[j] + pvec[i] * v[j]
    if m >= 2:
        d[m - 2] = A[m - 2, m - 2]
        e[m - 2] = A[m - 1, m - 2]
    d[m - 1] = A[m - 1, m - 1]
    e[m - 1] = 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _laguerre_root(d, e2, a, b, x, upward, tol):
    """The extreme root of det(T - x I) for the unreduced tridiagonal block T = d[a:b] (squared
    couplings e2) from x outside the spectrum (above it: the largest root; ``upward``: below
    it, the smallest). Laguerre's method converges monotonically (cubically near the root) for
    polynomials with real roots. Returns (root, converged)."""
    deg = b - a
    for _ in range(50):
        p0, p1 = 1.0, d[a] - x
        q0, q1 = 0.0, -1.0  # first derivative
        r0, r1 = 0.0, 0.0  # second derivative
        for k in range(a + 1, b):
            c = d[k] - x
            p2 = c * p1 - e2[k - 1] * p0
            q2 = c * q1 - p1 - e2[k - 1] * q0
            r2 = c * r1 - 2.0 * q1 - e2[k - 1] * r0
            p0, p1, q0, q1, r0, r1 = p1, p2, q1, q2, r1, r2
        if p1 == 0.0:
            return x, True
        G = q1 / p1
        Hh = G * G - r1 / p1
        root = math.sqrt(max((deg - 1) * (deg * Hh - G * G), 0.0))
        # the larger denominator (G's sign): a small step even where rounding flips p's sign
        step = deg / (G + root if G >= 0.0 else G - root)
        x_new = x - step
        if not (x_new > x if upward else x_new < x):  # monotone until rounding stops it
            return x, True
        x = x_new
        if abs(step) <= tol:
            return x, True
    return x, False


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _symmetric_extremes(A, m, work):
    """(smallest, largest, converged) eigenvalue of the symmetric positive semi-definite m x m
    matrix A (overwritten); work (4, m). Householder tridiagonalisation, then Laguerre's method
    on each unreduced block for its extreme eigenvalues only."""
    scale = 0.0
    for k in range(m):
        scale = max(scale, A[k, k])
    if scale == 0.0 or not math.isfinite(scale):
        return 0.0, scale, math.isfinite(scale)
    for i in range(m):  # entries of a semi-definite matrix are <= its largest diagonal entry
        for j in range(m):
            A[i, j] /= scale
    d = work[0]
    e = work[1]
    _tridiagonalise(A, m, d, e, work[2], work[3])
    e2 = work[2]
    for k in range(m):
        e2[k] = e[k] * e[k]
    lo = np.inf
    hi = -np.inf
    converged = True
    a = 0
    while a < m:
        b = a + 1  # block d[a:b]: split where the coupling is below rounding
        while b < m and abs(e[b - 1]) > 2.2e-16 * (abs(d[b - 1]) + abs(d[b])):
            b += 1
        g_lo = np.inf
        g_hi = -np.inf
        for k in range(a, b):  # Gershgorin bounds of the block
            radius = (abs(e[k - 1]) if k > a else 0.0) + (abs(e[k]) if k < b - 1 else 0.0)
            g_lo = min(g_lo, d[k] - radius)
            g_hi = max(g_hi, d[k] + radius)
        if b - a == 1:
            lo = min(lo, d[a])
            hi = max(hi, d[a])
        else:
            # tighter starts than Gershgorin's: the matrix is semi-definite (λ ≥ 0) and λ_max is
            # at most the block's Frobenius norm; 12.9 → 9.9 Laguerre steps per octapod pose
            frobenius2 = 0.0
            for k in range(a, b):
                frobenius2 += d[k] * d[k] + (2.0 * e2[k] if k < b - 1 else 0.0)
            g_lo = max(g_lo, 0.0)
            g_hi = min(g_hi, math.sqrt(frobenius2))
            for upward in (False, True):  # one call site: inlined once, compiled once
                x0 = g_lo - 1e-15 if upward else g_hi + 1e-15
                root, ok = _laguerre_root(d, e2, a, b, x0, upward, 1e-16)
                converged = converged and ok
                if upward:
                    lo = min(lo, root)
                else:
                    hi = max(hi, root)
        a = b
    return lo * scale, hi * scale, converged


@njit(cache=True, nogil=True, error_model="numpy")
def kinematics_kernel(
    poses, platform, dim, kinds, base, anchor, params, scale, sing_tol2, svd_below,
    reachable, jac, cond,
):
    P, m = poses.shape
    n = kinds.shape[0]
    p = np.zeros(3)
    pX = np.zeros((3, m))
    d = np.zeros(3)
    q1 = np.zeros(3)
    q2 = np.zeros(3)
    w = np.zeros(3)
    w2 = np.zeros(3)
    Fp = np.zeros(3)
    phi_p = np.zeros(3)
    gram = np.zeros((m, m))
    work = np.zeros((4, m))
    for t in range(P):
        X = poses[t]
        c2 = s2 = cr = sr = cp = sp = cy = sy = 0.0
        if platform == 1:
            c2 = math.cos(X[2])
            s2 = math.sin(X[2])
        elif platform == 3:
            cr, sr = math.cos(X[3]), math.sin(X[3])
            cp, sp = math.cos(X[4]), math.sin(X[4])
            cy, sy = math.cos(X[5]), math.sin(X[5])
        all_ok = True
        for k in range(n):
            if platform == 1:
                a0 = anchor[k, 0]
                a1 = anchor[k, 1]
                p[0] = X[0] + (c2 * a0 + -s2 * a1)
                p[1] = X[1] + (s2 * a0 + c2 * a1)
                pX[0, 2] = -s2 * a0 + -c2 * a1
                pX[1, 2] = c2 * a0 + -s2 * a1
            elif platform == 3:
                # R = Rz(yaw) Ry(pitch) Rx(roll): q1 = Rx a, q2 = Ry q1, p_rel = Rz q2
                for i in range(3):
                    q1[i] = anchor[k, i]
                _rotate(q1, 0, cr, sr)
                for i in range(3):
                    q2[i] = q1[i]
                _rotate(q2, 1, cp, sp)
                for i in range(3):
                    p[i] = q2[i]
                _rotate(p, 2, cy, sy)
                _cross_axis(0, q1, w)  # d/droll = Rz Ry (e_x x q1)
                _rotate(w, 1, cp, sp)
                _rotate(w, 2, cy, sy)
                for i in range(3):
                    pX[i, 3] = w[i]
                _cross_axis(1, q2, w)  # d/dpitch = Rz (e_y x q2)
                _rotate(w, 2, cy, sy)
                for i in range(3):
                    pX[i, 4] = w[i]
                _cross_axis(2, p, w2)  # d/dyaw = e_z x p_rel
                for i in range(3):
                    pX[i, 5] = w2[i]
                for i in range(3):
                    p[i] = X[i] + p[i]
            else:
                for i in range(dim):
                    p[i] = X[i]
            for i in range(dim):
                d[i] = p[i] - base[k, i]
            kind = kinds[k]
            if kind == ROTARY:
                ok, F_phi = rotary_kernel(d, dim, params, k, Fp)
            elif kind == SLIDER:
                ok, F_phi = slider_kernel(d, dim, params, k, Fp)
            elif kind == TELESCOPIC or kind == CABLE:
                ok, F_phi = telescopic_kernel(d, dim, params, k, Fp)
            elif kind == ROTARY3D:
                ok, F_phi = rotary3d_kernel(d, dim, params, k, Fp)
            else:  # not in KERNEL_CODES: never sent here
                ok, F_phi = False, 1.0
            if ok:
                ok = abs(F_phi) > sing_tol2 * scale[k]
            if ok:
                for i in range(dim):
                    phi_p[i] = -Fp[i] / F_phi
                for j in range(dim):  # the translational block of p_X is the identity
                    jac[t, k, j] = phi_p[j]
                for j in range(dim, m):
                    acc = 0.0
                    for i in range(dim):
                        acc += phi_p[i] * pX[i, j]
                    jac[t, k, j] = acc
            else:
                all_ok = False
                for j in range(m):
                    jac[t, k, j] = np.nan
        reachable[t] = all_ok
        if cond.shape[0] == 0:  # J⁺ only (the control distributor): no conditioning
            continue
        if not all_ok:
            cond[t] = 0.0
            continue
        for a in range(m):
            for b in range(a, m):
                acc = 0.0
                for k in range(n):
                    acc += jac[t, k, a] * jac[t, k, b]
                gram[a, b] = acc
                gram[b, a] = acc
        lo, hi, converged = _symmetric_extremes(gram, m, work)
        ratio = 0.0
        if hi > 0.0:
            ratio = math.sqrt(max(lo, 0.0) / hi)
        # the Gram matrix's rounding hides small ratios: the caller recomputes them from the
        # singular values (NaN marks them; numba's SVD would load scipy's LAPACK, ~0.3 s)
        cond[t] = ratio if ratio >= svd_below and converged else np.nan
