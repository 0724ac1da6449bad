"""``rpmap plot simulation``: an ``rpmap simulate`` result file."""

from __future__ import annotations

import click

from rpmap.cli.plot import figure_option, result_argument


@click.command()
@result_argument
@figure_option
def simulation(result_file: str, output: str) -> None:
    """Tracking error, then per drive the torques commanded and transmitted, with the intervals
    without gear contact shaded."""
    from rpmap.io.simulation import read_simulation_file
    from rpmap.outputfile import check_outputs
    from rpmap.plotting.simulation import plot_simulation

    check_outputs({"RESULT.h5": result_file}, {"-o": output})
    path = plot_simulation(read_simulation_file(result_file), output)
    click.echo(f"written: {path}")
