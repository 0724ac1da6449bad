"""``rpmap plot …``: figures made from result files alone, no recomputation."""

from __future__ import annotations

import click

from rpmap.cli import LazyGroup

#: The result file every plot command draws from.
result_argument = click.argument(
    "result_file", metavar="RESULT.h5", type=click.Path(dir_okay=False)
)
#: The figure file, for plots whose result file suggests no name of its own.
figure_option = click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="Figure file (.png, .svg, .pdf).",
)

# (module, attribute) of every plot sub-command.
PLOTS: list[tuple[str, str]] = [
    ("rpmap.cli.plot_areas", "areas"),
    ("rpmap.cli.plot_areas", "slices"),
    ("rpmap.cli.plot_areas", "volume"),
    ("rpmap.cli.plot_areas", "coverage"),
    ("rpmap.cli.plot_capacity", "capacity"),
    ("rpmap.cli.plot_stiffness", "stiffness"),
    ("rpmap.cli.plot_trajectory", "trajectory"),
    ("rpmap.cli.plot_simulation", "simulation"),
    ("rpmap.cli.plot_design", "design"),
]


@click.group(cls=LazyGroup, commands_spec=PLOTS)
def plot() -> None:
    """Draw figures (PNG, SVG or PDF by the -o extension) from rpmap's HDF5 files."""
