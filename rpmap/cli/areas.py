"""``rpmap areas``: the anti-backlash map of a robot over its workspace grid."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import click

from rpmap.cli.capacity import capacity_options
from rpmap.cli.common import FINITE_FLOAT, command_line, exit_interrupted, runner_options
from rpmap.cli.warmup import compile_notice
from rpmap.feasibility import ENGINES
from rpmap.grid import DEFAULT_CHUNK_SIZE
from rpmap.outputfile import check_outputs, check_size_limit

if TYPE_CHECKING:
    from rpmap.feasibility import FeasibilityEngine
    from rpmap.robot import Robot


def _jobs_for(backend: str, jobs: int) -> int:
    """Parallel tasks: ``-j`` as given; with the dask backend and no ``-j``, the whole cluster."""
    from click.core import ParameterSource

    ctx = click.get_current_context(silent=True)
    given = ctx is not None and ctx.get_parameter_source("jobs") != ParameterSource.DEFAULT
    return jobs if backend == "loky" or given else -1


def _kernel_groups(
    engine: FeasibilityEngine, robot: Robot, shape: tuple[int, ...], numpy_only: bool
) -> list[str]:
    """The numba kernel groups (rpmap.kernels.KERNEL_GROUPS) a map run calls."""
    from rpmap.io.areas import slab_rows
    from rpmap.kernels import map_groups
    from rpmap.kinematics.compiled import CompiledRobot

    n, m = robot.n, robot.m
    compiled = not numpy_only and CompiledRobot.of(robot).numpy_robot is None
    nullspace = not numpy_only and engine.runs_in_threads(n, m)
    slabs = slab_rows(shape, -(-(2**n) // 8)) < shape[0]
    return map_groups(n, m, compiled, nullspace, slabs)


@click.command()
@click.argument("robot_file", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--engine",
    type=click.Choice(list(ENGINES)),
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
@runner_options(
    "Worker processes (with --backend dask: tasks at once; default the whole cluster); on a "
    "first run also the processes compiling its kernels (at most the cores).",
    str(DEFAULT_CHUNK_SIZE),
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Map file [default: <robot stem>.areas.h5 in the current directory].",
)
@click.option(
    "--singular-threshold",
    type=FINITE_FLOAT,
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
    help="Run the pure-numpy reference code instead of the compiled (numba) kernels, slower, for "
    "cross-checks: the same reachable/singular masks, good and undecided bits and areas (the "
    "stored conditioning may differ below 1e-13); --resume continues only a run of the same code.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON (docs/json.md).")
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
    as_json: bool,
) -> None:
    """Map the anti-backlash areas of ROBOT_FILE over its workspace grid.

    Every reachable, non-singular pose is tested for every sign vector; the map is written to an
    HDF5 file (OUTPUT.partial while it runs: an interrupted run continues with --resume) and its
    summary table, best-covered sign vectors first, is printed at the end.
    """

    from rpmap.capacity import CapacityOptions
    from rpmap.cli.summary import preamble_text, summary_text
    from rpmap.errors import PoseError
    from rpmap.feasibility import DriveBounds, make_engine
    from rpmap.grid import (
        build_axes,
        check_chunk_count,
        count_chunks,
        grid_shape,
    )
    from rpmap.io.areas import estimate_output_bytes, estimate_work_bytes, partial_path
    from rpmap.jobs import check_resources, estimate_seconds, map_areas
    from rpmap.kernels import compile_ahead
    from rpmap.robot import load_robot

    if not singular_threshold >= 0:
        raise PoseError(f"--singular-threshold must be >= 0, got {singular_threshold}")
    robot = load_robot(robot_file)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, grids)
    feasibility_engine = make_engine(engine, solver)
    bounds = DriveBounds(robot.T_min, robot.T_max)
    capacity = None
    if with_capacity:
        from rpmap.cli.capacity import load_and_weights

        capacity = CapacityOptions(
            *load_and_weights(robot, load_text, box_text, ball, weights_text)
        )
    elif load_text or box_text or ball or weights_text:
        raise PoseError("--load, --load-box, --load-ball and --weights need --capacity")
    out = Path(output) if output else Path(f"{Path(robot_file).stem}.areas.h5")
    check_outputs({"ROBOT_FILE": robot_file}, {"-o": out})
    shape = grid_shape(axes)
    # a tiny --chunk-size is refused before any kernel compiles (map_areas checks again with the
    # chunk size it resolves: on --resume without one, the unfinished file's)
    if chunk_size is not None or not resume:
        check_chunk_count(math.prod(shape), chunk_size or DEFAULT_CHUNK_SIZE)
    n_bytes = estimate_output_bytes(shape, robot.n)
    # the work file OUT.partial (uncompressed results) is there until the map file is written
    work_bytes = estimate_work_bytes(
        shape, robot.n, chunk_size or DEFAULT_CHUNK_SIZE, capacity is not None
    )
    check_size_limit(out, n_bytes)
    check_size_limit(partial_path(out), work_bytes)
    seconds = estimate_seconds(
        feasibility_engine,
        math.prod(shape),
        robot.n,
        robot.m,
        _jobs_for(backend, jobs),
        compiled=not numpy_only,
        capacity=capacity is not None,
    )
    groups = _kernel_groups(feasibility_engine, robot, shape, numpy_only)
    # cold kernels compile before the run in up to -j processes (on this machine's cores)
    compile_jobs = max(1, min(jobs, os.cpu_count() or 1))
    seconds += compile_notice(groups, quiet, compile_jobs)
    check_resources(out, n_bytes + work_bytes, feasibility_engine, robot.n, seconds, force)
    if not quiet:
        workers = (
            f"dask at {scheduler or 'a local cluster'}" if backend == "dask" else f"{jobs} jobs"
        )
        n_chunks = count_chunks(math.prod(shape), chunk_size or DEFAULT_CHUNK_SIZE)
        click.echo(
            preamble_text(
                robot.name, axes, robot.n, engine, workers, n_chunks, str(out), n_bytes, seconds
            ),
            err=True,
        )
        if not resume and partial_path(out).exists():
            click.echo(f"note: starting again, discarding {partial_path(out)}", err=True)
    try:
        compile_ahead(groups, compile_jobs)
        mf = map_areas(
            robot,
            axes,
            feasibility_engine,
            bounds,
            out_path=out,
            chunk_size=chunk_size,
            n_jobs=_jobs_for(backend, jobs),
            singular_threshold=singular_threshold,
            resume=resume,
            progress=not quiet,
            command=command_line(),
            capacity=capacity,
            backend=backend,
            scheduler=scheduler,
            compiled=not numpy_only,
        )
    except KeyboardInterrupt:
        exit_interrupted(out)
    if as_json:
        from rpmap.cli.common import echo_json
        from rpmap.cli.records import capacity_record, map_record

        record = map_record(mf, str(out))
        if capacity is not None:
            from rpmap.io.capacity import read_capacity

            record["capacity"] = capacity_record(read_capacity(out), str(out))
        echo_json(record)
    else:
        click.echo(summary_text(mf))
    if mf.n_tested == 0:
        raise PoseError(
            f"no pose of the grid is reachable and non-singular: nothing was tested "
            f"({mf.n_reachable} reachable, {mf.n_singular} singular; "
            f"the empty map is in {out}); check the workspace grid and --singular-threshold"
        )
    if capacity is not None and not as_json:
        from rpmap.cli.capacity import summary_lines
        from rpmap.io.capacity import read_capacity

        click.echo("\n".join(summary_lines(read_capacity(out))))
    if not quiet:
        click.echo(f"wrote {out}", err=True)
