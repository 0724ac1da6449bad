"""Platform kinds: how the platform coordinates X place the legs' anchor points in the base frame.

Conventions
-----------
- ``point2d``: X = (x, y) [m]; every leg attaches at the point itself.
- ``planar``: X = (x, y, psi) [m, m, rad]; anchor a (platform frame) lies at
  ``p = (x, y) + R(psi) a`` with R the rotation by psi counter-clockwise.
- ``point3d``: X = (x, y, z) [m].
- ``spatial``: X = (x, y, z, roll, pitch, yaw) [m, m, m, rad, rad, rad];
  ``p = (x, y, z) + R a`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (roll about the base x axis first,
  then pitch about the base y axis, then yaw about the base z axis). J⁺ and its Hessians are taken
  with respect to these angles, not the twist.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap._typing import FloatArray


@dataclass(frozen=True)
class PlatformKind:
    """Name, coordinates and dimension of a platform kind."""

    name: str
    coordinates: tuple[str, ...]
    angular: tuple[bool, ...]
    dim: int  # dimension of the base space the legs live in (2 or 3)

    @property
    def m(self) -> int:
        return len(self.coordinates)

    @property
    def has_orientation(self) -> bool:
        return any(self.angular)

    @property
    def file_coordinates(self) -> tuple[str, ...]:
        """The coordinates as files name them (the ``workspace`` keys): angles carry ``_deg``."""
        return tuple(f"{c}_deg" if a else c for c, a in zip(self.coordinates, self.angular))


PLATFORM_KINDS: dict[str, PlatformKind] = {
    "point2d": PlatformKind("point2d", ("x", "y"), (False, False), 2),
    "planar": PlatformKind("planar", ("x", "y", "psi"), (False, False, True), 2),
    "point3d": PlatformKind("point3d", ("x", "y", "z"), (False, False, False), 3),
    "spatial": PlatformKind(
        "spatial", ("x", "y", "z", "roll", "pitch", "yaw"), (False,) * 3 + (True,) * 3, 3
    ),
}


def _rot2(psi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """R(psi), dR/dpsi, d²R/dpsi², each (P, 2, 2)."""
    c, s = np.cos(psi), np.sin(psi)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    dR = np.stack([np.stack([-s, -c], -1), np.stack([c, -s], -1)], -2)
    return R, dR, -R


def _axis_rotation(angle: FloatArray, axis: int, order: int) -> FloatArray:
    """The ``order``-th derivative (0, 1, 2) of the rotation about base axis ``axis``: (P, 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    # derivatives of (c, s): 0 → (c, s), 1 → (−s, c), 2 → (−c, −s)
    dc, ds = [(c, s), (-s, c), (-c, -s)][order]
    one = np.ones_like(angle) if order == 0 else np.zeros_like(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]  # the plane the rotation acts in
    R = np.zeros(angle.shape + (3, 3))
    R[..., axis, axis] = one
    R[..., i, i] = dc
    R[..., j, j] = dc
    R[..., i, j] = -ds
    R[..., j, i] = ds
    return R


def _rotate_about(
    points: list[FloatArray], axis: int, c: FloatArray, s: FloatArray
) -> list[FloatArray]:
    """Rotate points given as 3 component arrays (P, n) about base axis ``axis`` (cos c, sin s
    of shape (P, 1))."""
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = list(points)
    out[i] = c * points[i] - s * points[j]
    out[j] = s * points[i] + c * points[j]
    return out


def _cross_axis(axis: int, points: list[FloatArray]) -> list[FloatArray]:
    """e_axis x points (components (P, n)): the derivative of a rotation about the axis."""
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = [np.zeros_like(points[0])] * 3
    out[i] = -points[j]
    out[j] = points[i]
    return out


def _spatial_first_order(
    angles: FloatArray, anchors: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """R a (P, n, 3) and its derivatives w.r.t. roll, pitch, yaw (P, n, 3, 3) for R = Rz Ry Rx.

    Uses dRx/droll = [e_x]x Rx (and alike): d(Rz Ry Rx a)/droll = Rz Ry (e_x x Rx a), etc.;
    elementwise on (P, n) component arrays instead of batched 3 x 3 products.
    """
    cos = np.cos(angles)[:, :, None]  # (P, 3, 1)
    sin = np.sin(angles)[:, :, None]
    P, n = angles.shape[0], anchors.shape[0]
    a = [np.broadcast_to(anchors[:, k], (P, n)) for k in range(3)]
    q1 = _rotate_about(a, 0, cos[:, 0], sin[:, 0])
    q2 = _rotate_about(q1, 1, cos[:, 1], sin[:, 1])
    p_rel = _rotate_about(q2, 2, cos[:, 2], sin[:, 2])
    d_roll = _rotate_about(
        _rotate_about(_cross_axis(0, q1), 1, cos[:, 1], sin[:, 1]), 2, cos[:, 2], sin[:, 2]
    )
    d_pitch = _rotate_about(_cross_axis(1, q2), 2, cos[:, 2], sin[:, 2])
    d_yaw = _cross_axis(2, p_rel)
    derivatives = np.empty((P, n, 3, 3))
    for k, d in enumerate((d_roll, d_pitch, d_yaw)):
        for c in range(3):
            derivatives[:, :, c, k] = d[c]
    return np.stack(p_rel, axis=-1), derivatives


def anchor_points(
    kind: PlatformKind, poses: FloatArray, anchors: FloatArray, second: bool = True
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Base-frame positions of the anchors and their first and second derivatives w.r.t. X.

    Only the orientation angles enter p non-linearly, so the second derivatives are returned for
    the angular block alone (a dense (m, m) block would be mostly zeros and dominate memory).

    Parameters
    ----------
    poses
        (P, m) platform coordinates, m and rad.
    anchors
        (n, dim) anchor points in the platform frame, m (ignored for point platforms).
    second
        Whether to compute the second derivatives.

    Returns
    -------
    p : (P, n, dim) m
    p_X : (P, n, dim, m)
    p_AA : (P, n, dim, a, a) or None — ∂²p/∂A_i∂A_j over the a angular coordinates A
        (``kind.angular`` says which); a = 0 for point platforms.
    """
    P, m = poses.shape
    n, dim = anchors.shape
    angular = [i for i, a in enumerate(kind.angular) if a]
    p_X = np.zeros((P, n, dim, m))
    p_X[:, :, range(dim), range(dim)] = 1.0
    position = poses[:, :dim]
    if not angular:
        p = np.broadcast_to(position[:, None, :], (P, n, dim)).copy()
        return p, p_X, (np.zeros((P, n, dim, 0, 0)) if second else None)
    if kind.name == "planar":
        R, dR, ddR = _rot2(poses[:, 2])
        p = position[:, None, :] + np.einsum("pij,nj->pni", R, anchors)
        p_X[:, :, :, 2] = np.einsum("pij,nj->pni", dR, anchors)
        p_AA = np.einsum("pij,nj->pni", ddR, anchors)[..., None, None] if second else None
        return p, p_X, p_AA
    # spatial: R = Rz(yaw) Ry(pitch) Rx(roll); derivative orders per factor
    angles = poses[:, 3:6]
    if not second:
        p_rel, p_X[:, :, :, 3:] = _spatial_first_order(angles, anchors)
        return position[:, None, :] + p_rel, p_X, None
    orders_needed = 3 if second else 2
    factors = [
        [_axis_rotation(angles[:, a], a, order) for order in range(orders_needed)] for a in range(3)
    ]

    def rotated_anchors(orders: tuple[int, int, int]) -> FloatArray:
        rx, ry, rz = (factors[a][orders[a]] for a in range(3))
        return np.matmul(rz @ ry @ rx, anchors.T).transpose(0, 2, 1)

    p = position[:, None, :] + rotated_anchors((0, 0, 0))
    p_AA = np.empty((P, n, dim, 3, 3)) if second else None
    for a in range(3):
        first = [0, 0, 0]
        first[a] = 1
        p_X[:, :, :, 3 + a] = rotated_anchors((first[0], first[1], first[2]))
        if second:
            for b in range(a, 3):
                orders = list(first)
                orders[b] += 1
                p_AA[:, :, :, a, b] = rotated_anchors((orders[0], orders[1], orders[2]))
                p_AA[:, :, :, b, a] = p_AA[:, :, :, a, b]
    return p, p_X, p_AA


def platform_rotation(kind: PlatformKind, poses: FloatArray) -> FloatArray:
    """Rotation platform → base, (P, dim, dim) (identity for point platforms)."""
    P = poses.shape[0]
    if kind.name == "planar":
        return _rot2(poses[:, 2])[0]
    if kind.name == "spatial":
        a = poses[:, 3:6]
        return (
            _axis_rotation(a[:, 2], 2, 0)
            @ _axis_rotation(a[:, 1], 1, 0)
            @ _axis_rotation(a[:, 0], 0, 0)
        )
    return np.broadcast_to(np.eye(kind.dim), (P, kind.dim, kind.dim)).copy()
