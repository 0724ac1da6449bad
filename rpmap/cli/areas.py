"""``rpmap areas``, ``rpmap export``, ``rpmap compare``: anti-backlash maps and their files."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from rpmap.cli.capacity import capacity_options
from rpmap.cli.common import command_line

ENGINE_NAMES = ("nullspace", "qp", "lp")


#: Per-test (pose × canonical sign vector) times measured on the reference machine
#: (benchmarks/RESULTS.md), rounded up; the nullspace engine's is per pose. They make estimates,
#: not promises.
SECONDS_PER_TEST = {"qp": 1e-4, "lp": 1.5e-4}
#: Nullspace engine per pose with the compiled kernels (kinematics included), and with --numpy.
SECONDS_PER_NULLSPACE_POSE = {True: 3e-6, False: 1.5e-5}
#: A qp/lp run estimated longer than this is refused without --force.
MAX_SOLVER_HOURS = 24.0
#: qp/lp solve one problem per canonical sign vector: above this many per pose (n > 13) they are
#: refused without --force — the nullspace engine decides all of them exactly at once.
MAX_SOLVER_SIGNS = 4096


def estimate_seconds(engine: str, n_poses: int, n: int, jobs: int, compiled: bool = True) -> float:
    """Rough wall time of a map: every pose tested, 2**(n−1) tests per pose for qp/lp."""
    if engine == "nullspace":
        per_pose = SECONDS_PER_NULLSPACE_POSE[compiled] * max(1.0, 2 ** (n - 8))
    else:
        per_pose = SECONDS_PER_TEST[engine] * 2 ** (n - 1)
    return n_poses * per_pose / max(1, jobs)


def check_resources(
    out: Path, n_bytes: int, engine: str, n: int, seconds: float, force: bool
) -> None:
    """Refuse, with the estimate, a run whose file would not fit the free disk space, or a qp/lp
    run estimated to take longer than MAX_SOLVER_HOURS or with more than MAX_SOLVER_SIGNS solves per
    pose (``--force`` overrides them)."""
    import shutil

    from rpmap.errors import RpmapError

    if force:
        return
    folder = out.resolve().parent
    if folder.is_dir():
        free = shutil.disk_usage(folder).free
        if n_bytes > free:
            raise RpmapError(
                f"{out}: the map needs up to ~{_format_bytes(n_bytes)} but {folder} has "
                f"{_format_bytes(free)} free; use a coarser --grid, another -o, or --force"
            )
    if engine != "nullspace" and 2 ** (n - 1) > MAX_SOLVER_SIGNS:
        raise RpmapError(
            f"--engine {engine} solves one problem per sign vector: {2 ** (n - 1)} per pose for "
            f"n = {n} drives, about {_format_seconds(seconds)} for this grid; the nullspace "
            f"engine decides them exactly at once (or use --force)"
        )
    if engine != "nullspace" and seconds > MAX_SOLVER_HOURS * 3600:
        raise RpmapError(
            f"--engine {engine} would take about {_format_seconds(seconds)} for this grid "
            f"(a solve per pose and sign vector); use the nullspace engine, a coarser --grid, "
            f"or --force"
        )


def _format_seconds(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s" if seconds >= 1 else "< 1 s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.0f} days"


def _format_bytes(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"  # pragma: no cover


def _make_engine(name: str, solver: str | None):
    from rpmap.feasibility import get_engine

    return get_engine(name, solver)


def _jobs_for(backend: str, jobs: int) -> int:
    """Parallel tasks: ``-j`` as given; with the dask backend and no ``-j``, the whole cluster."""
    from click.core import ParameterSource

    ctx = click.get_current_context(silent=True)
    given = ctx is not None and ctx.get_parameter_source("jobs") != ParameterSource.DEFAULT
    return jobs if backend == "loky" or given else -1


def summary_text(mf, limit: int = 20) -> str:
    """The plain-text summary table of a map file."""
    from rpmap.areas import AreaSummary, format_summary

    summary = AreaSummary(
        n_tested=mf.n_tested,
        good_count=mf.good_count,
        coverage=mf.coverage,
        n_areas=mf.n_areas,
        undecided=mf.undecided,
        largest_share=mf.largest_share,
        rank=mf.rank,
    )
    return format_summary(
        summary,
        mf.sign_strings,
        n_poses=math.prod(mf.shape),
        n_reachable=mf.n_reachable,
        n_singular=mf.n_singular,
        limit=limit,
    )


@click.command()
@click.argument("robot_file", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--engine",
    type=click.Choice(ENGINE_NAMES),
    default="nullspace",
    show_default=True,
    help="Feasibility test: exact null-space chambers, or a QP/LP per pose and sign vector.",
)
@click.option("--solver", default=None, help="Solver of the qp/lp engine (e.g. piqp, highs).")
@click.option(
    "--grid",
    "grids",
    multiple=True,
    metavar="NAME=LO:HI:NUM",
    help="Replace one workspace axis (angles in deg, NAME with or without _deg); repeatable. "
    "An angle over a full turn (e.g. psi=-180:180:37) wraps; its duplicate end point is dropped.",
)
@click.option(
    "-j",
    "--jobs",
    type=click.IntRange(min=1),
    default=2,
    show_default=True,
    help="Worker processes (with --backend dask: tasks at once; default the whole cluster).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Map file [default: <robot stem>.areas.h5 in the current directory].",
)
@click.option(
    "--chunk-size",
    type=click.IntRange(min=1),
    default=None,
    help="Poses per work unit [default: 1024, or the unfinished file's with --resume].",
)
@click.option(
    "--singular-threshold",
    type=float,
    default=1e-3,
    show_default=True,
    help="Reachable poses with sigma_min/sigma_max of J+ below this are singular, not tested.",
)
@click.option(
    "--backend",
    type=click.Choice(("loky", "dask")),
    default="loky",
    show_default=True,
    help="Where the chunks run: local worker processes (loky), or a Dask distributed cluster "
    '(dask; pip install "rpmap[dask]"). The map file is the same.',
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    default=None,
    help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (with --backend dask; without it a "
    "local cluster is started).",
)
@click.option("--resume", is_flag=True, help="Continue the unfinished OUTPUT.partial of a run.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no preamble.")
@click.option(
    "--capacity",
    "with_capacity",
    is_flag=True,
    help="Also map the capacity margin of every sign vector (the load reserve, see rpmap capacity).",
)
@capacity_options
@click.option(
    "--force",
    is_flag=True,
    help="Run even when the estimated file size exceeds the free disk space, or the qp/lp engine "
    "would take more than 24 h or more than 4096 solves per pose.",
)
@click.option(
    "--numpy",
    "numpy_only",
    is_flag=True,
    help="Run the pure-numpy reference code instead of the compiled (numba) kernels: the same "
    "map, slower; for cross-checks.",
)
def areas(
    robot_file: str,
    engine: str,
    solver: str | None,
    grids: tuple[str, ...],
    jobs: int,
    output: str | None,
    chunk_size: int | None,
    singular_threshold: float,
    backend: str,
    scheduler: str | None,
    resume: bool,
    quiet: bool,
    with_capacity: bool,
    load_text: str | None,
    box_text: str | None,
    ball: float,
    weights_text: str | None,
    force: bool,
    numpy_only: bool,
) -> None:
    """Map the anti-backlash areas of ROBOT_FILE over its workspace grid.

    Every reachable, non-singular pose is tested for every sign vector; the map is written to an
    HDF5 file (OUTPUT.partial while it runs: an interrupted run continues with --resume) and its
    summary table, best-covered sign vectors first, is printed at the end.
    """
    import math

    from rpmap.batch import map_areas
    from rpmap.errors import PoseError
    from rpmap.feasibility import DriveBounds
    from rpmap.grid import DEFAULT_CHUNK_SIZE, build_axes, count_chunks, grid_shape
    from rpmap.robot import load_robot
    from rpmap.storage import estimate_output_bytes, partial_path

    if not singular_threshold >= 0:
        raise PoseError(f"--singular-threshold must be >= 0, got {singular_threshold}")
    robot = load_robot(robot_file)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, grids)
    feasibility_engine = _make_engine(engine, solver)
    bounds = DriveBounds(robot.T_min, robot.T_max)
    capacity = None
    if with_capacity:
        from rpmap.cli.capacity import load_and_weights

        load, weights = load_and_weights(robot, load_text, box_text, ball, weights_text)
        capacity = {"load": load, "weights": weights}
    elif load_text or box_text or ball or weights_text:
        raise PoseError("--load, --load-box, --load-ball and --weights need --capacity")
    out = Path(output) if output else Path(f"{Path(robot_file).stem}.areas.h5")
    shape = grid_shape(axes)
    n_bytes = estimate_output_bytes(shape, robot.n)
    seconds = estimate_seconds(
        engine, math.prod(shape), robot.n, _jobs_for(backend, jobs), compiled=not numpy_only
    )
    check_resources(out, n_bytes, engine, robot.n, seconds, force)
    if not quiet:
        dims = " x ".join(f"{a.name} {a.values.size}{' (wraps)' if a.wraps else ''}" for a in axes)
        n_chunks = count_chunks(math.prod(shape), chunk_size or DEFAULT_CHUNK_SIZE)
        click.echo(
            f"{robot.name}: {dims} = {math.prod(shape)} poses, {2**robot.n} sign vectors, "
            f"engine {engine}, "
            + (f"dask at {scheduler or 'a local cluster'}" if backend == "dask" else f"{jobs} jobs")
            + f", {n_chunks} chunks; "
            f"output {out} (up to ~{_format_bytes(n_bytes)}); "
            f"estimated time {_format_seconds(seconds)}",
            err=True,
        )
        if not resume and partial_path(out).exists():
            click.echo(f"note: starting again, discarding {partial_path(out)}", err=True)
    try:
        mf = map_areas(
            robot,
            axes,
            feasibility_engine,
            bounds,
            chunk_size=chunk_size,
            n_jobs=_jobs_for(backend, jobs),
            singular_threshold=singular_threshold,
            out_path=out,
            resume=resume,
            progress=not quiet,
            command=command_line(),
            capacity=capacity,
            backend=backend,
            scheduler=scheduler,
            compiled=not numpy_only,
        )
    except KeyboardInterrupt:
        click.echo(
            f"interrupted: {partial_path(out)} kept; continue with the same command and --resume",
            err=True,
        )
        sys.exit(130)
    click.echo(summary_text(mf))
    if mf.n_tested == 0:
        raise PoseError(
            f"no pose of the grid is reachable and non-singular: nothing was tested "
            f"({mf.n_reachable} reachable, {mf.n_singular} singular; "
            f"the empty map is in {out}); check the workspace grid and --singular-threshold"
        )
    if capacity is not None:
        from rpmap.cli.capacity import summary_lines
        from rpmap.storage_capacity import read_capacity

        click.echo("\n".join(summary_lines(read_capacity(out))))
    if not quiet:
        click.echo(f"wrote {out}", err=True)


@click.command()
@click.argument("map_file", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, allow_dash=True),
    default="-",
    show_default=True,
    help="CSV file ('-' for stdout).",
)
def export(map_file: str, output: str) -> None:
    """Write MAP_FILE as CSV, one row per pose (C order of the grid).

    Columns: the coordinates in file units (m; angles in deg, named NAME_deg), reachable and
    singular (0/1), the good sign vectors ('+-+-' strings separated by spaces), then the
    undecided ones.
    """
    import numpy as np

    from rpmap.storage import read_map

    mf = read_map(map_file)
    names = [f"{name}_deg" if unit == "deg" else name for name, _, unit in mf.axes]
    poses = mf.poses_file_units()
    reachable = mf.reachable.reshape(-1)
    singular = mf.singular.reshape(-1)
    strings = np.array(mf.sign_strings, dtype=object)
    rows_per_block = 4096
    with click.open_file(output, "w") as fh:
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


@click.command()
@click.argument("map_a", type=click.Path(dir_okay=False))
@click.argument("map_b", type=click.Path(dir_okay=False))
@click.option(
    "--limit",
    type=click.IntRange(min=0),
    default=10,
    show_default=True,
    help="Sign vectors listed in the difference summary.",
)
def compare(map_a: str, map_b: str, limit: int) -> None:
    """Compare two maps: exit 0 when they have the same grid and the same good and undecided
    bits, 1 (with a summary of the differences) otherwise, 2 for an unusable file."""
    import numpy as np

    from rpmap.storage import map_axes, read_map, same_axes

    a, b = read_map(map_a), read_map(map_b)
    if a.n != b.n or not same_axes(map_axes(a), map_axes(b)):
        ga = " x ".join(f"{name}[{v.size}]" for name, v, _ in a.axes)
        gb = " x ".join(f"{name}[{v.size}]" for name, v, _ in b.axes)
        click.echo(f"different grids or robots: {ga}, n={a.n} vs {gb}, n={b.n}")
        sys.exit(1)
    good_diff = a.good_bits != b.good_bits
    undecided_diff = a.undecided_bits != b.undecided_bits
    pose_diff = good_diff.any(axis=1) | undecided_diff.any(axis=1)
    n_reach = int(np.count_nonzero(a.reachable != b.reachable))
    n_sing = int(np.count_nonzero(a.singular != b.singular))
    if not pose_diff.any():
        extra = ""
        if n_reach or n_sing:
            extra = f" (reachable differs at {n_reach}, singular at {n_sing} poses)"
        click.echo(f"same: {pose_diff.size} poses, {a.n_signs} sign vectors{extra}")
        return
    click.echo(
        f"differ at {int(pose_diff.sum())} of {pose_diff.size} poses "
        f"(reachable differs at {n_reach}, singular at {n_sing})"
    )
    ga = np.unpackbits(a.good_bits, axis=-1, bitorder="little")[:, : a.n_signs].astype(bool)
    gb = np.unpackbits(b.good_bits, axis=-1, bitorder="little")[:, : b.n_signs].astype(bool)
    ua = np.unpackbits(a.undecided_bits, axis=-1, bitorder="little")[:, : a.n_signs].astype(bool)
    ub = np.unpackbits(b.undecided_bits, axis=-1, bitorder="little")[:, : b.n_signs].astype(bool)
    only_a = (ga & ~gb).sum(axis=0)
    only_b = (gb & ~ga).sum(axis=0)
    und = (ua != ub).sum(axis=0)
    changed = np.flatnonzero((only_a + only_b + und) > 0)
    order = changed[np.argsort(-(only_a + only_b + und)[changed], kind="stable")]
    click.echo(
        f"{changed.size} sign vectors differ; good only in A / only in B / undecided differs:"
    )
    for k in order[:limit] if limit else order:
        click.echo(f"  {a.sign_strings[k]}  {only_a[k]:>8d} {only_b[k]:>8d} {und[k]:>8d}")
    if limit and order.size > limit:
        click.echo(f"  ... {order.size - limit} more")
    sys.exit(1)
