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
- :func:`place_cycle` — all of it for one cycle: the sign vector to use, the per-point arrays and
  attributes stored in the trajectory file, and the report lines.

Nothing here reads files: the caller passes a :class:`rpmap.io.areas.MapFile`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rpmap._typing import FloatArray, IntArray
from rpmap.errors import ResultFileError, RpmapError
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot_text
from rpmap.signs import sign_string

#: J⁺ of the map's robot and the cycle's robot must agree to this relative tolerance
#: (``|ΔJ| ≤ SAME_ROBOT_RTOL · (1 + |J|)``) when the two robot files differ in text.
SAME_ROBOT_RTOL = 1e-9
#: A cycle coordinate counts as on a one-value grid axis within this distance (file units: m, deg).
SINGLE_VALUE_TOL = 1e-9
#: Degrees in a full turn (wrapping axes of map files are in degrees).
FULL_TURN_DEG = 360.0
#: Points outside the area listed one per line in the report; the rest are counted.
MAX_LISTED_POINTS = 20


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
        A :class:`rpmap.io.areas.MapFile`.
    poses
        Shape (P, m): poses (m, rad) where the kinematics are compared when the texts differ.
    """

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
        A :class:`rpmap.io.areas.MapFile`.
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


@dataclass(frozen=True)
class CyclePlacement:
    """A cycle placed on an areas map (:func:`place_cycle`).

    Attributes
    ----------
    sign_index
        The sign vector to use along the cycle.
    arrays
        Per point, stored under /areas of the trajectory file: inside, good, on_grid (P,) bool,
        grid_index (P, m) int64, grid_pose (P, m) file units (m, deg).
    attrs
        Root attributes of the trajectory file: areas_path (absolute), areas_sign,
        areas_area_id, areas_chosen_by.
    lines
        The report: the area used and every cycle point outside it.
    """

    sign_index: int
    arrays: dict[str, np.ndarray]
    attrs: dict[str, object]
    lines: list[str]


def place_cycle(robot, robot_text: str, cycle, mf, sign: int | None = None) -> CyclePlacement:
    """Check that the map ``mf`` is of ``robot``, map every point of ``cycle`` to its nearest
    grid pose and choose the sign vector and area (:func:`choose_area`; with ``sign``, that sign
    vector's area holding the most points).

    Raises
    ------
    ResultFileError
        The map is of another robot (:func:`check_same_robot`).
    """
    check_same_robot(robot, robot_text, mf, cycle.X)
    X_file = robot.to_file_units(cycle.X)
    index = nearest_grid_indices(mf.axes, mf.wraps, X_file)
    flat = np.ravel_multi_index(tuple(index.T), mf.shape)
    on_grid = on_grid_mask(mf.axes, mf.wraps, X_file, index)
    choice = choose_area(mf, flat, sign)
    inside = choice.inside & on_grid
    k, n = choice.sign_index, robot.n
    grid_pose = np.stack([mf.axes[i][1][index[:, i]] for i in range(robot.m)], axis=1)
    P = cycle.n_points
    how = "most cycle points" if sign is None else "most cycle points of the --sign areas"
    area = (
        f"area {choice.area_id} of {int(mf.n_areas[k])} ({how})"
        if choice.area_id
        else "no area of it holds a cycle point"
    )
    lines = [
        f"areas map {mf.path}: sign vector {sign_string(k, n)}, {area}: {int(inside.sum())} "
        f"of {P} points inside (each point is mapped to its nearest grid pose)"
    ]
    outside = np.flatnonzero(~inside)
    if outside.size:
        names = ", ".join(robot.file_coordinate_names())
        lines.append(
            f"{outside.size} of {P} cycle points outside the area (QP solved there anyway): "
            f"index, t, pose ({names})"
        )
        for p in outside[:MAX_LISTED_POINTS]:
            pose = ", ".join(f"{v:.6g}" for v in X_file[p])
            why = (
                "off the map's grid"
                if not on_grid[p]
                else ("good in another area" if choice.good[p] else "not good")
            )
            lines.append(f"  {p}  t = {cycle.t[p]:g}  ({pose})  {why}")
        if outside.size > MAX_LISTED_POINTS:
            lines.append(f"  ... {outside.size - MAX_LISTED_POINTS} more")
    else:
        lines.append("every cycle point is inside the area")
    arrays = {
        "inside": inside,
        "good": choice.good,
        "on_grid": on_grid,
        "grid_index": index,
        "grid_pose": grid_pose,
    }
    attrs = {
        "areas_path": str(Path(mf.path).resolve()),
        "areas_sign": sign_string(k, n),
        "areas_area_id": int(choice.area_id),
        "areas_chosen_by": choice.chosen_by,
    }
    return CyclePlacement(sign_index=k, arrays=arrays, attrs=attrs, lines=lines)
