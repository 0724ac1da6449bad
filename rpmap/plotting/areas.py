"""Figures of anti-backlash maps, drawn from a map file alone (thesis Fig. 5.9-5.15).

- :func:`plot_areas`: small multiples, one panel per sign vector, over two coordinates (Fig. 5.10,
  5.11, 5.13); other coordinates fixed at grid values.
- :func:`plot_slices`: one sign vector at several values of a third coordinate (Fig. 5.12, 5.15).
- :func:`plot_volume`: voxels of areas over three coordinates, e.g. (x, y, psi) (Fig. 5.14).
- :func:`plot_coverage`: bar charts of every sign vector's coverage and number of areas.

Every function returns a small frozen record with the Figure and the arrays it drew, so that tests
(and callers) can check the picture against the file. What a panel shows, per grid pose:

- good for the sign vector: filled, the colour telling the area (connected component, labelled
  over the whole grid, wrap-around included) the pose belongs to;
- reachable, tested, not good: blank (white);
- unreachable: light grey; singular (reachable, conditioning below the threshold, not tested):
  black dot; undecided (the engine stopped early): red cross;
- drive base positions: open circles numbered 1..n (when both plotted coordinates are positions).

Coordinates are drawn in file units (m, deg), as stored in the file.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from rpmap.errors import PoseError, RpmapError
from rpmap.plotting import fixed_signs_note, new_figure
from rpmap.plotting.map_slice import (
    MAX_PANELS,
    POSITION_COLUMNS,
    FixedCoordinate,
    MapSlice,
    nearest_index,
    resolve_axis_name,
    select_signs,
    select_slice,
)
from rpmap.robot.loader import load_robot_text
from rpmap.signs import parse_sign

if TYPE_CHECKING:
    from matplotlib.artist import Artist

#: Colours of areas 1, 2, …  (cycled): tab10 without grey and red (red marks undecided poses).
AREA_COLOURS = ("C0", "C2", "C1", "C4", "C5", "C6", "C8", "C9")
#: Fill of unreachable poses.
UNREACHABLE_COLOUR = "0.82"
#: Size of one small-multiples panel, inches.
PANEL_INCHES = 2.55
#: Space between panels, as a share of the figure (constrained layout's hspace/wspace).
PANEL_SPACING = 0.07
#: Width of one legend entry, inches (how many fit in a row).
LEGEND_ENTRY_INCHES = 1.45
#: Default number of slice values in :func:`plot_slices`.
DEFAULT_SLICE_COUNT = 6
#: At most this many voxels along each axis of a volume (the grid is sampled with a stride).
MAX_VOXELS_PER_AXIS = 24
#: Voxel edges: faint, so that the grid steps show without dominating the picture.
VOXEL_EDGE_COLOUR = (0.0, 0.0, 0.0, 0.08)
#: Zoom of a 3-D panel's box (< 1 leaves room for the axis labels).
VOLUME_ZOOM = 0.8
#: At most this many 3-D panels in :func:`plot_volume`.
MAX_VOLUME_PANELS = 12
#: Without --top, the coverage chart shows all sign vectors up to this many (else the good ones).
MAX_BARS = 64
#: Above this many bars the coverage chart has no per-bar labels.
MAX_LABELLED_BARS = 128
#: Height of one bar of the coverage chart, inches.
BAR_INCHES = 0.16
#: Characters of a 10-point title per inch of figure width (for wrapping long titles).
TITLE_CHARS_PER_INCH = 13
#: Margin around the drawn region, as a share of its size.
MARGIN_SHARE = 0.04


@dataclass(frozen=True)
class AreaPanel:
    """What one panel of an area figure shows.

    Attributes
    ----------
    sign_index, sign
        The sign vector (index and ``'+-+-'``).
    map_slice
        The plotted coordinates and the fixed ones.
    good
        Shape (n_h, n_v) bool: good poses drawn (horizontal axis first).
    labels
        Shape (n_h, n_v) int: area ids of those poses (0 outside any area).
    n_good
        Number of good poses drawn.
    n_tested
        Number of tested (reachable, non-singular) poses in the panel.
    """

    sign_index: int
    sign: str
    map_slice: MapSlice
    good: np.ndarray
    labels: np.ndarray
    n_good: int
    n_tested: int
    title: str


@dataclass(frozen=True)
class AreaFigure:
    """A small-multiples figure: ``figure.axes[i]`` draws ``panels[i]``.

    Attributes
    ----------
    drives_shown
        False when the plotted coordinates are not two positions (or the stored robot could not
        be read): no drive base circles.
    note
        Why the drives are not shown ("" when they are).
    """

    figure: Any
    panels: tuple[AreaPanel, ...]
    title: str
    drives_shown: bool
    note: str = ""


@dataclass(frozen=True)
class VolumePanel:
    """One 3-D panel: ``filled`` (n_0, n_1, n_2) bool voxels on the sampled grid."""

    sign_index: int
    sign: str
    filled: np.ndarray
    n_good: int  # good poses of the full-resolution 3-D slice
    title: str


@dataclass(frozen=True)
class VolumeFigure:
    """A figure of 3-D panels.

    Attributes
    ----------
    stride
        Per plotted axis: every ``stride``-th grid value is drawn (1 = full resolution).
    map_slice
        The three plotted coordinates and the fixed ones.
    """

    figure: Any
    panels: tuple[VolumePanel, ...]
    stride: tuple[int, int, int]
    map_slice: MapSlice
    title: str


@dataclass(frozen=True)
class CoverageFigure:
    """Bar charts, sign vectors best covered first.

    Attributes
    ----------
    sign_indices
        Shape (K,): the sign vectors drawn, in bar order.
    coverage
        Shape (K,): share of tested poses where each is good (bar heights / 100).
    n_areas
        Shape (K,): number of areas of each.
    """

    figure: Any
    sign_indices: np.ndarray
    coverage: np.ndarray
    n_areas: np.ndarray
    title: str


# ---------------------------------------------------------------------------------------------
# helpers


def robot_bases(mf) -> tuple[np.ndarray | None, str]:
    """Drive base positions of the robot stored in a map file.

    Returns
    -------
    bases, note
        ``bases`` shape (n, dim) in m, or None with a ``note`` saying why.
    """

    try:
        robot = load_robot_text(mf.robot_yaml, source=f"{mf.path} (robot_yaml)")
    except RpmapError as e:
        return None, f"drive positions not shown: the stored robot cannot be read ({e})"
    return np.asarray(robot.bases, dtype=float), ""


def _cell_edges(values: np.ndarray) -> np.ndarray:
    """Shape (num + 1,): boundaries of the cells centred on the grid values."""
    values = np.asarray(values, dtype=float)
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = (values[1:] + values[:-1]) / 2
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def _grid_layout(count: int) -> tuple[int, int]:
    """(rows, columns) of a small-multiples grid of ``count`` panels, wider than tall."""
    if count <= 4:
        return 1, count
    cols = math.ceil(math.sqrt(count))
    return math.ceil(count / cols), cols


def _area_rgba(good: np.ndarray, labels: np.ndarray, unreachable: np.ndarray) -> np.ndarray:
    """Shape (n_v, n_h, 4) image for pcolormesh from (n_h, n_v) arrays."""
    from matplotlib.colors import to_rgba

    rgba = np.zeros((*good.shape, 4))
    rgba[unreachable] = to_rgba(UNREACHABLE_COLOUR)
    palette = np.array([to_rgba(c) for c in AREA_COLOURS])
    ids = np.where(labels > 0, labels - 1, 0) % len(palette)
    rgba[good] = palette[ids[good]]
    return np.transpose(rgba, (1, 0, 2))


def _label(axes, k: int) -> str:
    name, _, unit = axes[k]
    return f"{name} [{unit}]"


def _limits(edges: np.ndarray, extra: np.ndarray | None) -> tuple[float, float]:
    lo, hi = float(edges[0]), float(edges[-1])
    if extra is not None and extra.size:
        lo, hi = min(lo, float(extra.min())), max(hi, float(extra.max()))
    pad = MARGIN_SHARE * (hi - lo) if hi > lo else 0.5
    return lo - pad, hi + pad


@dataclass(frozen=True)
class _PanelData:
    h_values: np.ndarray
    v_values: np.ndarray
    good: np.ndarray
    labels: np.ndarray
    unreachable: np.ndarray
    singular: np.ndarray
    undecided: np.ndarray

    @property
    def n_tested(self) -> int:
        return int(np.count_nonzero(~self.unreachable & ~self.singular))


def _panel_data(mf, map_slice: MapSlice, k: int) -> _PanelData:
    h, v = map_slice.free
    return _PanelData(
        h_values=np.asarray(mf.axes[h][1], dtype=float),
        v_values=np.asarray(mf.axes[v][1], dtype=float),
        good=map_slice.take(mf.good(k)),
        labels=map_slice.take(mf.labels(k)),
        unreachable=map_slice.take(~mf.reachable),
        singular=map_slice.take(mf.singular),
        undecided=map_slice.take(mf.undecided_at(k)),
    )


def _base_points(bases: np.ndarray | None, mf, map_slice: MapSlice) -> np.ndarray | None:
    """Shape (n, 2): drive bases projected on the plotted coordinates, or None."""
    if bases is None:
        return None
    columns = []
    for k in map_slice.free[:2]:
        name, _, unit = mf.axes[k]
        column = POSITION_COLUMNS.get(name)
        if column is None or unit != "m" or column >= bases.shape[1]:
            return None
        columns.append(column)
    return bases[:, columns]


def _draw_panel(ax, data: _PanelData, base_points: np.ndarray | None, equal: bool) -> None:
    from matplotlib.patches import Rectangle

    h_edges, v_edges = _cell_edges(data.h_values), _cell_edges(data.v_values)
    ax.pcolormesh(h_edges, v_edges, _area_rgba(data.good, data.labels, data.unreachable))
    H, V = np.meshgrid(data.h_values, data.v_values, indexing="ij")
    if data.singular.any():
        ax.plot(H[data.singular], V[data.singular], ".", color="k", ms=2.5, ls="none")
    if data.undecided.any():
        ax.plot(H[data.undecided], V[data.undecided], "x", color="red", ms=4, ls="none")
    ax.add_patch(
        Rectangle(
            (h_edges[0], v_edges[0]),
            h_edges[-1] - h_edges[0],
            v_edges[-1] - v_edges[0],
            fill=False,
            ls="--",
            lw=0.6,
            ec="0.45",
        )
    )
    if base_points is not None:
        ax.plot(*base_points.T, "o", ms=7, mfc="none", mec="k", mew=1.2, ls="none")
        for number, (bh, bv) in enumerate(base_points, start=1):
            ax.annotate(
                str(number), (bh, bv), xytext=(4, 4), textcoords="offset points", fontsize=6.5
            )
    ax.set_xlim(*_limits(h_edges, None if base_points is None else base_points[:, 0]))
    ax.set_ylim(*_limits(v_edges, None if base_points is None else base_points[:, 1]))
    if equal:
        ax.set_aspect("equal", adjustable="box")
    ax.tick_params(labelsize=7)


def _legend_handles(
    drives: bool, singular: bool, undecided: bool, several_areas: bool
) -> list[Artist]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Artist] = [
        Patch(fc=AREA_COLOURS[0], label="good" + (" (colour = area)" if several_areas else "")),
        Patch(fc="white", ec="0.5", lw=0.6, label="not good"),
        Patch(fc=UNREACHABLE_COLOUR, label="unreachable"),
    ]
    if singular:
        handles.append(Line2D([], [], ls="none", marker=".", color="k", ms=5, label="singular"))
    if undecided:
        handles.append(Line2D([], [], ls="none", marker="x", color="red", ms=5, label="undecided"))
    if drives:
        handles.append(
            Line2D(
                [],
                [],
                ls="none",
                marker="o",
                ms=7,
                mfc="none",
                mec="k",
                mew=1.2,
                label="drive base",
            )
        )
    handles.append(Line2D([], [], ls="--", lw=0.8, color="0.45", label="mapped grid"))
    return handles


def _small_multiples(
    mf,
    items: Sequence[tuple[int, MapSlice, str]],
    suptitle: str,
    show_drives: bool,
) -> AreaFigure:
    """One panel per (sign index, slice, title)."""
    first_slice = items[0][1]
    h, v = first_slice.free
    equal = mf.axes[h][2] == mf.axes[v][2] == "m"
    bases, note = robot_bases(mf) if show_drives else (None, "drive positions not asked for")
    base_points = _base_points(bases, mf, first_slice)
    if bases is not None and base_points is None:
        note = "drive positions not shown: the plotted coordinates are not two positions"
    rows, cols = _grid_layout(len(items))
    fig = new_figure(
        figsize=(cols * PANEL_INCHES + 0.4, rows * PANEL_INCHES + 1.1), layout="constrained"
    )
    fig.get_layout_engine().set(hspace=PANEL_SPACING, wspace=PANEL_SPACING)
    grid = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)
    panels = []
    any_singular = any_undecided = several_areas = False
    for i, (k, map_slice, title) in enumerate(items):
        ax = grid.flat[i]
        data = _panel_data(mf, map_slice, k)
        _draw_panel(ax, data, base_points, equal)
        ax.set_title(title, fontsize=8.5)
        any_singular |= bool(data.singular.any())
        any_undecided |= bool(data.undecided.any())
        several_areas |= int(mf.n_areas[k]) > 1
        panels.append(
            AreaPanel(
                sign_index=int(k),
                sign=mf.sign_strings[k],
                map_slice=map_slice,
                good=data.good,
                labels=data.labels,
                n_good=int(np.count_nonzero(data.good)),
                n_tested=data.n_tested,
                title=title,
            )
        )
    for ax in grid.flat[len(items) :]:
        fig.delaxes(ax)
    for i, ax in enumerate(grid.flat[: len(items)]):
        row, col = divmod(i, cols)
        # the bottom panel of each column (the last row may be incomplete) carries the x label
        if row == rows - 1 or (row + 1) * cols + col >= len(items):
            ax.set_xlabel(_label(mf.axes, h), fontsize=8)
            ax.xaxis.set_tick_params(labelbottom=True)
        if col == 0:
            ax.set_ylabel(_label(mf.axes, v), fontsize=8)
    fig.suptitle(_wrap_title(suptitle, fig.get_figwidth()), fontsize=10)
    handles = _legend_handles(base_points is not None, any_singular, any_undecided, several_areas)
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=min(len(handles), max(2, int(fig.get_figwidth() / LEGEND_ENTRY_INCHES))),
        fontsize=7.5,
        frameon=False,
    )
    return AreaFigure(
        figure=fig,
        panels=tuple(panels),
        title=suptitle,
        drives_shown=base_points is not None,
        note=note,
    )


def _wrap_title(text: str, width_inches: float) -> str:
    """Wrap each line of ``text`` to fit a figure ``width_inches`` wide at 10 pt."""
    width = max(30, int(width_inches * TITLE_CHARS_PER_INCH))
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


def _area_count(n: int) -> str:
    return f"{n} area" if n == 1 else f"{n} areas"


def _map_title(mf) -> str:
    """The robot's name, and its fixed drive signs when it has any ('*' free)."""
    return str(mf.attrs.get("robot_name", mf.path.stem)) + fixed_signs_note(mf.attrs)


