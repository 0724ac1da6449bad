"""Figures of stiffness result files (``rpmap stiffness control -o``): thesis Figs. 5.1 and 5.4.

- :func:`plot_stiffness_map`: for a result over a 2-D grid, maps of k_a11 and k_p11 and of their
  ratio, log-scaled where they differ by orders of magnitude (Fig. 5.4: active against passive).
- :func:`plot_directional_surface`: for a result on a circle (``--circle``) with sampled directions
  (``--directions`` or ``--sweep``), K_S over position angle on the circle × direction angle, with
  the maximised K_S along the task's direction drawn as thick vertical lines (Fig. 5.1).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpmap.errors import ResultFileError
from rpmap.io.stiffness import StiffnessFile
from rpmap.plotting import fixed_signs_note, new_figure, save_figure

#: Active and passive stiffness differ by orders of magnitude when their ratio exceeds this:
#: the map then uses logarithmic colour scales.
LOG_SCALE_RATIO = 100.0


def plot_stiffness_map(sf: StiffnessFile, out: str | Path, entry: tuple[int, int] = (0, 0)) -> Path:
    """Maps of the active and passive stiffness entry ``entry`` (default k_11) over the grid
    (thesis Fig. 5.4), and of their ratio in orders of magnitude.

    Colour scales are logarithmic where the values span more than :data:`LOG_SCALE_RATIO`
    (symmetric-logarithmic for the active stiffness, which can be negative).
    Raises ResultFileError unless the file holds a 2-D grid.
    """
    from matplotlib import colormaps
    from matplotlib.colors import LogNorm, Normalize, SymLogNorm

    shape = sf.shape
    axes = sf.attrs.get("axes")
    if shape is None or len(shape) != 2 or axes is None:
        raise ResultFileError(
            f"{sf.path}: a map needs a result over a 2-D grid, this one has shape {shape}"
        )
    i, j = entry
    names = [str(a) for a in axes]
    gx = np.asarray(sf.data[f"grid/{names[0]}"])
    gy = np.asarray(sf.data[f"grid/{names[1]}"])
    ka = np.asarray(sf.data["result/K_Xa"][:, i, j]).reshape(shape)
    kp = np.asarray(sf.data["result/K_Xp"][:, i, j]).reshape(shape)
    label = f"k{i + 1}{j + 1}"
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log10(np.abs(kp) / np.abs(ka))
    fig = new_figure(figsize=(14, 4.4), layout="constrained")
    panels = [
        (ka, f"active {label} (K_Xa)", "N/m", "coolwarm"),
        (kp, f"passive {label} (K_Xp)", "N/m", "viridis"),
        (ratio, f"log10 |passive / active| {label}", "", "magma"),
    ]
    for pos, (values, title, unit, cmap) in enumerate(panels):
        ax = fig.add_subplot(1, 3, pos + 1)
        finite = values[np.isfinite(values)]
        norm = Normalize()
        if finite.size and pos < 2:
            big = np.abs(finite).max()
            small = np.abs(finite[finite != 0]).min() if np.any(finite != 0) else big
            if big > LOG_SCALE_RATIO * small:
                if pos == 0:
                    norm = SymLogNorm(linthresh=max(small, big / 1e4), vmin=-big, vmax=big)
                else:
                    norm = LogNorm(vmin=max(small, big / 1e6), vmax=big)
            elif pos == 0:
                norm = Normalize(vmin=-big, vmax=big)
        mesh = ax.pcolormesh(
            gx,
            gy,
            np.ma.masked_invalid(values).T,
            norm=norm,
            shading="nearest",
            cmap=colormaps[cmap].with_extremes(bad="0.8"),
        )
        fig.colorbar(mesh, ax=ax, label=unit or None, shrink=0.85)
        stats = f"mean {np.mean(finite):.4g} {unit}".rstrip() if finite.size else "no data"
        ax.set_title(f"{title}: {stats}", fontsize=9)
        ax.set_xlabel(f"{names[0]} [m]")
        ax.set_ylabel(f"{names[1]} [m]")
        ax.set_aspect("equal")
    fig.suptitle(
        f"{sf.attrs.get('robot_name', '')}{fixed_signs_note(sf.attrs)}: task {sf.attrs.get('task')} "
        f"(conditions on {sf.attrs.get('condition_on')} stiffness); grey: no solution",
        fontsize=10,
    )
    return save_figure(fig, out)


def plot_directional_surface(sf: StiffnessFile, out: str | Path) -> Path:
    """K_S over position on the circle × direction (thesis Fig. 5.1).

    Uses /directional/K_S (K_S of each solution along every direction) or, when the file holds a
    sweep, /directional/sweep (K_S maximised along each direction). Raises ResultFileError for a
    file without a circle or without sampled planar directions.
    """
    circle = sf.attrs.get("circle")
    if circle is None:
        raise ResultFileError(f"{sf.path}: not a result on a circle (run with --circle)")
    if "directional/directions" not in sf.data:
        raise ResultFileError(
            f"{sf.path}: no sampled directions (run with --directions or --sweep)"
        )
    dirs = sf.data["directional/directions"]
    if dirs.shape[1] != 2:
        raise ResultFileError(f"{sf.path}: directions must be planar, got m = {dirs.shape[1]}")
    surface_key = "directional/K_S" if "directional/K_S" in sf.data else "directional/sweep"
    KS = sf.data[surface_key]
    cx, cy = float(circle[0]), float(circle[1])
    poses = sf.data["poses/values"]
    pos_deg = np.degrees(np.arctan2(poses[:, 1] - cy, poses[:, 0] - cx)) % 360.0
    dir_deg = np.degrees(np.arctan2(dirs[:, 1], dirs[:, 0])) % 360.0
    op, od = np.argsort(pos_deg), np.argsort(dir_deg)
    A, D = np.meshgrid(pos_deg[op], dir_deg[od], indexing="ij")
    fig = new_figure(figsize=(8, 6))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    ax.plot_surface(A, D, np.ma.masked_invalid(KS[op][:, od]), cmap="viridis", alpha=0.8)
    if "result/direction" in sf.data and sf.attrs.get("task") == "max-directional":
        d = sf.data["result/direction"]
        task_deg = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360.0
        obj = sf.data["result/objective"]
        for a, t, k in zip(pos_deg, task_deg, obj, strict=True):
            if np.isfinite(k):
                ax.plot([a, a], [t, t], [0.0, k], color="black", linewidth=2.5)
    ax.set_xlabel("position on the circle [deg]")
    ax.set_ylabel("direction [deg]")
    ax.set_zlabel("K_S [N/m]")
    what = "K_S of the solution" if surface_key == "directional/K_S" else "maximised K_S"
    ax.set_title(
        f"{sf.attrs.get('robot_name', '')}{fixed_signs_note(sf.attrs)}: {what}; thick lines: maximised along the task's "
        "direction",
        fontsize=9,
    )
    return save_figure(fig, out)
