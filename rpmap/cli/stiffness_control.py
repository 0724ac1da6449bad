"""``rpmap stiffness control``: solve a stiffness control task at every pose, write the result."""

from __future__ import annotations

import click

from rpmap.cli.common import (
    FINITE_FLOAT,
    command_line,
    echo_json,
    exit_interrupted,
    open_robot,
    parse_floats,
    robot_argument,
    runner_options,
)
from rpmap.cli.stiffness_poses import choose_poses, parse_gear_ratio, with_pose_options
from rpmap.errors import RpmapError
from rpmap.inputfile import read_yaml_file
from rpmap.limits import MAX_DIRECTIONS
from rpmap.outputfile import check_outputs


def load_config(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    """--config FILE.yaml: option values (keys = option names with _ for -) as defaults."""
    if value is None:
        return None
    data = read_yaml_file(value)[0] or {}
    if not isinstance(data, dict):
        raise click.BadParameter(f"{value}: must be a mapping of option names to values")
    known = {p.name: p for p in ctx.command.params if isinstance(p, click.Option)}
    aliases = {
        opt.lstrip("-").replace("-", "_").lower(): name
        for name, p in known.items()
        for opt in p.opts
    }
    defaults = {}
    for key, v in data.items():
        name = aliases.get(str(key).replace("-", "_").lower())
        if name is None or name == "config":
            raise click.BadParameter(
                f"{value}: unknown key {key!r}; keys are option names such as task, circle, load"
            )
        if known[name].multiple and not isinstance(v, list):
            v = [v]
        defaults[name] = [str(x) for x in v] if isinstance(v, list) else v
    ctx.default_map = {**(ctx.default_map or {}), **defaults}
    ctx.meta["rpmap.config"] = value  # an input: no output may overwrite it
    return value


@click.command("control")
@robot_argument
@click.option(
    "--config",
    type=click.Path(dir_okay=False),
    is_eager=True,
    expose_value=False,
    callback=load_config,
    help="YAML file of option values (keys: option names); the command line overrides.",
)
@click.option(
    "--task",
    type=click.Choice(
        ["isotropic", "isotropic-k", "max-isotropic", "max-k11", "max-directional", "assign"]
    ),
    required=True,
    help="The control task (thesis 4.1.2.1–4.1.2.5; max-k11: max k_11 without isotropy).",
)
@with_pose_options
@click.option(
    "--load",
    "load_text",
    metavar="F1,…,Fm",
    help="Required load F_e on the platform (N, N·m), the same at every pose.",
)
@click.option(
    "--circle-load",
    type=FINITE_FLOAT,
    default=None,
    metavar="MAG",
    help="With --circle: F_e = MAG × the outward normal of the circle at each pose (N).",
)
@click.option(
    "--direction",
    "direction_text",
    metavar="D1,…,Dm",
    help="max-directional: direction of K_S (the same at every pose).",
)
@click.option(
    "--normal-to-circle",
    is_flag=True,
    help="max-directional with --circle: maximise K_S along the circle's normal.",
)
@click.option(
    "--k", "k_value", type=FINITE_FLOAT, default=None, help="isotropic-k: prescribed k_11 (N/m)."
)
@click.option(
    "--target",
    "target_text",
    metavar="K11,K12,…,Kmm",
    help="assign: the upper triangle of K_X row by row (m(m+1)/2 values).",
)
@click.option(
    "--condition-on",
    type=click.Choice(["total", "active"]),
    default="total",
    show_default=True,
    help="Impose the conditions/objective on K_X = K_Xa + K_Xp, or on K_Xa alone.",
)
@click.option(
    "--T-max",
    "tmax_text",
    metavar="T | T1,…,Tn",
    help="Override the robot file's T_max (N, N·m; motor side with gears).",
)
@click.option(
    "--no-T-max",
    "no_tmax",
    is_flag=True,
    help="Equality tasks: ignore T_max (report the unbounded solution).",
)
@click.option("--k-phi", "kphi_text", metavar="K | K1,…,Kn", help="Override the drive stiffnesses.")
@click.option(
    "--gear-ratio",
    "gear_text",
    metavar="I | I1,…,In",
    help="Gear ratio per drive; default: the robot file's gear_ratio.",
)
@click.option(
    "--report-gear-scale",
    type=FINITE_FLOAT,
    default=None,
    metavar="I",
    help="Also print the means scaled as the thesis does for I:1 gears (same T: ×I, ×I²).",
)
@click.option(
    "--directions",
    "n_directions",
    type=click.IntRange(min=1, max=MAX_DIRECTIONS),
    default=None,
    help="Store K_S of each resulting K_X along N sampled directions.",
)
@click.option(
    "--sweep",
    "n_sweep",
    type=click.IntRange(min=1, max=MAX_DIRECTIONS),
    default=None,
    help="max-directional: also maximise K_S along each of N sampled directions.",
)
@click.option(
    "--singular-threshold",
    type=FINITE_FLOAT,
    default=None,
    help="Poses with σ_min/σ_max(J⁺) below this are singular (default 1e-6).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write an HDF5 result file (format rpmap-stiffness; OUTPUT.partial while it runs).",
)
@runner_options(
    "Worker processes solving chunks of the poses; the result is the same for any number.",
    "128 for the LP tasks, 4096 for the others",
)
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def control(
    robot_file,
    task,
    pose_texts,
    poses_file,
    grids,
    circle,
    load_text,
    circle_load,
    direction_text,
    normal_to_circle,
    k_value,
    target_text,
    condition_on,
    tmax_text,
    no_tmax,
    kphi_text,
    gear_text,
    report_gear_scale,
    n_directions,
    n_sweep,
    singular_threshold,
    output,
    jobs,
    chunk_size,
    resume,
    quiet,
    as_json,
) -> None:
    """Solve a stiffness control task at every pose (default: the robot's workspace grid).

    Every pose gets a status (solved, infeasible within T_max, singular, unreachable, failed),
    the drive forces T and the resulting K_Xa, K_Xp. Tasks refuse robots with too few drives.
    With -o the results go to OUTPUT.partial as they come: an interrupted run continues with
    --resume.
    """
    from rpmap.jobs.stiffness import study_stiffness, study_stiffness_file
    from rpmap.stiffness.tasks import check_drive_count

    ctx = click.get_current_context()
    check_outputs(
        {"ROBOT.yaml": robot_file, "--poses": poses_file, "--config": ctx.meta.get("rpmap.config")},
        {"-o": output},
    )
    if resume and not output:
        raise RpmapError("--resume needs -o OUTPUT, the file whose OUTPUT.partial to continue")
    robot = open_robot(robot_file)
    m = robot.m
    check_drive_count(task, robot.n, m)  # before the options are parsed: the first thing wrong

    def floats(text, what, counts=None):
        return None if text is None else parse_floats(text, what, counts)

    pose_set = choose_poses(robot, pose_texts, poses_file, grids, circle)
    options = dict(
        load=floats(load_text, "--load", (m,)),
        circle_load=circle_load,
        direction=floats(direction_text, "--direction", (m,)),
        normal_to_circle=normal_to_circle,
        k=k_value,
        target_upper=floats(target_text, "--target", (m * (m + 1) // 2,)),
        condition_on=condition_on,
        T_max=floats(tmax_text, "--T-max"),
        no_T_max=no_tmax,
        k_phi=floats(kphi_text, "--k-phi"),
        gear_ratio=parse_gear_ratio(robot, gear_text),
        n_directions=n_directions,
        n_sweep=n_sweep,
        singular_threshold=singular_threshold,
    )
    run = dict(n_jobs=jobs, chunk_size=chunk_size, progress=not quiet)
    try:
        if output:
            summary = study_stiffness_file(
                output, robot, task, pose_set, robot_path=robot_file, resume=resume,
                command=command_line(), report_gear_scale=report_gear_scale, **run, **options,
            )  # fmt: skip
        else:
            summary = study_stiffness(robot, task, pose_set, **run, **options).summary()
    except KeyboardInterrupt:
        exit_interrupted(output or None)
    lines = summary.lines(report_gear_scale)
    if output:
        lines.append(f"  written: {output}")
    if as_json:
        echo_json({**summary.record(), "output": output})
        return
    for line in lines:
        click.echo(line)
