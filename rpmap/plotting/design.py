"""Figures of ``rpmap design`` results: convergence, the Pareto front (or the first objective
against the constraint shares), the parameters of the best designs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpmap.plotting import fixed_signs_note, new_figure, save_figure

#: Designs drawn in the parameter panel.
N_BEST = 8


def plot_design(df, path: str | Path) -> Path:
    """Three panels of a :class:`rpmap.io.design.DesignFile`.

    - convergence: per generation the best and the median first objective of the feasible
      coarse-grid designs;
    - the Pareto front of the first two objectives (feasible designs grey, front red), or with
      one objective, that objective against the nonsingular share;
    - the parameters (scaled to the search box) of the best ``N_BEST`` feasible designs, the
      best confirmed one thick.
    """
    coarse = df.level == 0
    first = df.objectives[:, 0]
    fig = new_figure(figsize=(13, 3.8))
    axes = fig.subplots(1, 3)
    ax = axes[0]
    generations = np.unique(df.generation[coarse])
    best, median = [], []
    for g in generations:
        values = first[coarse & (df.generation == g) & df.feasible]
        best.append(values.max() if values.size else -np.inf)
        median.append(np.median(values) if values.size else np.nan)
    ax.plot(generations, np.maximum.accumulate(best), "k-", label="best so far")
    ax.plot(generations, median, "C0.", label="generation median")
    ax.axhline(first[df.best], color="C3", lw=0.8, ls="--", label="confirmed (full grid)")
    ax.set_xlabel("generation")
    ax.set_ylabel(df.objective_names[0])
    ax.set_title("convergence (feasible designs, coarse grid)")
    ax.legend(fontsize=8)

    ax = axes[1]
    feasible = coarse & df.feasible
    if df.objectives.shape[1] >= 2:
        x, y = df.objectives[:, 0], df.objectives[:, 1]
        ax.set_xlabel(df.objective_names[0])
        ax.set_ylabel(df.objective_names[1])
        ax.set_title("Pareto front (coarse grid)")
    else:
        x, y = df.objectives[:, 0], df.constraints[:, 1]
        ax.set_xlabel(df.objective_names[0])
        ax.set_ylabel("nonsingular share")
        ax.set_title("designs (coarse grid)")
    ax.scatter(x[coarse & ~df.feasible], y[coarse & ~df.feasible], s=6, c="0.85", label="infeasible")
    ax.scatter(x[feasible], y[feasible], s=8, c="0.45", label="feasible")
    front = df.pareto & feasible
    order = np.argsort(x[front])
    ax.plot(x[front][order], y[front][order], "C3o-", ms=4, lw=1, label="Pareto front")
    ax.legend(fontsize=8)

    ax = axes[2]
    lo = np.asarray(df.attrs["lower"], dtype=float)
    span = np.asarray(df.attrs["upper"], dtype=float) - lo
    scaled = (df.parameters - lo) / span
    rows = np.flatnonzero(feasible)
    rows = rows[np.argsort(-first[rows], kind="stable")][:N_BEST]
    V = df.parameters.shape[1]
    for r in rows:
        ax.plot(range(V), scaled[r], color="0.6", lw=1)
    ax.plot(range(V), scaled[df.best], color="C3", lw=2.5, label="best (confirmed)")
    ax.set_xticks(range(V), [f"{n}\n{v:.3g}" for n, v in zip(df.names, df.parameters[df.best])])
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("parameter in its box (0 = lower, 1 = upper)")
    ax.set_title(f"the best {len(rows)} feasible designs")
    ax.legend(fontsize=8)
    fig.suptitle(
        f"{df.attrs.get('robot_name', '')}{fixed_signs_note(df.attrs)}: "
        f"{df.attrs.get('method', '')}, seed {df.attrs.get('seed', '')}, "
        f"{df.parameters.shape[0]} designs"
    )
    return save_figure(fig, path)