# ---------------------------------------------------------------------------------------------
# the figures


def plot_areas(
    mf,
    signs: Sequence[str] = (),
    top: int | None = None,
    axes: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    show_drives: bool = True,
    limit: int = MAX_PANELS,
) -> AreaFigure:
    """Small multiples: the areas of each sign vector over two coordinates (Fig. 5.10, 5.11, 5.13).

    Parameters
    ----------
    mf
        A map read by :func:`rpmap.io.areas.read_map`.
    signs
        Sign vectors to draw (``'+-+-'``), or empty for every one with a good pose in the slice,
        best covered first.
    top
        Or the ``top`` best covered sign vectors with a good pose in the slice.
    axes
        The two plotted coordinates (horizontal first), or None for the first two not fixed.
    fixed
        Values (file units: m, deg) of other coordinates; the nearest grid value is used, and
        coordinates not given are fixed at the grid value nearest their middle.
    show_drives
        Draw the drive base positions (when both plotted coordinates are positions).
    limit
        Most panels allowed.

    Returns
    -------
    AreaFigure
        ``panels[i].good`` (n_h, n_v) is what ``figure.axes[i]`` fills.

    Raises
    ------
    PoseError
        Malformed choices, a value off the grid, too many panels, or nothing to draw.
    """
    map_slice = select_slice(mf.axes, mf.wraps, axes, fixed, n_free=2)
    if signs:
        chosen = select_signs(
            mf.sign_strings, mf.n, mf.rank, mf.good_count > 0, signs=signs, top=top, limit=limit
        )
    else:
        # only the sign vectors with a good pose in the drawn slice
        in_slice = np.zeros(mf.n_signs, dtype=bool)
        for good_sign in np.flatnonzero(mf.good_count > 0):
            in_slice[good_sign] = bool(map_slice.take(mf.good(int(good_sign))).any())
        chosen = select_signs(mf.sign_strings, mf.n, mf.rank, in_slice, top=top, limit=limit)
        if not chosen:
            where = f" at {map_slice.describe()}" if map_slice.fixed else ""
            raise PoseError(f"{mf.path}: no sign vector has a good pose{where}; nothing to draw")
    items = []
    for k in chosen:
        if mf.good_count[k] == 0:
            title = f"{mf.sign_strings[k]}: never good"
        else:
            title = (
                f"{mf.sign_strings[k]}: {100 * mf.coverage[k]:.1f} %, "
                f"{_area_count(int(mf.n_areas[k]))}"
            )
        items.append((k, map_slice, title))
    suptitle = (
        f"{_map_title(mf)}: anti-backlash areas of each sign vector "
        "(panel titles: share of the map's tested poses, number of areas)"
    )
    if map_slice.fixed:
        suptitle += f"\nslice {map_slice.describe()}"
    return _small_multiples(mf, items, suptitle, show_drives)


