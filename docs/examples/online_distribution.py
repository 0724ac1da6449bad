"""Online force distribution: the drive forces at every control period.

The octapod ``robots/octapod.yaml`` (8 drives, 6 DOF) carries a load that turns about the vertical
while it moves along a small circle. At each control period the sign scheduler gives a good sign
vector for the pose and load, and the force distributor solves the QP (4.2.9)
``min TᵀT, J⁺ᵀT = F_X, T_min ≤ D(s)T ≤ T_max`` exactly, warm-started from the previous period.
Writes ``online_distribution.png``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import time

import matplotlib.pyplot as plt
import numpy as np

from rpmap.control import ForceDistributor, SignScheduler
from rpmap.robot import load_robot
from rpmap.signs import sign_string

ROOT = Path(__file__).resolve().parents[2]
robot = load_robot(ROOT / "robots" / "octapod.yaml")
t = np.linspace(0.0, 2.0, 401)  # s, a 5 ms control period
phase = 2 * np.pi * t / 2.0
X = np.column_stack(
    [0.02 * np.cos(phase), 0.02 * np.sin(phase), np.full_like(t, 0.5), 0 * t, 0 * t, 0 * t]
)  # m, rad
F_X = np.column_stack(
    [10 * np.cos(phase), 10 * np.sin(phase), np.full_like(t, -50), 0 * t, 0 * t, 2 * np.sin(phase)]
)  # N, N m

k = SignScheduler(robot).sign_at(X[0], F_X[0])
distributor = ForceDistributor(robot, k)
distributor.distribute(F_X[0], pose=X[0])  # the first call loads the compiled kernel
start = time.perf_counter()
T = np.array([distributor.distribute(F, pose=pose).T for pose, F in zip(X, F_X)])  # N
elapsed = (time.perf_counter() - start) / len(t)
print(f"sign vector {sign_string(k, robot.n)}; {1e6 * elapsed:.0f} µs per control period")
assert np.all(np.sign(T) == np.sign(distributor.sign)), "every drive keeps its sign"

fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(t, T)
ax.axhline(0, color="k", lw=0.5)
ax.set(xlabel="t [s]", ylabel="drive force [N]")
ax.set_title(f"octapod: 8 drive forces, sign vector {sign_string(k, robot.n)}")
fig.savefig("online_distribution.png", dpi=80, bbox_inches="tight")
