"""Figures of ``rpmap trajectory`` results: drive forces along the cycle (thesis Figs. 5.5, 5.7,
5.8), with the reserve ±T_min and, when present, the randomly perturbed solutions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpmap.plotting import new_figure, save_figure


def plot_drive_forces(tf, path: str | Path, perturbed: bool = True) -> Path:
    """One panel per drive: T_a over t (or point index), ±T_min dashed; perturbed runs in grey.

    Parameters
    ----------
    tf
        A :class:`rpmap.storage_trajectory.TrajectoryFile`.
    path
        Figure file (.png, .svg, .pdf).
    perturbed
        Also draw the perturbed solutions (Fig. 5.8) when the file has them.
    """
    T = tf.arrays["T_a"]
    t = tf.arrays["t"]
    P, n = T.shape
    quasi = bool(tf.attrs.get("quasi_static", False))
    T_min = np.asarray(tf.attrs["T_min"], dtype=float)
    units = [u.strip() for u in tf.units["T_a"].split(",")]
    fig = new_figure(figsize=(7, 1.8 * n + 0.8))
    axes = [fig.add_subplot(n, 1, k + 1) for k in range(n)]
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
    title = f"{tf.attrs.get('robot_name', '')}: drive forces, s = {sign or '(switching)'}"
    axes[0].set_title(title)
    # background shading where the sign vector changes
    idx = tf.arrays["sign_index"]
    changes = np.flatnonzero(np.diff(idx)) + 1
    for c in changes:
        for ax in axes:
            ax.axvline(t[c], color="r", lw=0.8, alpha=0.6)
    return save_figure(fig, path)