def slice_indices(values: np.ndarray, wraps: bool, count: int) -> list[int]:
    """``count`` grid indices spread evenly over an axis (all of them if it has fewer values).

    On a wrapping axis the spacing goes round the full turn (the last index is not next to the
    first); otherwise the first and the last value are included.
    """
    num = int(np.asarray(values).size)
    if count < 1:
        raise PoseError(f"--count {count}: must be at least 1")
    if count >= num:
        return list(range(num))
    if wraps:
        picks = np.round(np.arange(count) * num / count)
    else:
        picks = np.round(np.linspace(0, num - 1, count))
    return sorted({int(i) for i in picks})


def plot_slices(
    mf,
    sign: str,
    over: str,
    at: Sequence[float] = (),
    count: int = DEFAULT_SLICE_COUNT,
    axes: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    show_drives: bool = True,
    limit: int = MAX_PANELS,
) -> AreaFigure:
    """One sign vector's areas at several values of a third coordinate (Fig. 5.12, 5.15).

    Parameters
    ----------
    sign
        The sign vector, e.g. ``'+-+-'``.
    over
        The coordinate that changes from panel to panel (e.g. ``psi``).
    at
        Its values (file units), nearest grid value each; or empty for ``count`` grid values
        spread evenly over its axis.
    axes, fixed, show_drives, limit
        As in :func:`plot_areas`; ``over`` must be neither plotted nor fixed.

    Returns
    -------
    AreaFigure
        One panel per value; ``panels[i].map_slice`` holds the value of ``over``.
    """

    k = parse_sign(sign, mf.n)
    over_axis = resolve_axis_name(mf.axes, over, "--over")
    over_name, over_values, over_unit = mf.axes[over_axis]
    fixed = dict(fixed or {})
    for name in fixed:
        if resolve_axis_name(mf.axes, name, f"--slice {name}") == over_axis:
            raise PoseError(f"--slice {name}: it is the --over coordinate")
    base = select_slice(mf.axes, mf.wraps, axes, {**fixed, over_name: float(over_values[0])})
    if at:
        wraps = bool(mf.wraps[over_axis])
        what = f"--at ({over_name})"
        indices = []
        requested = {}
        for value in at:
            index = nearest_index(over_values, float(value), over_unit, wraps, what)
            if index not in indices:
                indices.append(index)
                requested[index] = float(value)
    else:
        indices = slice_indices(over_values, bool(mf.wraps[over_axis]), count)
        requested = {}
    if len(indices) > limit:
        raise PoseError(f"{len(indices)} slices, more than {limit} panels; use a smaller --count")
    items = []
    for index in indices:
        over_fixed = FixedCoordinate(
            axis=over_axis,
            name=over_name,
            index=index,
            value=float(over_values[index]),
            unit=over_unit,
            requested=requested.get(index, float(over_values[index])),
        )
        map_slice = MapSlice(
            free=base.free,
            fixed=tuple(over_fixed if f.axis == over_axis else f for f in base.fixed),
        )
        good = map_slice.take(mf.good(k))
        tested = map_slice.take(mf.reachable & ~mf.singular)
        n_tested = int(np.count_nonzero(tested))
        share = np.count_nonzero(good) / n_tested if n_tested else 0.0
        title = f"{over_fixed.describe()}: {100 * share:.1f} % of slice"
        items.append((k, map_slice, title))
    others = [f for f in base.fixed if f.axis != over_axis]
    s = mf.sign_strings[k]
    if mf.good_count[k]:
        summary = f"{100 * mf.coverage[k]:.1f} % of the map, {_area_count(int(mf.n_areas[k]))}"
    else:
        summary = "never good"
    suptitle = f"{_map_title(mf)}: area of {s} ({summary}) at several {over_name}"
    if others:
        suptitle += "\nslice " + ", ".join(f.describe() for f in others)
    return _small_multiples(mf, items, suptitle, show_drives)


