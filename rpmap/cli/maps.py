"""``rpmap export``, ``rpmap compare``: anti-backlash map files as CSV, and two maps compared."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from rpmap.cli.common import echo_json
from rpmap.outputfile import atomic_output, check_outputs
from rpmap.signs import MAX_DRIVES

if TYPE_CHECKING:
    from rpmap.io.areas import MapFile


@click.command()
@click.argument("map_file", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, allow_dash=True),
    default="-",
    show_default=True,
    help="CSV file ('-' for stdout), or the netCDF file of --format netcdf.",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["csv", "netcdf"]),
    default="csv",
    show_default=True,
    help="netcdf: a netCDF-4 file (xarray's Dataset of the map, bits unpacked; needs the "
    "xarray extra).",
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="Print a summary of the written file as JSON (needs -o).",
)
def export(map_file: str, output: str, fmt: str, as_json: bool) -> None:
    """Write MAP_FILE as CSV, one row per pose (C order of the grid), or as netCDF.

    Columns: the coordinates in file units (m; angles in deg, named NAME_deg), reachable and
    singular (0/1), the good sign vectors ('+-+-' strings separated by spaces), then the
    undecided ones.
    """

    from rpmap.errors import RpmapError
    from rpmap.io.areas import export_netcdf, read_map

    if as_json and output == "-":
        raise RpmapError("--json prints to stdout: give -o a file name")
    check_outputs({"MAP_FILE": map_file}, {"-o": output}, stdout=("-o",))
    if fmt == "netcdf":
        if output == "-":
            raise click.UsageError("--format netcdf writes a file: give -o OUT.nc")
        export_netcdf(map_file, output)
        if as_json:
            echo_json({"input": map_file, "output": output, "format": "netcdf"})
        return
    mf = read_map(map_file)
    names = [f"{name}_deg" if unit == "deg" else name for name, _, unit in mf.axes]
    poses = mf.poses_file_units()
    reachable = mf.reachable.reshape(-1)
    singular = mf.singular.reshape(-1)
    strings = np.array(mf.sign_strings, dtype=object)
    rows_per_block = 4096
    with click.open_file("-", "w") if output == "-" else atomic_output(output) as fh:
        fh.write(",".join([*names, "reachable", "singular", "good", "undecided"]) + "\n")
        for start in range(0, poses.shape[0], rows_per_block):
            stop = min(start + rows_per_block, poses.shape[0])
            good = np.unpackbits(mf.good_bits[start:stop], axis=-1, bitorder="little")
            undecided = np.unpackbits(mf.undecided_bits[start:stop], axis=-1, bitorder="little")
            good = good[:, : mf.n_signs].astype(bool)
            undecided = undecided[:, : mf.n_signs].astype(bool)
            for i in range(stop - start):
                p = start + i
                coords = ",".join(repr(float(v)) for v in poses[p])
                fh.write(
                    f"{coords},{int(reachable[p])},{int(singular[p])},"
                    f"{' '.join(strings[good[i]])},{' '.join(strings[undecided[i]])}\n"
                )
    if as_json:
        columns = [*names, "reachable", "singular", "good", "undecided"]
        echo_json(
            {
                "input": map_file,
                "output": output,
                "format": "csv",
                "rows": poses.shape[0],
                "columns": columns,
            }
        )


@click.command()
@click.argument("map_a", type=click.Path(dir_okay=False))
@click.argument("map_b", type=click.Path(dir_okay=False))
@click.option(
    "--limit",
    type=click.IntRange(min=0, max=2**MAX_DRIVES),
    default=10,
    show_default=True,
    help="Sign vectors listed in the difference summary.",
)
@click.option(
    "--json", "as_json", is_flag=True, help="Print the comparison as JSON (docs/json.md)."
)
def compare(map_a: str, map_b: str, limit: int, as_json: bool) -> None:
    """Compare two maps: exit 0 when they have the same grid and the same good and undecided
    bits, 1 (with a summary of the differences) otherwise, 2 for an unusable file."""
    from rpmap.io.areas import read_map

    a, b = read_map(map_a), read_map(map_b)
    record = compare_record(a, b)
    if as_json:
        echo_json(record)
    else:
        click.echo("\n".join(compare_lines(record, limit)))
    if not record["same"]:
        sys.exit(1)


def compare_record(a: MapFile, b: MapFile) -> dict[str, Any]:
    """The comparison of two map files (``rpmap compare --json``; keys in docs/json.md)."""
    from rpmap.io.areas import map_axes, same_axes

    grids = [" x ".join(f"{name}[{v.size}]" for name, v, _ in f.axes) for f in (a, b)]
    record: dict[str, Any] = {"a": str(a.path), "b": str(b.path), "grid_a": grids[0], "grid_b": grids[1]}
    if a.n != b.n or not same_axes(map_axes(a), map_axes(b)):
        return {**record, "same": False, "same_grid": False, "n_a": a.n, "n_b": b.n}
    pose_diff = (a.good_bits != b.good_bits).any(axis=1) | (
        a.undecided_bits != b.undecided_bits
    ).any(axis=1)
    record.update(
        same=not pose_diff.any(),
        same_grid=True,
        poses=int(pose_diff.size),
        sign_vectors=int(a.n_signs),
        differing_poses=int(pose_diff.sum()),
        reachable_differs=int(np.count_nonzero(a.reachable != b.reachable)),
        singular_differs=int(np.count_nonzero(a.singular != b.singular)),
    )
    signs: list[dict[str, Any]] = []
    record["signs"] = signs
    if record["same"]:
        return record

    def bits(packed):
        return np.unpackbits(packed, axis=-1, bitorder="little")[:, : a.n_signs].astype(bool)

    ga, gb, ua, ub = (
        bits(x) for x in (a.good_bits, b.good_bits, a.undecided_bits, b.undecided_bits)
    )
    only_a, only_b, und = (ga & ~gb).sum(axis=0), (gb & ~ga).sum(axis=0), (ua != ub).sum(axis=0)
    total = only_a + only_b + und
    changed = np.flatnonzero(total > 0)
    for k in changed[np.argsort(-total[changed], kind="stable")]:
        signs.append(
            {
                "sign": a.sign_strings[k],
                "good_only_a": int(only_a[k]),
                "good_only_b": int(only_b[k]),
                "undecided_differs": int(und[k]),
            }
        )
    return record


def compare_lines(record: dict, limit: int) -> list[str]:
    """The text of ``rpmap compare``: same/differ, then the sign vectors differing most."""
    if not record["same_grid"]:
        return [
            f"different grids or robots: {record['grid_a']}, n={record['n_a']} vs "
            f"{record['grid_b']}, n={record['n_b']}"
        ]
    n_reach, n_sing = record["reachable_differs"], record["singular_differs"]
    if record["same"]:
        extra = f" (reachable differs at {n_reach}, singular at {n_sing} poses)"
        return [
            f"same: {record['poses']} poses, {record['sign_vectors']} sign vectors"
            + (extra if n_reach or n_sing else "")
        ]
    signs = record["signs"]
    lines = [
        f"differ at {record['differing_poses']} of {record['poses']} poses "
        f"(reachable differs at {n_reach}, singular at {n_sing})",
        f"{len(signs)} sign vectors differ; good only in A / only in B / undecided differs:",
    ]
    for d in signs[:limit] if limit else signs:
        lines.append(
            f"  {d['sign']}  {d['good_only_a']:>8d} {d['good_only_b']:>8d} "
            f"{d['undecided_differs']:>8d}"
        )
    if limit and len(signs) > limit:
        lines.append(f"  ... {len(signs) - limit} more")
    return lines
