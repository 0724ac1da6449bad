"""Figures; the only matplotlib user. Import the submodules lazily (matplotlib is slow to load)."""

from __future__ import annotations

from pathlib import Path

from rpmap.errors import RpmapError

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def new_figure(*args, **kwargs):
    """A matplotlib Figure on the non-interactive Agg canvas (no pyplot state, no display)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(*args, **kwargs)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Save by extension (.png, .svg, .pdf); any other extension is an error."""
    path = Path(path)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise RpmapError(f"{path}: the figure file must end in {', '.join(FIGURE_SUFFIXES)}")
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path
