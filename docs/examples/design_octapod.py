"""Before and after a design search: the octapod's payload margin, shipped and found geometry.

``designs/octapod.yaml`` frees the platform anchor radius r, the twist and the home height h of
``robots/octapod.yaml`` (with an anti-backlash reserve T_min = 100 N) and asks for the required
workspace (x, y ±0.15 m, z 0.4–0.6 m, roll, pitch, yaw ±20°) to be reachable, covered by one sign
vector and to carry a box of loads (±50 N, ±5 N m) with margin. The found geometry is the one
``rpmap design designs/octapod.yaml -o octapod.design.h5 --seed 1 --maxiter 6 --popsize 6 -j 2``
reports. For both, the design's figures on the required grid, and the capacity margin of the sign
vector both keep, ``+--++--+``, over x, y at z = 0.4 m, roll = pitch = yaw = 20° (the slice of
both geometries' smallest margin), on one colour scale. Writes ``design_octapod.png``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import rpmap
from rpmap.capacity import LoadSet, evaluate_capacity
from rpmap.signs import parse_sign, sign_vector

ROOT = Path(__file__).resolve().parents[2]
spec = rpmap.load_design(ROOT / "designs" / "octapod.yaml")  # variables r (m), twist (deg), h (m)
geometries = {
    "shipped": np.array([0.2, 30.0, 0.5]),
    "found (seed 1)": np.array([0.16133567491945525, 49.73885397301073, 0.4127165578584337]),
}
sign = parse_sign("+--++--+", 8)
load = LoadSet(box=np.array([50.0, 50, 50, 5, 5, 5]))  # N, N m
x = np.linspace(-0.15, 0.15, 31)  # m
y = np.linspace(-0.15, 0.15, 31)
X, Y = np.meshgrid(x, y, indexing="ij")
tilt = np.radians(20.0)
poses = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, 0.4), *[np.full(X.size, tilt)] * 3])

margins, titles = {}, {}
for name, values in geometries.items():
    figures = rpmap.evaluate_design(spec, values)  # on the required grid: coverage, payload
    coverage, payload = figures.objectives
    reachable, _ = figures.constraints
    print(
        f"{name}: r, twist, h = {values.round(4).tolist()}: coverage {coverage:.1%}, "
        f"payload {payload:.4g}, reachable {reachable:.1%}"
    )
    robot = spec.robot(values)
    kin = rpmap.evaluate_kinematics(robot, poses, hessians=False)
    margin = np.full(len(poses), np.nan)
    capacity = evaluate_capacity(
        kin.jacobian[kin.reachable], sign_vector(sign, 8)[None], robot.T_min, robot.T_max, load
    )
    margin[kin.reachable] = capacity.margin[:, 0]  # weighted ‖F‖ (N, N m)
    margins[name] = margin.reshape(X.shape)
    titles[name] = (
        f"{name}: r = {values[0]:.3g} m, twist {values[1]:.3g}°, h = {values[2]:.3g} m\n"
        f"required grid: {reachable:.1%} reachable, payload "
        + (f"{payload:.0f}" if np.isfinite(payload) else "none (unreachable poses)")
        + f"\nthis slice: min margin {np.nanmin(margin):.0f}"
    )

top = max(np.nanmax(m) for m in margins.values())
fig, axes = plt.subplots(1, 2, figsize=(9, 4.2), sharey=True, layout="constrained")
for ax, (name, margin) in zip(axes, margins.items(), strict=True):
    mesh = ax.pcolormesh(x, y, margin.T, cmap="viridis", vmin=0, vmax=top)
    ax.set(xlabel="x [m]", title=titles[name])
    ax.title.set_fontsize("small")
    ax.set_aspect("equal")
axes[0].set_ylabel("y [m]")
fig.colorbar(mesh, ax=axes, label="capacity margin of +--++--+ (weighted, N and N m)")
fig.suptitle("octapod: z = 0.4 m, roll = pitch = yaw = 20°, loads ±50 N, ±5 N m", fontsize="medium")
fig.savefig("design_octapod.png", dpi=80)
