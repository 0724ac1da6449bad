"""The pose and gear options shared by ``rpmap stiffness eval`` and ``rpmap stiffness control``."""

from __future__ import annotations

import click
import numpy as np

from rpmap.cli.common import parse_floats, parse_pose, read_pose_csv
from rpmap.errors import PoseError
from rpmap.robot import Robot

pose_options = [
    click.option(
        "--pose",
        "pose_texts",
        multiple=True,
        metavar="V1,V2,…",
        help="A pose in file units (m, deg), coordinate order or name=value; repeatable.",
    ),
    click.option(
        "--poses",
        "poses_file",
        type=click.Path(dir_okay=False),
        metavar="FILE.csv",
        help="Poses from a CSV whose header names the coordinates (x, y, psi_deg …).",
    ),
    click.option(
        "--grid",
        "grids",
        multiple=True,
        metavar="NAME=LO:HI:NUM",
        help="Override one workspace grid axis (deg for angles); repeatable.",
    ),
    click.option(
        "--circle",
        metavar="CX,CY,R,N",
        help="N poses on a circle (m) of a point2d robot, counter-clockwise from +x.",
    ),
]


def with_pose_options(f):
    """Decorate a command with :data:`pose_options`."""
    for option in reversed(pose_options):
        f = option(f)
    return f


def choose_poses(robot: Robot, pose_texts, poses_file, grids, circle):
    """The :class:`rpmap.stiffness.study.PoseSet` of the pose options (default: the grid)."""
    from rpmap.stiffness.study import circle_poses, grid_poses, listed_poses

    given = sum([bool(pose_texts), poses_file is not None, circle is not None])
    if given > 1:
        raise PoseError(
            "give at most one of --pose, --poses, --circle (default: the workspace grid)"
        )
    if pose_texts:
        return listed_poses(np.stack([parse_pose(robot, t) for t in pose_texts]))
    if poses_file is not None:
        return listed_poses(read_pose_csv(robot, poses_file))
    if circle is not None:
        return circle_poses(robot, parse_floats(circle, "--circle", (4,)), circle)
    return grid_poses(robot, grids)


def parse_gear_ratio(robot: Robot, text: str | None) -> np.ndarray | None:
    """--gear-ratio I or I1,…,In; default: the robot file's gear_ratio (None when all are 1)."""
    if text is not None:
        g = parse_floats(text, "--gear-ratio")
        if g.size not in (1, robot.n):
            raise PoseError(f"--gear-ratio {text!r}: give 1 or {robot.n} ratios")
        return np.broadcast_to(g, (robot.n,)).copy()
    g = robot.gear_ratio
    return None if np.all(g == 1.0) else g
