"""Drawing a robot's mechanism at a pose: drives (circles), links, platform. What is drawn of a
leg is its kind's (``Leg.drawing``); this module only draws it."""

from __future__ import annotations

import numpy as np

from rpmap.kinematics import evaluate_kinematics
from rpmap.plotting import new_figure
from rpmap.robot import Robot
from rpmap.robot.platform import platform_rotation


def draw_robot(robot: Robot, pose: np.ndarray, title: str | None = None):
    """A Figure of ``robot`` at ``pose`` ((m,) in m/rad). Unclosed legs are drawn dashed, red."""
    kin = evaluate_kinematics(robot, pose[None])
    phi = kin.phi[0]
    points = kin.points[0]
    dim = robot.platform.dim
    fig = new_figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d" if dim == 3 else None)
    for k, leg in enumerate(robot.legs):
        p = points[k]
        color = f"C{k % 10}"
        if kin.leg_reachable[0, k]:
            drawing = leg.drawing(phi[k], p)
            ax.plot(*drawing.chain.T, "-o", color=color, lw=2, ms=3)
            for guide in drawing.guides:
                ax.plot(*guide.T, "-.", color="0.5", lw=1)
        else:
            ax.plot(*np.array([leg.base, p]).T, "--", color="red", lw=1)
        ax.plot(*leg.base, "o", ms=12, mfc="none", mec=color, mew=2)
        ax.text(*leg.base, f"  {k + 1}", color=color)
    if robot.platform.has_orientation:
        R = platform_rotation(robot.platform, pose[None])[0]
        corners = pose[:dim] + robot.anchors @ R.T
        order = _polygon_order(robot.anchors, dim)
        outline = corners[order + order[:1]]
        ax.plot(*outline.T, "k-", lw=2.5)
    else:
        ax.plot(*pose[:dim], "ks", ms=8)
    file_pose = robot.to_file_units(pose)
    label = ", ".join(f"{n}={v:g}" for n, v in zip(robot.file_coordinate_names(), file_pose))
    ax.set_title(title or f"{robot.name}: {label}" + ("" if kin.reachable[0] else " (unreachable)"))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if dim == 3:
        ax.set_zlabel("z [m]")
        ax.set_box_aspect((1, 1, 1))
    else:
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
    return fig


def _polygon_order(anchors: np.ndarray, dim: int) -> list[int]:
    """Anchor indices sorted by angle around their centroid (a readable platform outline)."""
    centred = anchors[:, :2] - anchors[:, :2].mean(axis=0)
    return list(np.argsort(np.arctan2(centred[:, 1], centred[:, 0])))
