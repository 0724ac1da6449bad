"""``rpmap capacity``: anti-backlash load capacity margins over the workspace grid."""

from __future__ import annotations

import math
from pathlib import Path

import click
import numpy as np

from rpmap.cli.common import (
    FINITE_FLOAT,
    command_line,
    exit_interrupted,
    parse_floats,
    robot_argument,
    runner_options,
)
from rpmap.errors import PoseError
from rpmap.grid import DEFAULT_CHUNK_SIZE
from rpmap.outputfile import check_outputs, check_size_limit


def capacity_options(f):
    """The load options shared by ``rpmap capacity`` (and meant for ``rpmap areas --capacity``)."""
    options = [
        click.option(
            "--load",
            "load_text",
            metavar="F1,…,Fm",
            default=None,
            help="Required load F_e on the platform (N; N·m for angles) [default: 0].",
        ),
        click.option(
            "--load-box",
            "box_text",
            metavar="B | B1,…,Bm",
            default=None,
            help="Also every load within ±B of F_e (half-widths, N / N·m).",
        ),
        click.option(
            "--load-ball",
            "ball",
            type=FINITE_FLOAT,
            default=0.0,
            show_default=True,
            help="Also every load within this radius of F_e (weighted norm).",
        ),
        click.option(
            "--weights",
            "weights_text",
            metavar="W | W1,…,Wm",
            default=None,
            help="Margin measured in |diag(W) F|: e.g. 1 for forces, 1/length (1/m) "
            "for moments, to make N and N·m comparable [default: 1].",
        ),
    ]
    for option in reversed(options):
        f = option(f)
    return f


def load_and_weights(robot, load_text, box_text, ball, weights_text):
    """(LoadSet, weights (m,)) from the capacity options."""
    from rpmap.capacity import LoadSet

    m = robot.m
    F = np.zeros(m) if load_text is None else parse_floats(load_text, "--load", (m,))
    box = (
        None
        if box_text is None
        else np.broadcast_to(parse_floats(box_text, "--load-box", (1, m)), (m,)).copy()
    )
    if box is not None and np.any(box < 0):
        raise PoseError(f"--load-box {box_text!r}: half-widths must be >= 0")
    if not (np.isfinite(ball) and ball >= 0):
        raise PoseError(f"--load-ball must be finite and >= 0, got {ball}")
    w = (
        np.ones(m)
        if weights_text is None
        else np.broadcast_to(parse_floats(weights_text, "--weights", (1, m)), (m,)).copy()
    )
    if np.any(w <= 0):
        raise PoseError(f"--weights {weights_text!r}: weights must be > 0")
    return LoadSet(F=F, ball=float(ball), box=box), w


def summary_lines(cf, limit: int = 10) -> list[str]:
    """Plain-text summary of a capacity file: tested poses, payload reserve, best sign vectors."""
    tested = cf.reachable & ~cf.singular
    best = cf.best_margin[tested]
    n_tested = int(tested.sum())
    lines = [
        f"{cf.attrs.get('robot_name', '')}: {int(np.prod(cf.shape))} poses, "
        f"{int(cf.reachable.sum())} reachable, {n_tested} tested; margin unit {cf.unit}",
    ]
    if n_tested == 0:
        return [*lines, "no pose was tested"]
    finite = best[np.isfinite(best)]
    positive = int(np.count_nonzero(best > 0))
    lines.append(
        f"best margin > 0 (some sign vector holds the load with reserve) at {positive} poses "
        f"({positive / n_tested:.1%} of tested)"
    )
    if finite.size:
        lines.append(
            f"best margin: min {finite.min():.6g}, median {np.median(finite):.6g}, "
            f"max {finite.max():.6g} {cf.unit}"
        )
    signs = cf.best_sign[tested]
    signs = signs[signs >= 0]
    if signs.size:
        counts = np.bincount(signs, minlength=len(cf.sign_strings))
        order = np.argsort(-counts, kind="stable")
        lines.append("sign vectors most often best (poses, share of tested):")
        for k in order[:limit]:
            if counts[k] == 0:
                break
            lines.append(f"  {cf.sign_strings[k]}  {counts[k]:>8d}  {counts[k] / n_tested:6.1%}")
    return lines


