"""``rpmap plot design``: an ``rpmap design`` result file."""

from __future__ import annotations

import click

from rpmap.cli.plot import figure_option, result_argument


@click.command()
@result_argument
@figure_option
def design(result_file: str, output: str) -> None:
    """Convergence, Pareto front (or objective against the nonsingular share) and the parameters
    of the best designs."""
    from rpmap.io.design import read_design_file
    from rpmap.outputfile import check_outputs
    from rpmap.plotting.design import plot_design

    check_outputs({"RESULT.h5": result_file}, {"-o": output})
    path = plot_design(read_design_file(result_file), output)
    click.echo(f"written: {path}")
