"""A work cycle's drive forces with one constant sign vector.

Samples the crosshead cycle ``configs/crosshead_cycle.yaml`` (a line accelerating from rest, a full
circle, a half circle decelerating to rest), adds the robot's own dynamics, finds every sign vector
that works along the whole cycle and the drive torques of the QP (4.2.9) with the chosen one.
Writes ``cycle_drive_forces.png``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from rpmap.forces.cycle import load_cycle
from rpmap.forces.trajectory import compute_trajectory
from rpmap.robot import load_robot
from rpmap.signs import sign_string

ROOT = Path(__file__).resolve().parents[2]
robot = load_robot(ROOT / "robots" / "crosshead.yaml")
cycle = load_cycle(ROOT / "configs" / "crosshead_cycle.yaml", robot.coordinates, robot.angular)
result = compute_trajectory(robot, cycle)

sign = int(result.sign_index[0])
print("sign vector used:", sign_string(sign, robot.n))
print(f"peak |T|: {abs(result.T_a).max():.3f} N m over {len(cycle.t)} points")

fig, ax = plt.subplots(figsize=(7, 3.5))
for i in range(robot.n):
    ax.plot(cycle.t, result.T_a[:, i], label=f"T{i + 1}")
ax.axhline(0, color="k", lw=0.5)
ax.set(xlabel="t [s]", ylabel="drive torque [N m]")
ax.set_title(f"crosshead cycle, sign vector {sign_string(sign, robot.n)}: no torque crosses 0")
ax.legend(ncol=4, fontsize="small")
fig.savefig("cycle_drive_forces.png", dpi=80, bbox_inches="tight")
