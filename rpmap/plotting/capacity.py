"""Capacity maps: the margin of a sign vector (or the best margin) over a 1-D or 2-D grid slice.

Slices are chosen with :func:`slice_grid` (plain NumPy); :func:`draw_capacity_map` draws one with
a diverging colour scale centred on 0 and the zero contour (where the required loads stop being
producible: at no load, the boundary of the anti-backlash area). NaN (not evaluated: unreachable
or singular poses) is left blank, -inf (rank-deficient J⁺) is grey.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from rpmap.errors import PoseError
from rpmap.plotting import new_figure

Axis = tuple[str, np.ndarray, str]  # (name, values in file units, unit)

#: At most this many best sign vectors get their own colour in the best-sign panel (rest: grey).
MAX_SIGN_COLOURS = 10


def slice_grid(
    axes: Sequence[Axis], at: Mapping[str, float] | None = None, max_free: int = 2
) -> tuple[tuple[int, ...], tuple[slice | int, ...], list[str]]:
    """Choose a 1-D/2-D slice of a grid.

    Parameters
    ----------
    axes
        The grid axes (name, values in file units (m, deg), unit).
    at
        Fixed coordinates ``{name: value}`` in file units (``psi`` or ``psi_deg``); the nearest
        grid value is used. Axes left free beyond ``max_free`` are fixed at their middle value.

    Returns
    -------
    free
        Indices of the free axes (1 or 2, grid order).
    index
        Index tuple into a (*shape) array: ``slice(None)`` for free axes, an int for fixed ones.
    notes
        ``"psi = 45 deg"`` for every fixed axis (for titles).

    Raises
    ------
    PoseError
        For an unknown axis name, or when no axis is left free.
    """
    at = dict(at or {})
    names = [name for name, _, _ in axes]
    fixed: dict[int, float | None] = {}
    for key, value in at.items():
        name = key[: -len("_deg")] if key.endswith("_deg") else key
        if name not in names:
            raise PoseError(f"--at {key}: unknown axis; the grid has {', '.join(names)}")
        fixed[names.index(name)] = float(value)
    free = [i for i in range(len(axes)) if i not in fixed]
    for i in free[max_free:]:
        fixed[i] = None
    free = free[:max_free]
    if not free:
        raise PoseError("every axis is fixed by --at; leave one or two free")
    index: list[slice | int] = []
    notes = []
    for i, (name, values, unit) in enumerate(axes):
        if i in free:
            index.append(slice(None))
            continue
        target = fixed[i]
        j = values.size // 2 if target is None else int(np.argmin(np.abs(values - target)))
        index.append(j)
        notes.append(f"{name} = {values[j]:g} {unit}")
    return tuple(free), tuple(index), notes


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around grid values (for pcolormesh)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _norm(values: np.ndarray):
    from matplotlib.colors import Normalize, TwoSlopeNorm

    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return Normalize(-1.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    if lo < 0 < hi:
        return TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=hi)
    bound = max(abs(lo), abs(hi), 1e-300)
    return Normalize(-bound, bound)  # keep 0 at the centre of the diverging scale


def draw_capacity_map(
    axes: Sequence[Axis],
    values: np.ndarray,
    title: str,
    unit: str,
    best_sign: np.ndarray | None = None,
    sign_strings: Sequence[str] = (),
):
    """A Figure of capacity margins over one or two grid axes.

    Parameters
    ----------
    axes
        The 1 or 2 free axes (name, values in file units, unit), in grid order.
    values
        Shape (len(axes[0]),) or (len(axes[0]), len(axes[1])): margins; NaN not evaluated,
        -inf rank-deficient.
    title, unit
        Figure title, unit of the margin (colour bar / y label).
    best_sign
        Same shape as ``values``, int (-1 none): adds a panel with the best sign vector per pose
        (the most frequent ``MAX_SIGN_COLOURS`` in colour, named by ``sign_strings``).
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != len(axes) or values.ndim not in (1, 2):
        raise PoseError(f"capacity map: {values.ndim}-D values for {len(axes)} axes")
    panels = 2 if best_sign is not None else 1
    fig = new_figure(figsize=(6.4 * panels, 5.2), layout="constrained")
    ax = fig.add_subplot(1, panels, 1)
    label = [f"{name} [{unit_}]" for name, _, unit_ in axes]
    if values.ndim == 1:
        x = axes[0][1]
        shown = np.where(np.isfinite(values), values, np.nan)
        ax.plot(x, shown, "-", color="C0")
        flat = np.isneginf(values)
        if flat.any():
            ax.plot(x[flat], np.zeros(flat.sum()), "x", color="0.5", label="rank-deficient J⁺")
            ax.legend()
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel(label[0])
        ax.set_ylabel(f"margin [{unit}]")
        ax.grid(True, alpha=0.3)
    else:
        xe, ye = _edges(axes[0][1]), _edges(axes[1][1])
        finite = np.where(np.isfinite(values), values, np.nan)
        mesh = ax.pcolormesh(xe, ye, finite.T, cmap="RdBu", norm=_norm(values), shading="flat")
        flat = np.isneginf(values)
        if flat.any():
            ax.pcolormesh(
                xe, ye, np.where(flat, 1.0, np.nan).T, cmap="Greys", vmin=0, vmax=2, shading="flat"
            )
        fig.colorbar(mesh, ax=ax, label=f"margin [{unit}]")
        if (
            np.nanmin(np.where(np.isfinite(values), values, np.nan), initial=np.inf)
            < 0
            < np.nanmax(np.where(np.isfinite(values), values, np.nan), initial=-np.inf)
        ):
            X, Y = np.meshgrid(axes[0][1], axes[1][1], indexing="ij")
            ax.contour(X, Y, finite, levels=[0.0], colors="k", linewidths=1.2)
        ax.set_xlabel(label[0])
        ax.set_ylabel(label[1])
        ax.set_aspect("equal" if axes[0][2] == axes[1][2] else "auto")
    ax.set_title(title)
    if best_sign is not None:
        _draw_best_sign(fig.add_subplot(1, 2, 2), axes, np.asarray(best_sign), sign_strings, label)
    return fig


