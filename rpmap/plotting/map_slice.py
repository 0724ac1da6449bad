"""Choosing what to draw from a map file: the plotted coordinates, the fixed ones, the sign vectors.

No matplotlib here: these helpers turn the user's choices (``--axes x,y``, ``--slice psi=45``,
``--sign +-+-``, ``--top K``) into grid indices, and say what they chose in words for the titles.
Values are in FILE units throughout (m for lengths, deg for angles), as in the map file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rpmap.errors import PoseError
from rpmap.signs import parse_sign

#: Largest number of panels (sign vectors or slice values) in one small-multiples figure.
MAX_PANELS = 64
#: A requested slice value may lie this many grid steps beyond either end of a (non-wrapping) axis.
OFF_GRID_STEPS = 0.5
#: Absolute tolerance for "beyond the end" on an axis with a single value, in file units.
SINGLE_VALUE_TOLERANCE = 1e-9
#: Degrees in a full turn (wrapping axes are in degrees in map files).
FULL_TURN_DEG = 360.0
#: Suffix angular coordinates carry in robot files and on the command line.
DEG_SUFFIX = "_deg"
#: Coordinates that are positions of the platform's reference point, and their base-point column.
POSITION_COLUMNS = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class FixedCoordinate:
    """One coordinate held at a grid value.

    Attributes
    ----------
    axis
        Position of the coordinate in the map's grid (and pose columns).
    name
        Axis name as in the map file (``"psi"``, not ``"psi_deg"``).
    index
        Grid index of the value used.
    value
        The grid value used, file units.
    unit
        ``"m"`` or ``"deg"``.
    requested
        The value the user asked for (file units), or None when the middle of the axis was taken.
    """

    axis: int
    name: str
    index: int
    value: float
    unit: str
    requested: float | None

    def describe(self) -> str:
        """``"psi = 40°"``, with ``(nearest grid value to 45°)`` or ``(grid middle)`` as needed."""
        text = f"{self.name} = {format_value(self.value, self.unit)}"
        if self.requested is None:
            return text + " (grid middle)"
        if not np.isclose(self.requested, self.value, rtol=0.0, atol=1e-9):
            return text + f" (nearest grid value to {format_value(self.requested, self.unit)})"
        return text


@dataclass(frozen=True)
class MapSlice:
    """A sub-grid of a map: some coordinates free (plotted), the others fixed at grid values.

    Attributes
    ----------
    free
        Indices (into the map's axes) of the plotted coordinates, in plot order (horizontal first).
    fixed
        The other coordinates, in grid order.
    """

    free: tuple[int, ...]
    fixed: tuple[FixedCoordinate, ...]

    def take(self, array: np.ndarray) -> np.ndarray:
        """The slice of a grid-shaped array.

        Parameters
        ----------
        array
            Shape (*shape) of the map grid.

        Returns
        -------
        numpy.ndarray
            Shape (len(axis free[0]), len(axis free[1]), …): free axes in plot order.
        """
        index: list[int | slice] = [slice(None)] * array.ndim
        for fixed in self.fixed:
            index[fixed.axis] = fixed.index
        sliced = array[tuple(index)]
        # remaining axes are the free ones in grid order; put them in plot order
        order = sorted(self.free)
        return np.transpose(sliced, [order.index(k) for k in self.free])

    def describe(self) -> str:
        """The fixed coordinates in words, e.g. ``"psi = 40° (nearest grid value to 45°)"``."""
        return ", ".join(f.describe() for f in self.fixed)


def format_value(value: float, unit: str) -> str:
    """``40°`` for degrees, ``0.25 m`` for metres (4 significant digits)."""
    if unit == "deg":
        return f"{value:.4g}°"
    return f"{value:.4g} {unit}"


def axis_names(axes: Sequence[tuple[str, np.ndarray, str]]) -> tuple[str, ...]:
    return tuple(name for name, _, _ in axes)


def resolve_axis_name(axes: Sequence[tuple[str, np.ndarray, str]], name: str, what: str) -> int:
    """Index of the axis called ``name`` (``psi`` or ``psi_deg`` for an angle).

    Raises
    ------
    PoseError
        No such coordinate in the map.
    """
    names = axis_names(axes)
    key = name.strip()
    if key not in names and key.endswith(DEG_SUFFIX):
        base = key[: -len(DEG_SUFFIX)]
        if base in names and axes[names.index(base)][2] == "deg":
            key = base
    if key not in names:
        raise PoseError(
            f"{what}: unknown coordinate {name!r}; the map's coordinates are {', '.join(names)}"
        )
    return names.index(key)


def parse_slice_options(texts: Sequence[str]) -> dict[str, float]:
    """``["psi=45", "z=0.5"]`` → ``{"psi": 45.0, "z": 0.5}`` (file units: m, deg).

    Raises
    ------
    PoseError
        An entry that is not ``NAME=NUMBER`` or names a coordinate twice.
    """
    result: dict[str, float] = {}
    for text in texts:
        name, sep, value = text.partition("=")
        name = name.strip()
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if not sep or not name or not np.isfinite(number):
            raise PoseError(
                f"--slice {text!r}: expected NAME=VALUE (m, or deg for angles), e.g. psi=45"
            )
        if name in result:
            raise PoseError(f"--slice {text!r}: {name} is given twice")
        result[name] = number
    return result


def nearest_index(values: np.ndarray, value: float, unit: str, wraps: bool, what: str) -> int:
    """Index of the grid value nearest to ``value`` (modulo 360° on a wrapping axis).

    Raises
    ------
    PoseError
        ``value`` lies off the grid: more than half a step beyond either end of a non-wrapping axis.
    """
    values = np.asarray(values, dtype=float)
    if wraps:
        distance = np.abs((values - value + FULL_TURN_DEG / 2) % FULL_TURN_DEG - FULL_TURN_DEG / 2)
        return int(np.argmin(distance))
    if values.size > 1:
        tolerance = OFF_GRID_STEPS * float(np.min(np.diff(values)))
    else:
        tolerance = SINGLE_VALUE_TOLERANCE
    lo, hi = float(values[0]), float(values[-1])
    if not lo - tolerance <= value <= hi + tolerance:
        span = (
            f"{format_value(lo, unit)}"
            if values.size == 1
            else f"{format_value(lo, unit)} to {format_value(hi, unit)}, {values.size} values"
        )
        raise PoseError(f"{what}: {format_value(value, unit)} is off the grid ({span})")
    return int(np.argmin(np.abs(values - value)))


def select_slice(
    axes: Sequence[tuple[str, np.ndarray, str]],
    wraps: Sequence[bool],
    free: Sequence[str] | None,
    fixed: Mapping[str, float] | None = None,
    n_free: int = 2,
) -> MapSlice:
    """Choose the plotted coordinates and fix every other one at a grid value.

    Parameters
    ----------
    axes
        The map's axes: (name, values in file units (num,), unit).
    wraps
        Per axis: True when it covers a full turn.
    free
        Names of the plotted coordinates (``n_free`` of them), or None for the first ``n_free`` axes
        that are not fixed (by default x, y).
    fixed
        Coordinate name → value in file units (m, deg); the nearest grid value is used. Coordinates
        neither free nor given here are fixed at the grid value nearest the middle of their axis
        (on an axis that wraps, the angle half a turn from its first value: 0° for -180…170°).
    n_free
        How many coordinates are plotted (2 for maps, 3 for volumes).

    Raises
    ------
    PoseError
        Unknown or repeated coordinates, a slice of a plotted coordinate, a value off the grid, or
        a map with fewer than ``n_free`` coordinates.
    """
    fixed = dict(fixed or {})
    fixed_index: dict[int, float] = {}
    for name, value in fixed.items():
        k = resolve_axis_name(axes, name, f"--slice {name}={value:g}")
        if k in fixed_index:
            raise PoseError(f"--slice {name}={value:g}: {axes[k][0]} is given twice")
        fixed_index[k] = float(value)
    if len(axes) < n_free:
        raise PoseError(f"the map has {len(axes)} coordinates; this plot needs {n_free}")
    if free is None:
        free_index = [k for k in range(len(axes)) if k not in fixed_index][:n_free]
        if len(free_index) < n_free:
            raise PoseError(
                f"--slice fixes {len(fixed_index)} of the map's {len(axes)} coordinates; "
                f"{n_free} must stay free"
            )
    else:
        free_index = [resolve_axis_name(axes, name, "--axes") for name in free]
        if len(free_index) != n_free or len(set(free_index)) != n_free:
            raise PoseError(
                f"--axes {','.join(free)}: give {n_free} different coordinates of "
                f"{', '.join(axis_names(axes))}"
            )
    both = sorted(set(free_index) & set(fixed_index))
    if both:
        raise PoseError(f"--slice {axes[both[0]][0]}: it is a plotted coordinate (--axes)")
    fixed_list = []
    for k, (name, values, unit) in enumerate(axes):
        if k in free_index:
            continue
        requested = fixed_index.get(k)
        if requested is None:
            # the middle of the values; of a full turn, the angle opposite its start (0° for -180°)
            if wraps[k]:
                middle = float(values[0]) + FULL_TURN_DEG / 2
            else:
                middle = (float(values[0]) + float(values[-1])) / 2
            index = nearest_index(values, middle, unit, bool(wraps[k]), name)
        else:
            what = f"--slice {name}={requested:g}"
            index = nearest_index(values, requested, unit, bool(wraps[k]), what)
        fixed_list.append(FixedCoordinate(k, name, index, float(values[index]), unit, requested))
    return MapSlice(free=tuple(free_index), fixed=tuple(fixed_list))


def select_signs(
    sign_strings: Sequence[str],
    n: int,
    rank: np.ndarray,
    has_good: np.ndarray,
    signs: Sequence[str] = (),
    top: int | None = None,
    limit: int = MAX_PANELS,
) -> list[int]:
    """Sign-vector indices to draw, one panel each.

    Parameters
    ----------
    sign_strings
        Shape (S,): ``'+-+-'`` of every index.
    rank
        Shape (S,): sign indices by coverage, descending.
    has_good
        Shape (S,) bool: sign vectors with any good pose (in what is shown).
    signs
        Sign vectors chosen by the user (``'+-+-'`` or ``'[+1 -1 +1 -1]'``), in this order.
    top
        Or the ``top`` best covered ones (of those with a good pose).
    limit
        More panels than this is an error that suggests ``--top``.

    Returns
    -------
    list of int
        Without ``signs`` and ``top``: every sign vector with a good pose, best covered first.

    Raises
    ------
    PoseError
        A malformed sign vector, ``--sign`` together with ``--top``, or too many panels.
    """

    if signs and top is not None:
        raise PoseError("give either --sign or --top, not both")
    if signs:
        chosen = []
        for text in signs:
            k = parse_sign(text, n)
            if k not in chosen:
                chosen.append(k)
    else:
        ranked = [int(k) for k in rank if has_good[int(k)]]
        if top is not None:
            if top < 1:
                raise PoseError(f"--top {top}: must be at least 1")
            ranked = ranked[:top]
        chosen = ranked
    if len(chosen) > limit:
        raise PoseError(
            f"{len(chosen)} sign vectors to draw, more than {limit} panels; "
            f"choose some with --top K or --sign {sign_strings[chosen[0]]}"
        )
    return chosen


__all__ = [
    "MAX_PANELS",
    "POSITION_COLUMNS",
    "FixedCoordinate",
    "MapSlice",
    "format_value",
    "nearest_index",
    "parse_slice_options",
    "resolve_axis_name",
    "select_signs",
    "select_slice",
]
