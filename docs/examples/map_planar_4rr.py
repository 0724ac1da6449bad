"""Map a shipped robot and plot its anti-backlash areas.

Tests the four-drive point robot ``robots/planar_4rr.yaml`` on a grid with the nullspace engine and
draws where two sign vectors keep every drive's backlash closed (thesis Fig. 5.10): ``+-+-`` is
good at every tested pose, ``+++-`` on half of them. Writes ``map_planar_4rr.png``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rpmap.feasibility import DriveBounds, make_engine
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.signs import sign_index

ROOT = Path(__file__).resolve().parents[2]  # the repository
robot = load_robot(ROOT / "robots" / "planar_4rr.yaml")
x = np.linspace(-0.1, 0.6, 71)  # m
y = np.linspace(-0.1, 0.6, 71)
X, Y = np.meshgrid(x, y, indexing="ij")
poses = np.column_stack([X.ravel(), Y.ravel()])

kin = evaluate_kinematics(robot, poses, hessians=False)
tested = kin.reachable & (kin.conditioning > 1e-3)  # reachable and not singular
result = make_engine("nullspace").test(kin.jacobian[tested], DriveBounds(robot.T_min, robot.T_max))

fig, axes = plt.subplots(1, 2, figsize=(8, 4), sharey=True)
colours = matplotlib.colors.ListedColormap(["#dddddd", "white", "#4c72b0"])
bases = np.array([leg.base for leg in robot.legs])
for ax, signs in zip(axes, ([1, -1, 1, -1], [1, 1, 1, -1])):
    text = "".join("+" if s > 0 else "-" for s in signs)
    good = np.zeros(len(poses), bool)
    good[tested] = result.good[:, sign_index(signs)]
    print(f"{text} is good at {good.sum()} of {tested.sum()} tested poses")
    shade = np.where(tested, np.where(good, 2, 1), 0).reshape(X.shape)
    ax.pcolormesh(x, y, shade.T, cmap=colours, vmin=0, vmax=2)
    ax.plot(bases[:, 0], bases[:, 1], "ko")
    ax.set(xlabel="x [m]", title=f"{text}: {good.sum() / tested.sum():.0%} of tested poses")
    ax.set_aspect("equal")
axes[0].set_ylabel("y [m]")
fig.suptitle("planar_4rr: good (blue), not good (white), not tested (grey)")
fig.savefig("map_planar_4rr.png", dpi=80, bbox_inches="tight")
