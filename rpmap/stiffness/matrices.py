"""Workspace stiffness of a redundantly actuated parallel robot at given drive forces (4.1.1).

Every function here works on plain arrays, vectorised over P poses:

- ``jacobian`` J⁺ = dΦ/dX, shape (P, n, m): row k is drive k (rad/m or m/m, rad/rad for angles);
- ``hessian`` ∂²Φ_k/∂X_i∂X_j, shape (P, n, m, m);
- ``T`` drive forces, shape (P, n) or (n,): N for linear drives, N·m for rotary drives;
- stiffness matrices K, shape (P, m, m): K = ∂F_e/∂X (4.1.5), N/m for lengths (N·m/rad …
  for angles).

The sign convention is the thesis's: F_e is the force the environment exerts on the platform,
F_e = J⁺ᵀ T (4.1.3), so K_X = ∂F_e/∂X; a *restoring* robot has a positive definite K_X.

Gears (5.1.3–5.1.6): a drive with ratio i_k has motor angle Θ_k = i_k Φ_k; with T the *motor*
torques and K_Θ the motor stiffness, J_a⁺ = diag(i) J⁺ and ∂²Θ_k/∂X² = i_k ∂²Φ_k/∂X², so
K_X = Σ_k i_k T_k ∂²Φ_k/∂X² + J⁺ᵀ diag(i² k_Θ) J⁺; for one ratio i for all drives this is (5.1.6),
K_X = i K_Xa + i² J⁺ᵀ K_Θ J⁺. :func:`apply_gear_ratios` transforms (J⁺, H) once so that every
other function (and every control task) works unchanged on motor quantities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rpmap._typing import FloatArray
from rpmap.errors import PoseError, RpmapError
from rpmap.limits import MAX_DIRECTION_VALUES, MAX_DIRECTIONS

#: K_X counts as positive definite when its smallest eigenvalue exceeds this fraction of its
#: largest eigenvalue magnitude (guards against calling round-off "stiff").
POSITIVE_DEFINITE_RTOL = 1e-12

#: Seed of the fixed direction set used for m ≥ 4 by :func:`sample_directions` (deterministic).
DIRECTION_SAMPLE_SEED = 20000


def _as_stack(name: str, array: ArrayLike, ndim: int) -> FloatArray:
    """``array`` as float64 with a leading pose axis (added when it has ``ndim - 1`` dims)."""
    a = np.asarray(array, dtype=np.float64)
    if a.ndim == ndim - 1:
        a = a[np.newaxis]
    if a.ndim != ndim:
        raise PoseError(f"{name}: expected {ndim - 1} or {ndim} dimensions, got shape {a.shape}")
    return a


def _forces_per_pose(T: ArrayLike, n_poses: int, n: int, name: str = "T") -> FloatArray:
    """Broadcast drive forces (n,) or (P, n) to (P, n)."""
    t = np.asarray(T, dtype=np.float64)
    if t.ndim == 1:
        t = np.broadcast_to(t, (n_poses, t.shape[0]))
    if t.ndim != 2 or t.shape != (n_poses, n):
        raise PoseError(f"{name}: expected shape ({n},) or ({n_poses}, {n}), got {np.shape(T)}")
    return t


def active_stiffness(hessian: ArrayLike, T: ArrayLike) -> FloatArray:
    """Active stiffness K_Xa, (K_Xa)_ij = Σ_k T_k ∂²Φ_k/∂X_i∂X_j (4.1.7a).

    Parameters
    ----------
    hessian
        Shape (P, n, m, m) or (n, m, m): ∂²Φ_k/∂X_i∂X_j.
    T
        Shape (P, n) or (n,): drive forces (N or N·m), held constant while X varies.

    Returns
    -------
    ndarray
        Shape (P, m, m), symmetric (as the Hessians are).
    """
    H = _as_stack("hessian", hessian, 4)
    t = _forces_per_pose(T, H.shape[0], H.shape[1])
    return np.einsum("pk,pkij->pij", t, H)


def passive_stiffness(jacobian: ArrayLike, k_phi: ArrayLike) -> FloatArray:
    """Passive stiffness K_Xp = J⁺ᵀ K_Φ J⁺ with K_Φ = diag(k_phi) (4.1.8, 4.1.4a).

    Parameters
    ----------
    jacobian
        Shape (P, n, m) or (n, m): J⁺ = dΦ/dX.
    k_phi
        Shape (n,) or (P, n): drive stiffnesses (N·m/rad for rotary, N/m for linear drives);
        0 = compliant; (P, n) where they depend on the pose (a cable's EA / L).

    Returns
    -------
    ndarray
        Shape (P, m, m).
    """
    J = _as_stack("jacobian", jacobian, 3)
    k = np.asarray(k_phi, dtype=np.float64)
    if k.shape not in ((J.shape[1],), J.shape[:2]):
        raise PoseError(
            f"k_phi: expected shape ({J.shape[1]},) or {J.shape[:2]}, got {k.shape}"
        )
    return np.einsum("pki,pk,pkj->pij", J, np.broadcast_to(k, J.shape[:2]), J)


def apply_gear_ratios(
    jacobian: ArrayLike, hessian: ArrayLike, gear_ratio: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Kinematics seen from the motors: Θ_k = i_k Φ_k (5.1.3, 5.1.4).

    Parameters
    ----------
    jacobian
        Shape (P, n, m): J⁺ = dΦ/dX at the robot's input shafts.
    hessian
        Shape (P, n, m, m).
    gear_ratio
        Shape (n,) or scalar: i_k > 0 (motor turns per output turn; 10 for a 10:1 reduction).

    Returns
    -------
    (J_a, H_a)
        J_a⁺ = diag(i) J⁺ (P, n, m) and i_k ∂²Φ_k/∂X² (P, n, m, m). Use them with *motor*
        torques T and motor stiffnesses k_Θ: statics J_a⁺ᵀ T = F_e and (5.1.5) follow.
    """
    J = _as_stack("jacobian", jacobian, 3)
    H = _as_stack("hessian", hessian, 4)
    i = np.broadcast_to(np.asarray(gear_ratio, dtype=np.float64), (J.shape[1],))
    if not np.all(np.isfinite(i)) or np.any(i <= 0):
        raise RpmapError(f"gear_ratio: every ratio must be finite and > 0, got {i.tolist()}")
    return J * i[None, :, None], H * i[None, :, None, None]


@dataclass(frozen=True)
class StiffnessMatrices:
    """K_Xa, K_Xp and K_X = K_Xa + K_Xp (4.1.6) at P poses, each (P, m, m)."""

    K_Xa: FloatArray
    K_Xp: FloatArray

    @property
    def K_X(self) -> FloatArray:
        """Total workspace stiffness (P, m, m)."""
        return self.K_Xa + self.K_Xp

    def eigenvalues(self) -> FloatArray:
        """Eigenvalues of K_X, ascending, shape (P, m) (NaN rows where K_X has NaN)."""
        return stiffness_eigenvalues(self.K_X)

    def positive_definite(self) -> NDArray[np.bool_]:
        """Whether K_X is positive definite (restoring in every direction), shape (P,)."""
        return is_positive_definite(self.K_X)


def evaluate_stiffness(
    jacobian: ArrayLike,
    hessian: ArrayLike,
    T: ArrayLike,
    k_phi: ArrayLike,
    gear_ratio: ArrayLike | None = None,
) -> StiffnessMatrices:
    """K_Xa (4.1.7a) and K_Xp (4.1.8) at every pose for drive forces ``T``.

    Parameters
    ----------
    jacobian, hessian
        Shapes (P, n, m), (P, n, m, m) (or without the pose axis): J⁺ and ∂²Φ/∂X².
    T
        Shape (P, n) or (n,): drive forces; *motor* torques when ``gear_ratio`` is given.
    k_phi
        Shape (n,) or (P, n): drive stiffnesses; the motors' k_Θ when ``gear_ratio`` is given.
    gear_ratio
        Shape (n,) or scalar, optional: per-drive ratio i_k (5.1.6). ``None`` = direct drives.
    """
    J = _as_stack("jacobian", jacobian, 3)
    H = _as_stack("hessian", hessian, 4)
    if gear_ratio is not None:
        J, H = apply_gear_ratios(J, H, gear_ratio)
    return StiffnessMatrices(K_Xa=active_stiffness(H, T), K_Xp=passive_stiffness(J, k_phi))


def stiffness_eigenvalues(K: ArrayLike) -> FloatArray:
    """Eigenvalues, ascending, of the symmetric part of K (P, m, m) -> (P, m); NaN for NaN K."""
    K = _as_stack("K", K, 3)
    sym = 0.5 * (K + np.swapaxes(K, -1, -2))
    out = np.full(K.shape[:2], np.nan)
    finite = np.all(np.isfinite(sym), axis=(1, 2))
    if np.any(finite):
        out[finite] = np.linalg.eigvalsh(sym[finite])
    return out


def is_positive_definite(K: ArrayLike) -> NDArray[np.bool_]:
    """Whether each K (P, m, m) is positive definite; False where K has NaN.

    The smallest eigenvalue must exceed ``POSITIVE_DEFINITE_RTOL`` times the largest eigenvalue
    magnitude (and be > 0).
    """
    return positive_definite_of(stiffness_eigenvalues(K))


def positive_definite_of(eig: ArrayLike) -> NDArray[np.bool_]:
    """:func:`is_positive_definite` from the eigenvalues (P, m), ascending, of
    :func:`stiffness_eigenvalues` (for callers that keep them too)."""
    eig = np.asarray(eig, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        scale = np.max(np.abs(eig), axis=1)
        return np.nan_to_num(eig[:, 0], nan=-1.0) > POSITIVE_DEFINITE_RTOL * np.nan_to_num(scale)


def _unit_directions(directions: ArrayLike, m: int) -> FloatArray:
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim == 1:
        d = d[np.newaxis]
    if d.ndim != 2 or d.shape[1] != m:
        raise PoseError(f"directions: expected shape (m,) or (D, m) with m = {m}, got {d.shape}")
    norm = np.linalg.norm(d, axis=1)
    if np.any(norm == 0) or not np.all(np.isfinite(norm)):
        raise PoseError("directions: every direction must be a finite non-zero vector")
    return d / norm[:, None]


def directional_stiffness(K: ArrayLike, directions: ArrayLike) -> FloatArray:
    """Directional stiffness K_S(d) = dᵀ K d / dᵀ d (4.1.33) for every pose and direction.

    Parameters
    ----------
    K
        Shape (P, m, m) or (m, m): a workspace stiffness matrix (K_X, K_Xa or K_Xp).
    directions
        Shape (D, m) or (m,): directions d (any non-zero length; only the direction counts).
        With mixed units (x, y in m and psi in rad) the direction mixes them as given.

    Returns
    -------
    ndarray
        Shape (P, D): K_S in N/m (or the units of K).
    """
    K = _as_stack("K", K, 3)
    d = _unit_directions(directions, K.shape[1])
    return np.einsum("di,pij,dj->pd", d, K, d)


def check_directions(n_poses: int, count: int, option: str = "--directions") -> None:
    """Refuse, before anything is computed, more than :data:`rpmap.limits.MAX_DIRECTIONS`
    sampled directions, or more than :data:`rpmap.limits.MAX_DIRECTION_VALUES` directions ×
    poses (the K_S table).

    Raises
    ------
    PoseError
        One line naming ``option``, the count and the limit.
    """
    if count > MAX_DIRECTIONS or int(n_poses) * int(count) > MAX_DIRECTION_VALUES:
        raise PoseError(
            f"{option} {count}: {count} directions at {n_poses} poses, more than "
            f"{MAX_DIRECTIONS} directions or {MAX_DIRECTION_VALUES} values in all; give fewer "
            "directions or poses"
        )


def sample_directions(m: int, count: int) -> FloatArray:
    """``count`` unit directions spread over the unit sphere in R^m, shape (count, m).

    m = 1: ±1. m = 2: angles 2πj/count on the circle, j = 0 … count−1 (the first is +x).
    m = 3: a Fibonacci spiral on the sphere. m ≥ 4: normalised Gaussian samples from a fixed seed
    (``DIRECTION_SAMPLE_SEED``), so the set is the same on every run. K_S(d) = K_S(−d), so half
    of a circle already holds every value; the full turn is kept for plots over 0–360°.
    """
    if m < 1 or count < 1:
        raise RpmapError(
            f"sample_directions: need m ≥ 1 and count ≥ 1, got m = {m}, count = {count}"
        )
    if m == 1:
        return np.where(np.arange(count) % 2 == 0, 1.0, -1.0)[:, None]
    if m == 2:
        angle = 2.0 * np.pi * np.arange(count) / count
        return np.column_stack([np.cos(angle), np.sin(angle)])
    if m == 3:
        j = np.arange(count) + 0.5
        z = 1.0 - 2.0 * j / count
        r = np.sqrt(np.clip(1.0 - z**2, 0.0, None))
        theta = np.pi * (1.0 + np.sqrt(5.0)) * j
        return np.column_stack([r * np.cos(theta), r * np.sin(theta), z])
    rng = np.random.default_rng(DIRECTION_SAMPLE_SEED)
    d = rng.standard_normal((count, m))
    return d / np.linalg.norm(d, axis=1, keepdims=True)
