"""``rpmap plot trajectory``: drive forces of an ``rpmap trajectory`` result file."""

from __future__ import annotations

from pathlib import Path

import click

from rpmap.cli.plot import figure_option, result_argument


@click.command()
@result_argument
@figure_option
@click.option("--no-perturbed", is_flag=True, help="Leave out the perturbed solutions.")
def trajectory(result_file: str, output: str, no_perturbed: bool) -> None:
    """Drive forces along the cycle, one panel per drive (thesis Figs. 5.5, 5.7, 5.8).

    For a result of ``rpmap trajectory --areas MAP.h5``, a second panel shows the path over the
    area used, read from the map file named in the result (the path alone if it is gone).
    """

    from rpmap.errors import ResultFileError
    from rpmap.io.areas import read_map
    from rpmap.io.trajectory import read_trajectory_file
    from rpmap.outputfile import check_outputs
    from rpmap.plotting.trajectory import plot_drive_forces

    check_outputs({"RESULT.h5": result_file}, {"-o": output})
    tf = read_trajectory_file(result_file)
    area_map, message = None, ""
    map_path = str(tf.attrs.get("areas_path", ""))
    if map_path:
        check_outputs({"the map it names": map_path}, {"-o": output})
    if map_path:
        if not Path(map_path).exists():
            message = f"map file {map_path} is gone: path only"
        else:
            try:
                area_map = read_map(map_path)
            except ResultFileError as e:
                message = f"map not readable ({e}): path only"
        if message:
            click.echo(f"note: {message}", err=True)
    path = plot_drive_forces(
        tf, output, perturbed=not no_perturbed, area_map=area_map, map_message=message
    )
    click.echo(f"written: {path}")
