"""A work cycle on an anti-backlash map (``rpmap trajectory --areas MAP.h5``, thesis 4.2.22–23).

Inside an area of sign vector s (a connected component of the poses where s is good, labels
``/areas/labels`` of the map) the drive forces are the QP ``min T_asᵀT_as`` s.t.
``J⁺ᵀD(s)T_as = F_X``, ``T_min ≤ T_as ≤ T_max``, ``T_a = D(s)T_as``. This module connects a
cycle to a map:

- :func:`check_same_robot` — the map must describe the robot of the cycle: the robot file's text
  equals the map's ``robot_yaml``, or else both parse to robots with the same coordinates, drive
  count, drive bounds and kinematics (J⁺ at the cycle's poses, :data:`SAME_ROBOT_RTOL`).
- :func:`nearest_grid_indices` — every cycle point's nearest grid pose (per axis; nearest in every
  coordinate separately is the nearest in any per-axis metric; wrapping angular axes are measured
  modulo 360°).
- :func:`choose_area` — the sign vector and area containing the most cycle points (or the area of
  a given sign vector containing the most), and per point whether its nearest grid pose lies in it.

Nothing here reads files: the caller passes a :class:`rpmap.storage.MapFile`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rpmap.errors import ResultFileError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: J⁺ of the map's robot and the cycle's robot must agree to this relative tolerance
#: (``|ΔJ| ≤ SAME_ROBOT_RTOL · (1 + |J|)``) when the two robot files differ in text.
SAME_ROBOT_RTOL = 1e-9
#: A cycle coordinate counts as on a one-value grid axis within this distance (file units: m, deg).
SINGLE_VALUE_TOL = 1e-9
#: Degrees in a full turn (wrapping axes of map files are in degrees).
FULL_TURN_DEG = 360.0


@dataclass(frozen=True)
class AreaChoice:
    """The area of a map used for a cycle.

    Attributes
    ----------
    sign_index
        Sign vector s (contract index).
    area_id
        Area (label ≥ 1) of s holding the most cycle points; 0 when no point lies in any area of s.
    inside
        Shape (P,) bool: the point's nearest grid pose lies in that area.
    good
        Shape (P,) bool: the nearest grid pose is good for s (in any area of s).
    chosen_by
        "most cycle points" (no sign given) or "given sign".
    """

    sign_index: int
    area_id: int
    inside: npt.NDArray[np.bool_]
    good: npt.NDArray[np.bool_]
    chosen_by: str

    @property
    def n_inside(self) -> int:
        """Number of cycle points inside the area."""
        return int(np.count_nonzero(self.inside))


def check_same_robot(robot, robot_text: str, mf, poses: FloatArray) -> None:
    """Raise ResultFileError unless the map ``mf`` was made for ``robot``.

    Parameters
    ----------
    robot
        The cycle's :class:`rpmap.robot.Robot`.
    robot_text
        The text of its robot file.
    mf
        A :class:`rpmap.storage.MapFile`.
    poses
        Shape (P, m): poses (m, rad) where the kinematics are compared when the texts differ.
    """
    from rpmap.errors import RpmapError
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.robot import load_robot_text

    where = str(mf.path)
    if mf.n != robot.n or mf.m != robot.m:
        raise ResultFileError(
            f"{where}: map of a robot with n = {mf.n}, m = {mf.m}, not of {robot.name} "
            f"(n = {robot.n}, m = {robot.m})"
        )
    names = tuple(name for name, _, _ in mf.axes)
    if names != tuple(robot.coordinates):
        raise ResultFileError(
            f"{where}: map coordinates {', '.join(names)} are not the robot's "
            f"{', '.join(robot.coordinates)}"
        )
    if mf.robot_yaml == robot_text:
        return
    try:
        other = load_robot_text(mf.robot_yaml, source=f"{where}:robot_yaml")
    except RpmapError as e:
        raise ResultFileError(f"{where}: its robot description does not load ({e})") from e
    name = mf.attrs.get("robot_name", other.name)
    differs = None
    if tuple(other.coordinates) != tuple(robot.coordinates) or other.n != robot.n:
        differs = "coordinates or drives"
    elif not (
        np.array_equal(other.T_min, robot.T_min) and np.array_equal(other.T_max, robot.T_max)
    ):
        differs = "drive bounds T_min/T_max"
    else:
        a = evaluate_kinematics(robot, poses, hessians=False)
        b = evaluate_kinematics(other, poses, hessians=False)
        if not np.array_equal(a.reachable, b.reachable):
            differs = "reachable poses on the cycle"
        else:
            r = a.reachable
            Ja, Jb = a.jacobian[r], b.jacobian[r]
            if not np.all(np.abs(Ja - Jb) <= SAME_ROBOT_RTOL * (1 + np.abs(Ja))):
                differs = "kinematics (J+ on the cycle)"
    if differs is not None:
        raise ResultFileError(
            f"{where}: map of another robot ({name!r}, made from "
            f"{mf.attrs.get('robot_path', '?')}): {differs} differ from {robot.name}'s"
        )


def nearest_grid_indices(
    axes: Sequence[tuple[str, np.ndarray, str]],
    wraps: Sequence[bool],
    poses_file: npt.ArrayLike,
) -> IntArray:
    """Index of the nearest grid value on every axis, for every pose.

    Parameters
    ----------
    axes
        The map's axes: (name, values in file units (num,), unit) in pose-column order.
    wraps
        Per axis: the angular axis spans a full turn (distances modulo 360°).
    poses_file
        Shape (P, m): poses in FILE units (m, deg).

    Returns
    -------
    numpy.ndarray
        Shape (P, m) int64: grid indices; ``np.ravel_multi_index(idx.T, shape)`` gives the flat
        (C-order) pose index.
    """
    X = np.atleast_2d(np.asarray(poses_file, dtype=float))
    out = np.empty(X.shape, dtype=np.int64)
    for i, ((_, values, _), wrap) in enumerate(zip(axes, wraps, strict=True)):
        v = np.asarray(values, dtype=float)
        d = X[:, i][:, None] - v[None, :]
        if wrap:
            d = (d + FULL_TURN_DEG / 2) % FULL_TURN_DEG - FULL_TURN_DEG / 2
        out[:, i] = np.argmin(np.abs(d), axis=1)
    return out


def on_grid_mask(
    axes: Sequence[tuple[str, np.ndarray, str]],
    wraps: Sequence[bool],
    poses_file: npt.ArrayLike,
    index: npt.ArrayLike,
) -> npt.NDArray[np.bool_]:
    """Shape (P,) bool: every coordinate lies within half a grid step of its nearest grid value.

    Points off the grid (beyond its ends, or off the single value of a one-value axis, by more
    than :data:`SINGLE_VALUE_TOL`) are not judged by the map: callers count them as outside.
    """
    X = np.atleast_2d(np.asarray(poses_file, dtype=float))
    idx = np.asarray(index, dtype=np.int64)
    ok = np.ones(X.shape[0], dtype=bool)
    for i, ((_, values, _), wrap) in enumerate(zip(axes, wraps, strict=True)):
        v = np.asarray(values, dtype=float)
        d = X[:, i] - v[idx[:, i]]
        if wrap:
            continue  # a full turn: every angle is within half a step of a grid value
        if v.size == 1:
            ok &= np.abs(d) <= SINGLE_VALUE_TOL
            continue
        gaps = np.diff(v)
        left = np.concatenate([[gaps[0]], gaps])[idx[:, i]]  # step below the grid value
        right = np.concatenate([gaps, [gaps[-1]]])[idx[:, i]]  # step above
        half = np.where(d < 0, left, right) / 2
        ok &= np.abs(d) <= half * (1 + 1e-9)
    return ok


def choose_area(mf, flat_index: npt.ArrayLike, sign: int | None = None) -> AreaChoice:
    """The sign vector and area of ``mf`` that hold the most cycle points.

    Parameters
    ----------
    mf
        A :class:`rpmap.storage.MapFile`.
    flat_index
        Shape (P,): flat grid index of each cycle point's nearest grid pose.
    sign
        Use this sign vector (its area with the most points); default: search all sign vectors.
        Ties go to the larger area, then to the lower sign index.

    Returns
    -------
    AreaChoice
    """
    idx = np.asarray(flat_index, dtype=np.int64)
    rows = mf.good_bits[idx]  # (P, B)
    good_pts = np.unpackbits(rows, axis=1, bitorder="little")[:, : mf.n_signs].astype(bool)
    if sign is not None:
        candidates = [int(sign)]
    else:
        counts = good_pts.sum(axis=0)
        candidates = [int(k) for k in np.lexsort((np.arange(counts.size), -counts))]
        candidates = [k for k in candidates if counts[k] > 0] or [candidates[0]]
    best: tuple[int, int, int, int] | None = None  # (count, area size, -k, area id)
    best_labels: np.ndarray | None = None
    for k in candidates:
        if best is not None and good_pts[:, k].sum() < best[0]:
            break  # the rest hold fewer good points than the best area
        labels = mf.labels(k).reshape(-1)
        at = labels[idx]
        ids, counts = np.unique(at[at > 0], return_counts=True)
        if ids.size == 0:
            key = (0, 0, -k, 0)
        else:
            sizes = np.bincount(labels, minlength=int(ids.max()) + 1)[ids]
            j = int(np.lexsort((-ids, sizes, counts))[-1])  # most points, larger area, lower id
            key = (int(counts[j]), int(sizes[j]), -k, int(ids[j]))
        if best is None or key[:3] > best[:3]:
            best, best_labels = key, at
    if best is None or best_labels is None:  # pragma: no cover - candidates is never empty
        raise ResultFileError(f"{mf.path}: no sign vectors in the map")
    k, area = -best[2], best[3]
    inside = (best_labels == area) & (area > 0)
    return AreaChoice(
        sign_index=k,
        area_id=area,
        inside=inside,
        good=good_pts[:, k].copy(),
        chosen_by="most cycle points" if sign is None else "given sign",
    )
