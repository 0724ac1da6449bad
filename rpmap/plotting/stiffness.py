"""Figures of stiffness result files (``rpmap stiffness control -o``): thesis Figs. 5.1 and 5.4.

- :func:`plot_stiffness_map`: for a result over a 2-D grid, the surfaces of k_a11 and k_p11 over
  the grid side by side (Fig. 5.4: active against passive stiffness).
- :func:`plot_directional_surface`: for a result on a circle (``--circle``) with sampled directions
  (``--directions`` or ``--sweep``), K_S over position angle on the circle × direction angle, with
  the maximised K_S along the task's direction drawn as thick vertical lines (Fig. 5.1).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpmap.errors import ResultFileError
from rpmap.plotting import new_figure, save_figure
from rpmap.storage_stiffness import StiffnessFile


def plot_stiffness_map(sf: StiffnessFile, out: str | Path, entry: tuple[int, int] = (0, 0)) -> Path:
    """Surfaces of the active and passive stiffness entry ``entry`` (default k_11) over the grid.

    Raises ResultFileError unless the file holds a 2-D grid.
    """
    shape = sf.shape
    axes = sf.attrs.get("axes")
    if shape is None or len(shape) != 2:
        raise ResultFileError(
            f"{sf.path}: a map needs a result over a 2-D grid, this one has shape {shape}"
        )
    i, j = entry
    names = [str(a) for a in axes]
    gx = sf.data[f"grid/{names[0]}"]
    gy = sf.data[f"grid/{names[1]}"]
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    ka = sf.data["result/K_Xa"][:, i, j].reshape(shape)
    kp = sf.data["result/K_Xp"][:, i, j].reshape(shape)
    fig = new_figure(figsize=(11, 4.5))
    label = f"k{i + 1}{j + 1}"
    for pos, (values, title) in enumerate(
        [(ka, f"active {label} = K_Xa[{i},{j}]"), (kp, f"passive {label} = K_Xp[{i},{j}]")]
    ):
        ax = fig.add_subplot(1, 2, pos + 1, projection="3d")
        masked = np.ma.masked_invalid(values)
        ax.plot_surface(X, Y, masked, cmap="viridis", linewidth=0, antialiased=True)
        finite = values[np.isfinite(values)]
        mean = f", mean {np.mean(finite):.4g}" if finite.size else ""
        ax.set_title(f"{title}{mean} N/m", fontsize=9)
        ax.set_xlabel(f"{names[0]} [m]")
        ax.set_ylabel(f"{names[1]} [m]")
    fig.suptitle(
        f"{sf.attrs.get('robot_name', '')}: task {sf.attrs.get('task')} "
        f"(conditions on {sf.attrs.get('condition_on')} stiffness)",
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
        f"{sf.attrs.get('robot_name', '')}: {what}; thick lines: maximised along the task's "
        "direction",
        fontsize=9,
    )
    return save_figure(fig, out)
