"""``rpmap plot areas|slices|volume|coverage MAP.h5``: figures of an anti-backlash map file."""

from __future__ import annotations

from pathlib import Path

import click

from rpmap.cli.common import FINITE_FLOAT
from rpmap.limits import MAX_VOXELS
from rpmap.plotting.map_slice import MAX_PANELS
from rpmap.signs import MAX_DRIVES

DEFAULT_DPI = 100

map_argument = click.argument("map_file", metavar="MAP.h5", type=click.Path(dir_okay=False))


def _output_option(suffix: str):
    return click.option(
        "-o",
        "--output",
        type=click.Path(dir_okay=False),
        default=None,
        help=f"Figure file, .png/.svg/.pdf [default: <map stem>{suffix}.png].",
    )


dpi_option = click.option(
    "--dpi",
    type=click.IntRange(min=20, max=600),
    default=DEFAULT_DPI,
    show_default=True,
    help="Resolution of PNG output.",
)
sign_option = click.option(
    "--sign",
    "signs",
    multiple=True,
    metavar="SIGNS",
    help="A sign vector to draw, e.g. +-+- or '[+1 -1 +1 -1]'; repeatable.",
)
top_option = click.option(
    "--top",
    type=click.IntRange(min=1, max=2**MAX_DRIVES),
    default=None,
    metavar="K",
    help="Draw the K best covered sign vectors.",
)
slice_option = click.option(
    "--slice",
    "slices",
    multiple=True,
    metavar="NAME=VALUE",
    help="Fix a coordinate at the grid value nearest VALUE (m, or deg for angles); repeatable. "
    "Coordinates neither plotted nor fixed take the grid value nearest their middle.",
)


def _axes_option(count: int, example: str):
    return click.option(
        "--axes",
        "axes_text",
        default=None,
        metavar=",".join(["NAME"] * count),
        help=f"The {count} plotted coordinates, e.g. {example} [default: the first {count} not "
        "fixed].",
    )


drives_option = click.option(
    "--drives/--no-drives",
    default=True,
    show_default=True,
    help="Mark the drive base positions (circles).",
)


def _parse_axes(text: str | None, count: int) -> list[str] | None:
    from rpmap.errors import PoseError

    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if len(names) != count:
        raise PoseError(f"--axes {text!r}: give {count} coordinate names separated by commas")
    return names


def _read(map_file: str):
    from rpmap.io.areas import read_map

    return read_map(map_file)


def _save(fig, output: str | None, map_file: str, suffix: str, dpi: int) -> Path:
    from rpmap.outputfile import check_outputs
    from rpmap.plotting import save_figure

    if output is None:
        stem = Path(map_file).name
        for ending in (".h5", ".areas"):
            stem = stem.removesuffix(ending)
        output = f"{stem}{suffix}.png"
    check_outputs({"MAP.h5": map_file}, {"-o": output})
    return save_figure(fig, output, dpi=dpi)


@click.command()
@map_argument
@sign_option
@top_option
@_axes_option(2, "x,y")
@slice_option
@drives_option
@_output_option("_areas")
@dpi_option
def areas(
    map_file: str,
    signs: tuple[str, ...],
    top: int | None,
    axes_text: str | None,
    slices: tuple[str, ...],
    drives: bool,
    output: str | None,
    dpi: int,
) -> None:
    """Small multiples: the anti-backlash areas of every sign vector over two coordinates.

    One panel per sign vector with a good pose in the drawn slice (or those chosen with --sign or
    --top), best covered first, titled with its coverage of the map and its number of areas.
    """
    from rpmap.plotting.areas import plot_areas
    from rpmap.plotting.map_slice import parse_slice_options

    mf = _read(map_file)
    result = plot_areas(
        mf,
        signs=signs,
        top=top,
        axes=_parse_axes(axes_text, 2),
        fixed=parse_slice_options(slices),
        show_drives=drives,
    )
    path = _save(result.figure, output, map_file, "_areas", dpi)
    click.echo(f"wrote {path} ({len(result.panels)} panels)")
    if drives and result.note:
        click.echo(result.note)


@click.command()
@map_argument
@click.option("--sign", "sign", required=True, metavar="SIGNS", help="The sign vector, e.g. +-+-.")
@click.option(
    "--over", required=True, metavar="NAME", help="The coordinate that changes, e.g. psi."
)
@click.option(
    "--at",
    "at",
    multiple=True,
    type=FINITE_FLOAT,
    metavar="VALUE",
    help="A value of --over (m or deg; nearest grid value); repeatable [default: --count values "
    "spread over its axis].",
)
@click.option(
    "--count",
    type=click.IntRange(min=1, max=MAX_PANELS),
    default=6,
    show_default=True,
    help="Number of slices without --at.",
)
@_axes_option(2, "x,y")
@slice_option
@drives_option
@_output_option("_slices")
@dpi_option
def slices(
    map_file: str,
    sign: str,
    over: str,
    at: tuple[float, ...],
    count: int,
    axes_text: str | None,
    slices: tuple[str, ...],
    drives: bool,
    output: str | None,
    dpi: int,
) -> None:
    """One sign vector's areas in slices at several values of a third coordinate."""
    from rpmap.plotting.areas import plot_slices
    from rpmap.plotting.map_slice import parse_slice_options

    mf = _read(map_file)
    result = plot_slices(
        mf,
        sign=sign,
        over=over,
        at=at,
        count=count,
        axes=_parse_axes(axes_text, 2),
        fixed=parse_slice_options(slices),
        show_drives=drives,
    )
    path = _save(result.figure, output, map_file, "_slices", dpi)
    click.echo(f"wrote {path} ({len(result.panels)} panels)")


@click.command()
@map_argument
@sign_option
@top_option
@_axes_option(3, "x,y,psi")
@slice_option
@click.option(
    "--max-voxels",
    type=click.IntRange(min=1, max=MAX_VOXELS),
    default=24,
    show_default=True,
    help="At most this many voxels per axis (the grid is sampled with a stride).",
)
@_output_option("_volume")
@dpi_option
def volume(
    map_file: str,
    signs: tuple[str, ...],
    top: int | None,
    axes_text: str | None,
    slices: tuple[str, ...],
    max_voxels: int,
    output: str | None,
    dpi: int,
) -> None:
    """3-D view (voxels) of anti-backlash areas over three coordinates, a panel per sign vector."""
    from rpmap.plotting.areas import plot_volume
    from rpmap.plotting.map_slice import parse_slice_options

    mf = _read(map_file)
    result = plot_volume(
        mf,
        signs=signs,
        top=top,
        axes=_parse_axes(axes_text, 3),
        fixed=parse_slice_options(slices),
        max_per_axis=max_voxels,
    )
    path = _save(result.figure, output, map_file, "_volume", dpi)
    click.echo(f"wrote {path} ({len(result.panels)} panels)")


@click.command()
@map_argument
@top_option
@_output_option("_coverage")
@dpi_option
def coverage(map_file: str, top: int | None, output: str | None, dpi: int) -> None:
    """Bar charts: the coverage of every sign vector and its number of areas."""
    from rpmap.plotting.areas import plot_coverage

    mf = _read(map_file)
    result = plot_coverage(mf, top=top)
    path = _save(result.figure, output, map_file, "_coverage", dpi)
    click.echo(f"wrote {path} ({result.sign_indices.size} sign vectors)")
