"""``rpmap plot design``: an ``rpmap design`` result file."""

from __future__ import annotations

import click


@click.command()
@click.argument("result_file", metavar="RESULT.h5", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="Figure file (.png, .svg, .pdf).",
)
def design(result_file: str, output: str) -> None:
    """Convergence, Pareto front (or objective against the nonsingular share) and the parameters
    of the best designs."""
    from rpmap.io.design import read_design_file
    from rpmap.outputfile import check_outputs
    from rpmap.plotting.design import plot_design

    check_outputs({"RESULT.h5": result_file}, {"-o": output})
    path = plot_design(read_design_file(result_file), output)
    click.echo(f"written: {path}")
