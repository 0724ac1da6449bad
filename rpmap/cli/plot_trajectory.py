"""``rpmap plot trajectory``: drive forces of an ``rpmap trajectory`` result file."""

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
@click.option("--no-perturbed", is_flag=True, help="Leave out the perturbed solutions.")
def trajectory(result_file: str, output: str, no_perturbed: bool) -> None:
    """Drive forces along the cycle, one panel per drive (thesis Figs. 5.5, 5.7, 5.8)."""
    from rpmap.plotting.trajectory import plot_drive_forces
    from rpmap.storage_trajectory import read_trajectory_file

    path = plot_drive_forces(read_trajectory_file(result_file), output, perturbed=not no_perturbed)
    click.echo(f"written: {path}")
