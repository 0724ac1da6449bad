"""Pose grids for maps: axes from a robot's workspace, command-line overrides, chunked flattening.

A map grid is the Cartesian product of one 1-D axis per platform coordinate, in the order of
``robot.coordinates``; poses are its C-order flattening (the last axis varies fastest),
P = prod(shape).

Wrap-around
-----------
An axis *wraps* (its first and last values are neighbours, so areas connect across the seam) iff it
is angular and its values cover exactly one full turn on a uniform step. Two spellings are accepted:

- end point omitted: ``-180:170:36`` (step 10°, ``lo + num*step == lo + 360°``);
- end point duplicated: ``-180:180:37`` — the last value equals the first modulo 360°, so it is the
  same pose twice; the duplicate end point is **dropped** (36 values remain) and the axis wraps.

Any other angular axis (a partial turn, or one value) does not wrap. Two values one turn apart
(``0:360:2``) are refused: both are the same pose, and dropping one leaves nothing to wrap. Angles are radians inside the
library and degrees on the command line and in map files.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from rpmap._typing import FloatArray
from rpmap.errors import PoseError
from rpmap.limits import MAX_CHUNKS

FULL_TURN = 2.0 * math.pi
# Relative tolerance (of one full turn) for "the last value repeats the first modulo 360°" and for
# "num steps make exactly one turn". Grids typed in degrees are exact to ~1e-15 turn.
WRAP_TOLERANCE = 1e-9
#: Most values on one grid axis (``--grid``; the robot file's workspace has the same limit).
MAX_AXIS_POINTS = 100_000
#: Most poses in one grid: beyond it the per-pose arrays alone cannot be allocated. ``--force``,
#: which overrides the disk-space and run-time estimates, does not override this.
MAX_GRID_POSES = 2**31
# Default number of poses per chunk: the unit of work for a worker, of progress and of --resume.
DEFAULT_CHUNK_SIZE = 1024


class WorkspaceAxis(Protocol):
    """What :func:`build_axes` reads of a workspace axis (:class:`rpmap.robot.GridAxis`)."""

    @property
    def name(self) -> str: ...

    @property
    def values(self) -> npt.ArrayLike: ...

_OVERRIDE_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*([^:]+):([^:]+):([^:]+)\s*$")


@dataclass(frozen=True)
class MapAxis:
    """One axis of a map grid.

    Attributes
    ----------
    name
        Coordinate name, as in ``robot.coordinates`` (e.g. ``"x"``, ``"psi"``), without ``_deg``.
    values
        Shape (num,): strictly increasing values, m for lengths, rad for angles. For a wrapping
        axis the duplicate end point (if any was given) is already dropped.
    angular
        True for an angle (file unit deg), False for a length (file unit m).
    wraps
        True when the axis covers one full turn: index 0 and index num-1 are neighbours.
    """

    name: str
    values: FloatArray
    angular: bool
    wraps: bool

    @property
    def unit(self) -> str:
        """Unit of the axis in map files and on the command line: ``"deg"`` or ``"m"``."""
        return "deg" if self.angular else "m"

    @property
    def file_values(self) -> FloatArray:
        """Shape (num,): values in file units (deg for angles, m for lengths)."""
        return np.degrees(self.values) if self.angular else np.asarray(self.values, dtype=float)


def make_axis(name: str, values: npt.ArrayLike, angular: bool) -> MapAxis:
    """Build an axis from SI values, detecting a full turn (and dropping a duplicate end point).

    Parameters
    ----------
    name
        Coordinate name.
    values
        Shape (num,): increasing values, m or rad.
    angular
        Whether the coordinate is an angle.

    Raises
    ------
    PoseError
        If the values are empty, not finite or not strictly increasing, span more than one
        turn, or have first and last values one turn apart without a uniform step of ≥ 3 values.
    """
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.size == 0:
        raise PoseError(f"grid axis {name!r} has no values")
    if not np.all(np.isfinite(v)):
        raise PoseError(f"grid axis {name!r} has non-finite values")
    if v.size > 1 and not np.all(np.diff(v) > 0):
        raise PoseError(f"grid axis {name!r} must be strictly increasing")
    wraps = False
    if angular and v.size >= 2:
        tol = WRAP_TOLERANCE * FULL_TURN
        steps = np.diff(v)
        uniform = bool(np.all(np.abs(steps - steps[0]) <= tol + 1e-9 * abs(steps[0])))
        if uniform and v.size >= 3 and abs((v[-1] - v[0]) - FULL_TURN) <= tol:
            # end point duplicated (same pose modulo 360°): drop it
            v = v[:-1].copy()
            wraps = True
        elif uniform and abs(v.size * steps[0] - FULL_TURN) <= tol:
            # end point omitted: one more step closes the turn
            wraps = True
        elif v[-1] - v[0] > FULL_TURN + tol:
            raise PoseError(f"grid axis {name!r} spans more than one full turn")
        elif abs((v[-1] - v[0]) - FULL_TURN) <= tol:
            # e.g. [0, 360, 2]: the end point would be dropped, leaving no turn to wrap
            raise PoseError(
                f"grid axis {name!r}: its first and last values are the same angle (one full "
                "turn apart); give at least 3 values on a uniform step for a full turn"
            )
    return MapAxis(name=name, values=v, angular=bool(angular), wraps=wraps)


def parse_grid_override(text: str) -> tuple[str, float, float, int]:
    """Parse a ``--grid name=lo:hi:num`` option.

    Parameters
    ----------
    text
        ``"x=-0.2:0.2:41"`` or ``"psi_deg=-180:180:37"``; angles in degrees, the name with or
        without ``_deg``; ``num`` values from ``lo`` to ``hi`` inclusive (``numpy.linspace``).

    Returns
    -------
    tuple
        (name without ``_deg``, lo, hi, num) — lo and hi still in command-line units.

    Raises
    ------
    PoseError
        If the text is malformed, num < 1 or num > :data:`MAX_AXIS_POINTS`, or lo > hi
        (lo == hi needs num == 1).
    """
    match = _OVERRIDE_RE.match(text)
    if match is None:
        raise PoseError(f"--grid {text!r}: expected NAME=LO:HI:NUM, e.g. x=-0.2:0.2:41")
    name, lo_text, hi_text, num_text = match.groups()
    try:
        lo, hi = float(lo_text), float(hi_text)
        num = int(num_text)
    except ValueError as e:
        raise PoseError(f"--grid {text!r}: LO and HI must be numbers, NUM an integer") from e
    if num < 1:
        raise PoseError(f"--grid {text!r}: NUM must be >= 1, got {num}")
    if num > MAX_AXIS_POINTS:
        raise PoseError(f"--grid {text!r}: NUM must be <= {MAX_AXIS_POINTS}, got {num}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise PoseError(f"--grid {text!r}: LO and HI must be finite")
    if num == 1 and lo != hi:
        raise PoseError(f"--grid {text!r}: one value needs LO == HI")
    if num > 1 and not lo < hi:
        raise PoseError(f"--grid {text!r}: LO must be < HI")
    if name.endswith("_deg"):
        name = name[: -len("_deg")]
    return name, lo, hi, num


def build_axes(
    coordinates: Sequence[str],
    angular: Sequence[bool],
    workspace: Sequence[WorkspaceAxis],
    overrides: Sequence[str] = (),
) -> tuple[MapAxis, ...]:
    """Grid axes for a map: the robot's workspace, with ``--grid`` overrides applied.

    Parameters
    ----------
    coordinates
        ``robot.coordinates``, the m platform coordinate names; the axes come out in this order.
    angular
        ``robot.angular``, one bool per coordinate.
    workspace
        ``robot.workspace``: objects with ``.name`` and ``.values`` (SI: m, rad). A coordinate
        missing from it must be given by an override.
    overrides
        ``--grid`` texts, see :func:`parse_grid_override` (degrees for angles).

    Raises
    ------
    PoseError
        For an unknown coordinate, a coordinate given twice, one without any values, ``_deg``
        on a length, or more than :data:`MAX_GRID_POSES` poses.
    """
    coords = list(coordinates)
    values: dict[str, np.ndarray] = {}
    for axis in workspace:
        name = str(axis.name)
        if name.endswith("_deg"):
            name = name[: -len("_deg")]
        values[name] = np.asarray(axis.values, dtype=float)
    seen: set[str] = set()
    for text in overrides:
        name, lo, hi, num = parse_grid_override(text)
        if name not in coords:
            raise PoseError(
                f"--grid {text!r}: unknown coordinate {name!r}; this robot has {', '.join(coords)}"
            )
        if name in seen:
            raise PoseError(f"--grid: coordinate {name!r} given twice")
        is_angular = bool(angular[coords.index(name)])
        typed = _OVERRIDE_RE.match(text)  # parse_grid_override accepted the text
        if not is_angular and typed is not None and typed.group(1).endswith("_deg"):
            raise PoseError(
                f"--grid {text!r}: {name} is a length, in m, not an angle; "
                f"write {name}=LO:HI:NUM in m"
            )
        seen.add(name)
        v = np.linspace(lo, hi, num)
        values[name] = np.radians(v) if is_angular else v
    axes = []
    for name, is_angular in zip(coords, angular, strict=True):
        if name not in values:
            raise PoseError(f"no grid for coordinate {name!r}: give --grid {name}=LO:HI:NUM")
        axes.append(make_axis(name, values[name], bool(is_angular)))
    n_poses = math.prod(grid_shape(axes))
    if n_poses > MAX_GRID_POSES:
        raise PoseError(
            f"the grid has {n_poses:.4g} poses ({' x '.join(map(str, grid_shape(axes)))}), "
            f"more than {MAX_GRID_POSES} (2^31): use fewer points per axis"
        )
    return tuple(axes)


def grid_shape(axes: Sequence[MapAxis]) -> tuple[int, ...]:
    """Shape of the grid: one entry per axis, its number of values."""
    return tuple(int(a.values.size) for a in axes)


def count_chunks(n_poses: int, chunk_size: int) -> int:
    """Number of chunks of at most ``chunk_size`` poses covering ``n_poses`` poses."""
    if chunk_size < 1:
        raise PoseError(f"chunk size must be >= 1, got {chunk_size}")
    return -(-int(n_poses) // int(chunk_size))


def check_chunk_count(n_poses: int, chunk_size: int) -> int:
    """The number of chunks (:func:`count_chunks`), refused in one line above
    :data:`rpmap.limits.MAX_CHUNKS` (a tiny ``--chunk-size`` on a large grid).

    Raises
    ------
    PoseError
        ``--chunk-size N gives K chunks of the P-pose grid, more than MAX_CHUNKS; ...``.
    """
    n_chunks = count_chunks(n_poses, chunk_size)
    if n_chunks > MAX_CHUNKS:
        raise PoseError(
            f"--chunk-size {chunk_size} gives {n_chunks} chunks of the {n_poses}-pose grid, more "
            f"than {MAX_CHUNKS}; give a larger --chunk-size (at least "
            f"{-(-int(n_poses) // MAX_CHUNKS)})"
        )
    return n_chunks


def chunk_range(n_poses: int, chunk_size: int, chunk_index: int) -> tuple[int, int]:
    """Flat pose indices [start, stop) of chunk ``chunk_index``."""
    start = int(chunk_index) * int(chunk_size)
    return start, min(start + int(chunk_size), int(n_poses))


def poses_of_chunk(axes: Sequence[MapAxis], chunk_size: int, chunk_index: int) -> FloatArray:
    """Poses of one chunk of the C-order flattened grid.

    Returns
    -------
    numpy.ndarray
        Shape (chunk poses, m): lengths in m, angles in rad, columns in axis order.
    """
    shape = grid_shape(axes)
    start, stop = chunk_range(math.prod(shape), chunk_size, chunk_index)
    flat = np.arange(start, stop, dtype=np.int64)
    indices = np.unravel_index(flat, shape)
    poses = np.empty((flat.size, len(axes)), dtype=float)
    for j, (axis, idx) in enumerate(zip(axes, indices, strict=True)):
        poses[:, j] = axis.values[idx]
    return poses


def iter_pose_chunks(
    axes: Sequence[MapAxis], chunk_size: int = DEFAULT_CHUNK_SIZE
) -> Iterator[tuple[int, FloatArray]]:
    """Yield ``(chunk_index, poses)`` over the whole grid; memory does not grow with the grid.

    ``poses`` has shape (≤ chunk_size, m), SI units, C order; concatenated over the chunks they
    are the flattened grid.
    """
    n_poses = math.prod(grid_shape(axes))
    for k in range(count_chunks(n_poses, chunk_size)):
        yield k, poses_of_chunk(axes, chunk_size, k)
