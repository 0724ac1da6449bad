"""``rpmap stiffness``: evaluate K_Xa/K_Xp, solve the stiffness control tasks, estimate K_S."""

from __future__ import annotations

import click
import numpy as np

from rpmap.cli.common import echo_json, open_robot, parse_floats, robot_argument
from rpmap.cli.stiffness_control import control
from rpmap.cli.stiffness_poses import choose_poses, parse_gear_ratio, with_pose_options
from rpmap.errors import PoseError
from rpmap.limits import MAX_DIRECTIONS


@click.group()
def stiffness() -> None:
    """Active and passive workspace stiffness (thesis 4.1, 5.1).

    F_e is the load the environment exerts on the platform (N, N·m), J⁺ᵀ T = F_e; K_X = ∂F_e/∂X,
    so a restoring robot has a positive definite K_X. Drive forces T are N or N·m; with gears
    (--gear-ratio, or the robot file's gear_ratio) T, T_max and k_phi are motor quantities.
    """


@stiffness.command("eval")
@robot_argument
@with_pose_options
@click.option(
    "--forces",
    "forces_text",
    default=None,
    metavar="T1,…,Tn",
    help="Drive forces/torques T (N, N·m), held constant.",
)
@click.option(
    "--trajectory",
    "trajectory_file",
    default=None,
    metavar="RESULT.h5",
    type=click.Path(dir_okay=False),
    help="Instead of poses and --forces: every point of an rpmap trajectory result, with its T_a.",
)
@click.option(
    "--gear-ratio",
    "gear_text",
    metavar="I | I1,…,In",
    help="Gear ratio per drive (motor turns per output turn); default: the robot file's.",
)
@click.option(
    "--direction",
    "direction_texts",
    multiple=True,
    metavar="D1,…,Dm",
    help="Also K_S = dᵀK_X d/dᵀd along this direction; repeatable.",
)
@click.option(
    "--directions",
    "n_directions",
    type=click.IntRange(min=1, max=MAX_DIRECTIONS),
    default=None,
    help="Also K_S along N directions spread over the circle/sphere (min and max shown).",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON (a list, one object per pose).")
def eval_(
    robot_file,
    pose_texts,
    poses_file,
    grids,
    circle,
    forces_text,
    trajectory_file,
    gear_text,
    direction_texts,
    n_directions,
    as_json,
) -> None:
    """K_Xa (4.1.7a), K_Xp (4.1.8), K_X, eigenvalues and K_S at poses for given drive forces
    (or along a trajectory result, with the drive forces found there)."""
    from rpmap.io.trajectory import trajectory_drive_forces
    from rpmap.stiffness.study import stiffness_at_poses

    robot = open_robot(robot_file)
    if (forces_text is None) == (trajectory_file is None):
        raise PoseError("give exactly one of --forces and --trajectory")
    if trajectory_file is not None:
        poses, T = trajectory_drive_forces(trajectory_file, robot)
    else:
        poses = choose_poses(robot, pose_texts, poses_file, grids, circle).poses
        T = parse_floats(forces_text, "--forces", (robot.n,))
    records = stiffness_at_poses(
        robot,
        poses,
        T,
        gear_ratio=parse_gear_ratio(robot, gear_text),
        directions=[parse_floats(t, "--direction", (robot.m,)) for t in direction_texts],
        n_directions=n_directions,
    )
    if as_json:
        echo_json(records)
        return
    with np.printoptions(precision=6, linewidth=120):
        for rec in records:
            pairs = zip(rec["coordinates"], rec["pose"], strict=True)
            click.echo("pose " + ", ".join(f"{n}={v:g}" for n, v in pairs))
            if not rec["reachable"]:
                click.echo("  unreachable")
                continue
            click.echo(f"  F_e = J+^T T: {rec['F_e']}")
            for key in ("K_Xa", "K_Xp", "K_X"):
                click.echo(f"  {key}:\n  " + str(rec[key]).replace("\n", "\n  "))
            click.echo(
                f"  eigenvalues of K_X: {rec['eigenvalues']}  positive definite: "
                f"{rec['positive_definite']}"
            )
            if "K_S" in rec:
                click.echo(f"  K_S along the given directions: {rec['K_S']}")
            if "K_S_sampled" in rec:
                ks = rec["K_S_sampled"]["K_S"]
                click.echo(
                    f"  K_S over {ks.size} directions: min {ks.min():.6g}, max {ks.max():.6g}"
                )


stiffness.add_command(control)


@stiffness.command("estimate")
@click.argument("csv_file", metavar="READINGS.csv", type=click.Path(dir_okay=False))
@click.option(
    "--robot",
    "robot_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Take the coordinate names from this robot file (default: x, y).",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def estimate(csv_file, robot_file, as_json) -> None:
    """Directional stiffness from loads measured at two nearby poses (5.1.1) and its error (5.1.2).

    READINGS.csv: one row per reading; columns ``pose`` (a label, exactly two distinct; the first
    is pose A), the coordinates (``x``, ``y`` in m; angles as ``<name>_deg``) and the measured
    loads ``F_<coordinate>`` (N, N·m; a missing F_ column = not measured, allowed where the pose
    does not change). K_Sm = ΔFᵀΔX/ΔXᵀΔX, S_Ks = 2/ΔXᵀΔX · Σ|ΔX_i| S_Fi with S_Fi the mean of
    the two poses' sample standard deviations.
    """
    from rpmap.stiffness import read_force_measurements

    if robot_file:
        robot = open_robot(robot_file)
        est = read_force_measurements(csv_file, robot.coordinates, robot.angular)
    else:
        est = read_force_measurements(csv_file)
    if as_json:
        echo_json({k: getattr(est, k) for k in est.__dataclass_fields__})
        return
    with np.printoptions(precision=6):
        click.echo(
            f"poses {est.labels[0]} ({est.count_a} readings) -> {est.labels[1]} "
            f"({est.count_b} readings), coordinates {', '.join(est.coordinates)}"
        )
        click.echo(f"  delta X [m, rad]: {est.delta_X}")
        click.echo(f"  mean F at {est.labels[0]}: {est.mean_F_a}  sample std: {est.std_F_a}")
        click.echo(f"  mean F at {est.labels[1]}: {est.mean_F_b}  sample std: {est.std_F_b}")
        click.echo(f"  delta F: {est.delta_F}  S_F: {est.S_F}")
        click.echo(f"  K_Sm = {est.K_Sm:.6g} N/m (5.1.1), S_Ks = {est.S_Ks:.6g} N/m (5.1.2)")