def _draw_best_sign(ax, axes, best_sign, sign_strings, label) -> None:
    from matplotlib.patches import Patch

    valid = best_sign >= 0
    counts = np.bincount(best_sign[valid], minlength=max(1, len(sign_strings)))
    top = [int(k) for k in np.argsort(-counts, kind="stable")[:MAX_SIGN_COLOURS] if counts[k] > 0]
    code = np.full(best_sign.shape, np.nan)
    for c, k in enumerate(top):
        code[best_sign == k] = c
    code[valid & np.isnan(code)] = len(top)  # other sign vectors
    colours = [f"C{c}" for c in range(len(top))] + ["0.6"]
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap(colours)
    if best_sign.ndim == 1:
        x = axes[0][1]
        for c in range(len(top) + 1):
            sel = code == c
            ax.plot(x[sel], np.zeros(sel.sum()), "s", color=colours[c], ms=4)
        ax.set_yticks([])
        ax.set_xlabel(label[0])
    else:
        ax.pcolormesh(
            _edges(axes[0][1]),
            _edges(axes[1][1]),
            code.T,
            cmap=cmap,
            vmin=-0.5,
            vmax=len(top) + 0.5,
            shading="flat",
        )
        ax.set_xlabel(label[0])
        ax.set_ylabel(label[1])
        ax.set_aspect("equal" if axes[0][2] == axes[1][2] else "auto")
    names = [sign_strings[k] if k < len(sign_strings) else str(k) for k in top]
    handles = [Patch(color=colours[c], label=names[c]) for c in range(len(top))]
    if valid.any() and np.any(code == len(top)):
        handles.append(Patch(color=colours[-1], label="other"))
    if handles:
        ax.legend(
            handles=handles,
            title="best s",
            fontsize="small",
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
        )
    ax.set_title("best sign vector (largest margin)")
