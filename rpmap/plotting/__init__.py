"""Figures; the only matplotlib user. Import the submodules lazily (matplotlib is slow to load)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rpmap.errors import RpmapError
from rpmap.outputfile import atomic_output
from rpmap.signs import fixed_signs_text

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def fixed_signs_note(attrs: Mapping[str, Any]) -> str:
    """``" (fixed signs ++*)"`` when a result file's root attributes ``attrs`` name fixed drive
    signs (``fixed_signs`` (n,) int8 with a nonzero entry; '*' marks a free drive), else ``""``:
    what every figure's title adds to the robot's name."""
    fixed = attrs.get("fixed_signs")
    if fixed is None or not np.any(fixed):
        return ""
    return f" (fixed signs {fixed_signs_text(fixed)})"


def new_figure(*args, **kwargs):
    """A matplotlib Figure on the non-interactive Agg canvas (no pyplot state, no display)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(*args, **kwargs)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Save by extension (.png, .svg, .pdf); any other extension is an error.

    Written through :func:`rpmap.outputfile.atomic_output`: a figure that cannot be written is
    one line naming the path and the cause, and a previous file stays intact until the new one
    is complete."""
    path = Path(path)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise RpmapError(f"{path}: the figure file must end in {', '.join(FIGURE_SUFFIXES)}")
    with atomic_output(path, "wb") as fh:
        fig.savefig(fh, format=path.suffix.lower().lstrip("."), dpi=dpi, bbox_inches="tight")
    return path
