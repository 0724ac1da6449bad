"""``rpmap kinematics``: Φ, J⁺ and the Hessians at given poses."""

from __future__ import annotations

import click
import numpy as np

from rpmap.cli.common import echo_json, open_robot, parse_pose, read_pose_csv, robot_argument
from rpmap.errors import PoseError
from rpmap.kinematics import evaluate_kinematics


@click.command()
@robot_argument
@click.option(
    "--pose",
    "pose_text",
    metavar="V1,V2,…",
    help="One pose in the file's units (m, deg), coordinate order, or name=value pairs.",
)
@click.option(
    "--poses",
    "poses_file",
    metavar="FILE.csv",
    type=click.Path(dir_okay=False),
    help="Many poses: a CSV whose header names the coordinates (x, y, psi_deg, …).",
)
@click.option(
    "--json", "as_json", is_flag=True, help="Print JSON (one object, or a list for --poses)."
)
def kinematics(
    robot_file: str, pose_text: str | None, poses_file: str | None, as_json: bool
) -> None:
    """Inverse kinematics at poses: reachable, Φ, J⁺ (n rows × m columns) and Hessians.

    Poses are read in the file's units (m, deg). J⁺ and the Hessians are given per radian for
    angular coordinates (the JSON's "units" says so); Φ is in rad (rotary) or m (linear).
    """
    robot = open_robot(robot_file)
    if (pose_text is None) == (poses_file is None):
        raise PoseError("give exactly one of --pose and --poses")
    if pose_text is not None:
        poses = parse_pose(robot, pose_text)[None]
    elif poses_file is not None:
        poses = read_pose_csv(robot, poses_file)
    kin = evaluate_kinematics(robot, poses)
    failing = kin.first_failing_leg()
    units = {
        "pose": list(robot.coordinate_units),
        "phi": list(robot.drive_units),
        "jacobian": f"d(phi_k)/d(X_j): phi in {'/'.join(sorted(set(robot.drive_units)))}, X in m or rad",
        "hessian": "d2(phi_k)/d(X_i)d(X_j), X in m or rad",
    }
    records = []
    for i in range(len(poses)):
        records.append(
            {
                "coordinates": list(robot.coordinates),
                "pose": poses[i],
                "units": units,
                "reachable": bool(kin.reachable[i]),
                "failing_leg": None if failing[i] < 0 else int(failing[i]),
                "conditioning": float(kin.conditioning[i]),
                "phi": kin.phi[i],
                "jacobian": kin.jacobian[i],
                "hessian": kin.hessians[i],
            }
        )
    if as_json:
        echo_json(records[0] if pose_text is not None else records)
        return
    with np.printoptions(precision=6, suppress=False, linewidth=120):
        for rec in records:
            pose_file = robot.to_file_units(rec["pose"])
            click.echo(
                "pose "
                + ", ".join(f"{n}={v:g}" for n, v in zip(robot.file_coordinate_names(), pose_file))
            )
            if not rec["reachable"]:
                click.echo(f"  unreachable: leg {rec['failing_leg']} does not close")
                continue
            click.echo(f"  conditioning (sigma_min/sigma_max of J+): {rec['conditioning']:.4g}")
            click.echo(f"  phi [{', '.join(robot.drive_units)}]: {rec['phi']}")
            click.echo(
                f"  J+ = dphi/dX (rows: drives; columns: {', '.join(robot.coordinates)}; per m or rad):"
            )
            click.echo("  " + str(rec["jacobian"]).replace("\n", "\n  "))
            for k in range(robot.n):
                click.echo(f"  Hessian of phi_{k}:")
                click.echo("  " + str(rec["hessian"][k]).replace("\n", "\n  "))