@click.command()
@robot_argument
@click.option(
    "--grid",
    "grids",
    multiple=True,
    metavar="NAME=LO:HI:NUM",
    help="Replace one workspace axis (angles in deg); repeatable.",
)
@capacity_options
@click.option(
    "--t-max",
    "t_max_text",
    metavar="T | T1,…,Tn",
    default=None,
    help="Drive force bounds T_max (N, N·m) instead of the robot file's; where T_max "
    "is infinite MAX_FORCE_RATIO·T_min is used, which makes margins arbitrary.",
)
@click.option(
    "--singular-threshold",
    type=FINITE_FLOAT,
    default=1e-3,
    show_default=True,
    help="Reachable poses with sigma_min/sigma_max of J+ below this are not evaluated.",
)
@runner_options(
    "Worker processes; the file is the same for any number.", str(DEFAULT_CHUNK_SIZE)
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Capacity file [default: <robot stem>.capacity.h5 in the current directory].",
)
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no notes.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON (docs/json.md).")
def capacity(
    robot_file,
    grids,
    load_text,
    box_text,
    ball,
    weights_text,
    t_max_text,
    singular_threshold,
    chunk_size,
    jobs,
    resume,
    output,
    quiet,
    as_json,
) -> None:
    """Anti-backlash load capacity of ROBOT.yaml over its workspace grid.

    For every pose and sign vector s, the capacity margin: how much load (N, N·m, or weighted)
    can be added in any direction to the required loads while T_min <= D(s) T_a <= T_max still
    produces them (distance to the facets of the wrench zonotope); negative where the loads
    cannot be produced with s. Also the best sign vector per pose and its margin, the
    backlash-free payload reserve. Results go to an HDF5 file (OUTPUT.partial while it runs: an
    interrupted run continues with --resume; plot: rpmap plot capacity).
    """

    from rpmap.grid import build_axes
    from rpmap.io.base import partial_path
    from rpmap.io.capacity import estimate_work_bytes
    from rpmap.jobs.capacity import map_capacity
    from rpmap.robot import load_robot

    if not singular_threshold >= 0:
        raise PoseError(f"--singular-threshold must be >= 0, got {singular_threshold}")
    robot = load_robot(robot_file)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, grids)
    load, weights = load_and_weights(robot, load_text, box_text, ball, weights_text)
    T_max = robot.T_max
    if t_max_text is not None:
        T_max = np.broadcast_to(
            parse_floats(t_max_text, "--t-max", (1, robot.n)), (robot.n,)
        ).copy()
    if not quiet and not np.all(np.isfinite(T_max)):
        click.echo(
            "note: T_max is infinite for some drives; MAX_FORCE_RATIO*T_min is used there "
            "and the margins scale with it (give --t-max for a capacity in N)",
            err=True,
        )
    out = Path(output) if output else Path(f"{Path(robot_file).stem}.capacity.h5")
    check_outputs({"ROBOT.yaml": robot_file}, {"-o": out})
    n_poses = math.prod(a.values.size for a in axes)
    check_size_limit(out, n_poses * (4 * 2**robot.n + 18))
    # the work file OUT.partial (the same rows, uncompressed) until the file is written
    check_size_limit(
        partial_path(out),
        estimate_work_bytes(n_poses, 2**robot.n, chunk_size or DEFAULT_CHUNK_SIZE),
    )
    try:
        cf = map_capacity(
            robot,
            axes,
            out,
            load=load,
            weights=weights,
            T_max=T_max,
            singular_threshold=singular_threshold,
            chunk_size=chunk_size,
            command=command_line(),
            progress=not quiet,
            n_jobs=jobs,
            resume=resume,
        )
    except KeyboardInterrupt:
        exit_interrupted(out)
    if as_json:
        from rpmap.cli.common import echo_json
        from rpmap.cli.records import capacity_record

        echo_json(capacity_record(cf, str(out)))
    else:
        click.echo("\n".join(summary_lines(cf)))
    if not quiet:
        click.echo(f"wrote {out}", err=True)
