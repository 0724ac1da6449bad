"""``rpmap plot …``: figures made from result files alone, no recomputation."""

from __future__ import annotations

import click

from rpmap.cli import LazyGroup

# (module, attribute) of every plot sub-command.
PLOTS: list[tuple[str, str]] = [
]


@click.group(cls=LazyGroup, commands_spec=PLOTS)
def plot() -> None:
    """Draw figures (PNG, SVG or PDF by the -o extension) from rpmap's HDF5 files."""
