"""Figures of ``rpmap trajectory`` results: drive forces along the cycle (thesis Figs. 5.5, 5.7,
5.8), with the reserve ±T_min and, when present, the randomly perturbed solutions; for a result
computed with ``--areas MAP.h5``, a second panel with the path over the area map."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rpmap.plotting import fixed_signs_note, new_figure, save_figure
from rpmap.signs import parse_sign

#: Colours of the map panel: the area used, other good poses of the sign vector, masked poses.
AREA_COLOUR = "#7fc97f"
OTHER_GOOD_COLOUR = "#d9f0d3"
MASKED_COLOUR = "0.75"
OUTSIDE_COLOUR = "red"


def plot_drive_forces(
    tf,
    path: str | Path,
    perturbed: bool = True,
    area_map=None,
    map_message: str = "",
) -> Path:
    """One panel per drive: T_a over t (or point index), ±T_min dashed; perturbed runs in grey.

    Parameters
    ----------
    tf
        A :class:`rpmap.io.trajectory.TrajectoryFile`.
    path
        Figure file (.png, .svg, .pdf).
    perturbed
        Also draw the perturbed solutions (Fig. 5.8) when the file has them.
    area_map
        The :class:`rpmap.io.areas.MapFile` the result used (``tf.attrs["areas_path"]``), or None.
        When the result used a map, a second panel shows the path over the area of the sign
        vector used (first two grid axes; the others at the grid value nearest the cycle's
        median); without ``area_map`` the path is drawn alone and ``map_message`` (e.g. "map
        file … is gone") goes into the panel's title.
    map_message
        Why the map is not drawn.
    """
    T = tf.arrays["T_a"]
    t = tf.arrays["t"]
    P, n = T.shape
    quasi = bool(tf.attrs.get("quasi_static", False))
    T_min = np.asarray(tf.attrs["T_min"], dtype=float)
    units = [u.strip() for u in tf.units["T_a"].split(",")]
    with_map = bool(tf.attrs.get("areas_path", "")) and bool(tf.areas)
    fig = new_figure(figsize=(13 if with_map else 7, max(1.8 * n + 0.8, 5.5 if with_map else 0)))
    cols = 2 if with_map else 1
    axes = [fig.add_subplot(n, cols, cols * k + 1) for k in range(n)]
    pert = tf.perturbation.get("T_a") if perturbed else None
    for k, ax in enumerate(axes):
        if pert is not None:
            for sample in pert:
                ax.plot(t, sample[:, k], color="0.7", lw=0.8)
        ax.plot(t, T[:, k], color=f"C{k % 10}", lw=1.6)
        for sgn in (1, -1):
            ax.axhline(sgn * T_min[k], color="k", ls="--", lw=0.7)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel(f"T{k + 1} [{units[k] if k < len(units) else ''}]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("point index" if quasi else "t [s]")
    sign = tf.attrs.get("sign", "")
    robot = f"{tf.attrs.get('robot_name', '')}{fixed_signs_note(tf.attrs)}"
    title = f"{robot}: drive forces, s = {sign or '(switching)'}"
    axes[0].set_title(title)
    # background shading where the sign vector changes
    idx = tf.arrays["sign_index"]
    changes = np.flatnonzero(np.diff(idx)) + 1
    for c in changes:
        for ax in axes:
            ax.axvline(t[c], color="r", lw=0.8, alpha=0.6)
    if with_map:
        _draw_map_panel(fig.add_subplot(1, 2, 2), tf, area_map, map_message)
    return save_figure(fig, path)


def _draw_map_panel(ax, tf, mf, message: str) -> None:
    """The cycle's path over the area of the sign vector used (or alone, with ``message``)."""
    X = np.asarray(tf.arrays["X"], dtype=float)
    names = list(json.loads(tf.attrs["coordinates"]))
    file_units = [u.strip() for u in tf.units["X"].split(",")]
    inside = np.asarray(tf.areas.get("inside", np.ones(X.shape[0], dtype=bool)), dtype=bool)
    sign = str(tf.attrs.get("areas_sign", ""))
    area_id = int(tf.attrs.get("areas_area_id", 0))
    h, v = (0, 1) if X.shape[1] >= 2 else (0, 0)
    title = f"path over the areas of s = {sign}"
    if mf is not None and X.shape[1] >= 2:

        k = parse_sign(sign, mf.n)
        index = np.asarray(tf.areas["grid_index"], dtype=np.int64)
        fixed: list[int | slice] = [slice(None)] * len(mf.shape)
        parts = []
        for i in range(len(mf.shape)):
            if i in (h, v):
                continue
            j = int(np.round(np.median(index[:, i])))
            fixed[i] = j
            name, values, unit = mf.axes[i]
            parts.append(f"{name} = {values[j]:g} {unit}")
        sl = tuple(fixed)
        labels = mf.labels(k)[sl]
        good = mf.good(k)[sl]
        masked = (~mf.reachable | mf.singular)[sl]
        from matplotlib.colors import to_rgba

        rgba = np.ones((*good.shape, 4))
        rgba[masked] = to_rgba(MASKED_COLOUR)
        rgba[good] = to_rgba(OTHER_GOOD_COLOUR)
        rgba[(labels == area_id) & (area_id > 0)] = to_rgba(AREA_COLOUR)
        edges_h = _cell_edges(mf.axes[h][1])
        edges_v = _cell_edges(mf.axes[v][1])
        ax.pcolormesh(edges_h, edges_v, np.transpose(rgba, (1, 0, 2)))
        title += f", area {area_id}" if area_id else ", no area"
        if parts:
            title += " (slice " + ", ".join(parts) + ")"
    else:
        title += "\n" + (message or "map not drawn")
    ax.plot(X[:, h], X[:, v], color="k", lw=1.2, label="cycle")
    ax.plot(X[0, h], X[0, v], "o", color="k", ms=4)
    if np.any(~inside):
        ax.plot(
            X[~inside, h],
            X[~inside, v],
            "x",
            color=OUTSIDE_COLOUR,
            ms=4,
            label=f"outside the area ({int((~inside).sum())})",
        )
    ax.legend(loc="best", fontsize="small")
    ax.set_xlabel(f"{names[h]} [{file_units[h]}]")
    ax.set_ylabel(f"{names[v]} [{file_units[v]}]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title, fontsize="medium")


def _cell_edges(values: np.ndarray) -> np.ndarray:
    """Shape (num + 1,): boundaries of the cells centred on the grid values."""
    values = np.asarray(values, dtype=float)
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = (values[1:] + values[:-1]) / 2
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])
