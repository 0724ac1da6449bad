"""Active stiffness at a pose: what drive forces alone give the platform.

At one pose of the four-drive point robot ``robots/planar_4rr.yaml``, the active stiffness
``K_Xa = Σ_k T_k ∂²Φ_k/∂X²`` (4.1.7a) of a set of drive torques, compared with the passive
``K_Xp = J⁺ᵀ K_Φ J⁺`` (4.1.8) of the drives' own stiffness, as the directional stiffness
``K_S(d) = dᵀKd`` over the directions d of the plane (4.1.33). The antagonistic torques
``T ∈ null(J⁺ᵀ)`` load nothing and change only K_Xa. Writes ``active_stiffness.png``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy.linalg import null_space

from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from rpmap.stiffness import active_stiffness, directional_stiffness, passive_stiffness

ROOT = Path(__file__).resolve().parents[2]
robot = load_robot(ROOT / "robots" / "planar_4rr.yaml")
kin = evaluate_kinematics(robot, np.array([[0.25, 0.3]]))  # m
J, H = kin.jacobian[0], kin.hessian[0]

internal = null_space(J.T)[:, 0]  # J⁺ᵀ T = 0: no load on the platform
T = 5.0 * internal / np.abs(internal).max()  # N m, largest |T| = 5
print("drive torques:", np.round(T, 3), "N m; J⁺ᵀT =", np.round(J.T @ T, 12))

K_a = active_stiffness(H[None], T[None])[0]  # N/m
K_p = passive_stiffness(J[None], np.array([leg.k_phi for leg in robot.legs]))[0]
angles = np.linspace(0, 2 * np.pi, 181)
d = np.column_stack([np.cos(angles), np.sin(angles)])
for name, K in (("active", K_a), ("passive", K_p)):
    print(f"{name}: eigenvalues {np.round(np.linalg.eigvalsh(K), 1)} N/m")

fig, axes = plt.subplots(1, 2, figsize=(8, 3.5))
for sign, style in ((1, "-"), (-1, "--")):
    k_s = directional_stiffness(sign * K_a, d)[0]
    axes[0].plot(np.degrees(angles), k_s, style, label=f"{'+' if sign > 0 else '−'}T")
axes[0].axhline(0, color="k", lw=0.5)
axes[0].set(xlabel="direction [deg]", ylabel="K_S [N/m]", title="active: ±T flips K_Xa")
axes[0].legend()
axes[1].plot(np.degrees(angles), directional_stiffness(K_p, d)[0])
axes[1].set(xlabel="direction [deg]", ylabel="K_S [N/m]", title="passive (k_phi = 10³ N m/rad)")
fig.tight_layout()
fig.savefig("active_stiffness.png", dpi=80, bbox_inches="tight")