def _ordinal(number: int) -> str:
    """``2nd``, ``3rd``, ``4th``, ``11th``, ``21st``."""
    if 10 <= number % 100 <= 20:
        return f"{number}th"
    return f"{number}{ {1: 'st', 2: 'nd', 3: 'rd'}.get(number % 10, 'th') }"


def _sample_indices(num: int, max_count: int) -> tuple[np.ndarray, int]:
    stride = max(1, math.ceil(num / max_count))
    return np.arange(0, num, stride), stride


def plot_volume(
    mf,
    signs: Sequence[str] = (),
    top: int | None = None,
    axes: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    max_per_axis: int = MAX_VOXELS_PER_AXIS,
    limit: int = MAX_VOLUME_PANELS,
) -> VolumeFigure:
    """Areas over three coordinates as voxels, one 3-D panel per sign vector (Fig. 5.14).

    Parameters
    ----------
    signs, top
        As in :func:`plot_areas` (the default is every sign vector with a good pose in the
        3-D slice, best covered first).
    axes
        The three plotted coordinates (e.g. ``x, y, psi``), or None for the first three not fixed.
    fixed
        Values of the remaining coordinates (file units), as in :func:`plot_areas`.
    max_per_axis
        The grid is sampled with a stride so that no axis has more than this many voxels.

    Returns
    -------
    VolumeFigure
        ``panels[i].filled`` is the voxel array drawn in ``figure.axes[i]``.
    """
    from matplotlib.colors import to_rgba

    if max_per_axis < 1:
        raise PoseError(f"--max-voxels {max_per_axis}: must be at least 1")
    map_slice = select_slice(mf.axes, mf.wraps, axes, fixed, n_free=3)
    if signs:
        chosen = select_signs(
            mf.sign_strings, mf.n, mf.rank, mf.good_count > 0, signs=signs, top=top, limit=limit
        )
    else:
        in_slice = np.zeros(mf.n_signs, dtype=bool)
        for good_sign in np.flatnonzero(mf.good_count > 0):
            in_slice[good_sign] = bool(map_slice.take(mf.good(int(good_sign))).any())
        chosen = select_signs(mf.sign_strings, mf.n, mf.rank, in_slice, top=top, limit=limit)
        if not chosen:
            raise PoseError(f"{mf.path}: no sign vector has a good pose here; nothing to draw")
    free = map_slice.free
    values = [np.asarray(mf.axes[a][1], dtype=float) for a in free]
    picks, strides = [], []
    for v in values:
        p, s = _sample_indices(v.size, max_per_axis)
        picks.append(p)
        strides.append(s)
    sampled_values = [v[p] for v, p in zip(values, picks, strict=True)]
    edges = [_cell_edges(v) for v in sampled_values]
    corners = np.meshgrid(*edges, indexing="ij")
    cols = math.ceil(math.sqrt(len(chosen)))
    rows = math.ceil(len(chosen) / cols)
    fig = new_figure(figsize=(cols * 3.8 + 0.3, rows * 3.6 + 0.8), layout="constrained")
    palette = np.array([to_rgba(c) for c in AREA_COLOURS])
    panels = []
    for i, k in enumerate(chosen):
        good = map_slice.take(mf.good(k))
        labels = map_slice.take(mf.labels(k))
        mesh = np.ix_(*picks)
        filled = good[mesh]
        colours = palette[(np.where(labels[mesh] > 0, labels[mesh] - 1, 0)) % len(palette)]
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        ax.set_box_aspect(None, zoom=VOLUME_ZOOM)  # room for the axis labels
        if filled.any():
            ax.voxels(
                *corners, filled, facecolors=colours, edgecolors=VOXEL_EDGE_COLOUR, linewidth=0.2
            )
        for setter, e in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), edges, strict=True):
            setter(float(e[0]), float(e[-1]))
        ax.set_xlabel(_label(mf.axes, free[0]), fontsize=7.5, labelpad=-2)
        ax.set_ylabel(_label(mf.axes, free[1]), fontsize=7.5, labelpad=-2)
        ax.set_zlabel(_label(mf.axes, free[2]), fontsize=7.5, labelpad=-2)
        ax.tick_params(labelsize=6, pad=0)
        if mf.good_count[k]:
            title = (
                f"{mf.sign_strings[k]}: {100 * mf.coverage[k]:.1f} %, "
                f"{_area_count(int(mf.n_areas[k]))}"
            )
        else:
            title = f"{mf.sign_strings[k]}: never good"
        ax.set_title(title, fontsize=8.5)
        panels.append(
            VolumePanel(
                sign_index=int(k),
                sign=mf.sign_strings[k],
                filled=filled,
                n_good=int(np.count_nonzero(good)),
                title=title,
            )
        )
    suptitle = (
        f"{_map_title(mf)}: anti-backlash areas over ({', '.join(mf.axes[a][0] for a in free)})"
    )
    sampled = [
        f"every {_ordinal(stride)} {mf.axes[a][0]}"
        for a, stride in zip(free, strides, strict=True)
        if stride > 1
    ]
    details = ["voxels: good poses, colour = area"]
    if map_slice.fixed:
        details.append("slice " + map_slice.describe())
    if sampled:
        details.append("drawn at " + ", ".join(sampled) + " grid value")
    suptitle += "\n" + "; ".join(details)
    fig.suptitle(_wrap_title(suptitle, fig.get_figwidth()), fontsize=10)
    return VolumeFigure(
        figure=fig,
        panels=tuple(panels),
        stride=(strides[0], strides[1], strides[2]),
        map_slice=map_slice,
        title=suptitle,
    )


