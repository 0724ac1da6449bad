"""Capacity margins: how much load each pose carries without backlash.

For every pose of a grid of ``robots/planar_4rr.yaml`` and every sign vector, the capacity margin
is the distance from the required load F = [4, 4] N to the boundary of the loads the drives
produce with those signs within their limits (T_min … T_max = 10 N m). The best sign vector's
margin is the backlash-free payload; it is negative where no sign vector carries F.
Writes ``capacity_margins.png``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rpmap.capacity import evaluate_capacity
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.signs import sign_matrix, sign_string

ROOT = Path(__file__).resolve().parents[2]
robot = load_robot(ROOT / "robots" / "planar_4rr.yaml")
x = np.linspace(0.0, 0.5, 51)  # m
y = np.linspace(0.0, 0.5, 51)
X, Y = np.meshgrid(x, y, indexing="ij")
poses = np.column_stack([X.ravel(), Y.ravel()])

kin = evaluate_kinematics(robot, poses, hessians=False)
tested = kin.reachable & (kin.conditioning > 1e-3)
capacity = evaluate_capacity(
    kin.jacobian[tested], sign_matrix(robot.n), robot.T_min, robot.T_max, load=[4.0, 4.0]
)
best = np.full(len(poses), np.nan)
best[tested] = capacity.best_margin  # N
winners, counts = np.unique(capacity.best_sign, return_counts=True)
print("most often best:", sign_string(winners[counts.argmax()], robot.n))
print(f"margin: {np.nanmin(best):.2f} … {np.nanmax(best):.2f} N")

fig, ax = plt.subplots(figsize=(5, 4))
mesh = ax.pcolormesh(x, y, best.reshape(X.shape).T, cmap="viridis")
fig.colorbar(mesh, ax=ax, label="best capacity margin [N]")
ax.set(xlabel="x [m]", ylabel="y [m]", title="planar_4rr: payload margin for F = [4, 4] N")
ax.set_aspect("equal")
fig.savefig("capacity_margins.png", dpi=80, bbox_inches="tight")
