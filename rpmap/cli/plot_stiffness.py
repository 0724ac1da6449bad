"""``rpmap plot stiffness``: figures of ``rpmap stiffness control`` result files."""

from __future__ import annotations

import click

from rpmap.cli.plot import figure_option, result_argument


@click.command()
@result_argument
@figure_option
@click.option(
    "--kind",
    type=click.Choice(["auto", "map", "circle"]),
    default="auto",
    show_default=True,
    help="map: k_a11 and k_p11 over a 2-D grid (Fig. 5.4); circle: K_S over position "
    "× direction (Fig. 5.1); auto: circle if the file has one, else map.",
)
@click.option(
    "--entry",
    default="1,1",
    show_default=True,
    metavar="I,J",
    help="map: which entry of K_Xa/K_Xp (1-based), e.g. 2,2 for k22.",
)
def stiffness(result_file: str, output: str, kind: str, entry: str) -> None:
    """Draw a stiffness result: active vs passive stiffness map, or the K_S surface on a circle."""
    from rpmap.errors import PoseError
    from rpmap.io.stiffness import read_stiffness_file
    from rpmap.outputfile import check_outputs
    from rpmap.plotting.stiffness import plot_directional_surface, plot_stiffness_map

    check_outputs({"RESULT.h5": result_file}, {"-o": output})
    sf = read_stiffness_file(result_file)
    if kind == "auto":
        kind = "circle" if sf.attrs.get("circle") is not None else "map"
    if kind == "circle":
        path = plot_directional_surface(sf, output)
    else:
        try:
            i, j = (int(v) - 1 for v in entry.split(","))
        except ValueError:
            raise PoseError(f"--entry {entry!r}: give two 1-based indices, e.g. 1,1") from None
        m = int(sf.attrs["m"])
        if not (0 <= i < m and 0 <= j < m):
            raise PoseError(f"--entry {entry!r}: indices must be in 1…{m}")
        path = plot_stiffness_map(sf, output, (i, j))
    click.echo(f"written: {path}")