def plot_coverage(mf, top: int | None = None) -> CoverageFigure:
    """Horizontal bar charts of each sign vector's coverage and number of areas, best first.

    Parameters
    ----------
    top
        Draw the ``top`` best covered sign vectors. Default: all 2**n when there are at most
        :data:`MAX_BARS`, otherwise those with a good pose (at most :data:`MAX_BARS`).

    Returns
    -------
    CoverageFigure
        ``figure.axes[0]`` coverage in % of the tested poses, ``figure.axes[1]`` areas; bar i
        (from the top) is ``sign_indices[i]``.
    """
    order = np.asarray(mf.rank, dtype=np.int64)
    with_good = int(np.count_nonzero(mf.good_count > 0))
    if top is not None:
        if top < 1:
            raise PoseError(f"--top {top}: must be at least 1")
        order = order[:top]
        which = f"top {order.size}" if order.size < mf.n_signs else "all"
        shown = f"{which} of {mf.n_signs}; {with_good} with a good pose"
    elif mf.n_signs <= MAX_BARS:
        shown = f"all {mf.n_signs}; {with_good} with a good pose"
    else:
        order = np.array([k for k in order if mf.good_count[k] > 0][:MAX_BARS], dtype=np.int64)
        if order.size == with_good:
            shown = f"the {with_good} of {mf.n_signs} with a good pose; the others are never good"
        else:
            shown = (
                f"the {order.size} best of {mf.n_signs}; {with_good} with a good pose, see --top"
            )
    coverage = np.asarray(mf.coverage, dtype=float)[order]
    n_areas = np.asarray(mf.n_areas, dtype=np.int64)[order]
    count = int(order.size)
    labelled = count <= MAX_LABELLED_BARS
    height = float(np.clip(BAR_INCHES * count + 1.4, 2.6, 40.0))
    fig = new_figure(figsize=(7.0, height), layout="constrained")
    ax_cov, ax_areas = fig.subplots(1, 2, sharey=True, width_ratios=(3, 1))
    positions = np.arange(count)
    ax_cov.barh(positions, 100 * coverage, color=AREA_COLOURS[0], height=0.75)
    ax_cov.set_xlabel("coverage [% of tested poses]", fontsize=8)
    ax_cov.set_xlim(0, 115)
    ax_areas.barh(positions, n_areas, color=AREA_COLOURS[2], height=0.75)
    ax_areas.set_xlabel("areas", fontsize=8)
    ax_areas.set_xlim(0, max(1, int(n_areas.max(initial=0))) * 1.3)
    ax_areas.xaxis.get_major_locator().set_params(integer=True)
    if labelled:
        ax_cov.set_yticks(positions)
        ax_cov.set_yticklabels([mf.sign_strings[k] for k in order], family="monospace")
        for y, value, areas in zip(positions, coverage, n_areas, strict=True):
            ax_cov.text(100 * value + 1, y, f"{100 * value:.1f} %", va="center", fontsize=6.5)
            ax_areas.text(areas, y, f" {areas}", va="center", fontsize=6.5)
    else:
        ax_cov.set_ylabel("rank (1 = best covered)", fontsize=8)
        step = max(1, count // 16)
        ax_cov.set_yticks(positions[::step])
        ax_cov.set_yticklabels([str(p + 1) for p in positions[::step]])
    ax_cov.set_ylim(count - 0.4, -0.6)  # best covered at the top
    for ax in (ax_cov, ax_areas):
        ax.tick_params(labelsize=7)
        ax.grid(True, axis="x", alpha=0.3)
    title = f"{_map_title(mf)}: coverage of each sign vector ({shown}; {mf.n_tested} tested poses)"
    fig.suptitle(_wrap_title(title, fig.get_figwidth()), fontsize=10)
    return CoverageFigure(
        figure=fig,
        sign_indices=order,
        coverage=coverage,
        n_areas=n_areas,
        title=title,
    )


__all__ = [
    "MAX_PANELS",
    "AreaFigure",
    "AreaPanel",
    "CoverageFigure",
    "VolumeFigure",
    "VolumePanel",
    "plot_areas",
    "plot_coverage",
    "plot_slices",
    "plot_volume",
    "robot_bases",
    "slice_indices",
]
