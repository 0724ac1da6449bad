# Thesis Fig. 5.4 (section 5.1.3): active against passive stiffness over the workspace.
#   rpmap stiffness control robots/planar_4rr.yaml --config configs/stiffness_fig5_4.yaml
#   rpmap stiffness control robots/planar_4rr.yaml --config configs/stiffness_fig5_4.yaml \
#       --task isotropic --condition-on active -o fig5_4_isotropic.h5
# From the thesis: 4 rotary drives on a square base of side 0.5 m, links 0.6 m
# (robots/planar_4rr.yaml), T_max 10 N·m, k_φ = 10³ N·m/rad, F_e = [4, 4] N, task 4.1.2.3 over a
# grid; the thesis reports mean k_a11 ≈ 113 N/m against mean k_p11 ≈ 5.48·10⁴ N/m, and with 10:1
# gears (same T, eq. 5.1.6) 1.13·10³ against 5.48·10⁶.
# With 4 drives and 2 DOF the equalities of task 4.1.2.3 (max-isotropic) are square: nothing is
# left to maximise and it equals `isotropic`; imposed on K_X including K_Xp it is infeasible with
# 10 N·m everywhere, imposed on K_Xa alone (--condition-on active) its k_a11 is small (mean |k_a11|
# 4.15 N/m over the 1 042 poses solved within T_max, 250 of 1 292 infeasible; 6.4 N/m without T_max). This config therefore runs `max-k11` (maximise k_11 under equilibrium and the
# torque limits only), which lands near the thesis's value; run both and compare.
# The grid is the robot file's workspace (x, y from −0.1 to 0.6 m, 36 × 36): the thesis's grid
# is not given. report_gear_scale prints the 10:1 gear means as the thesis computes them.
task: max-k11
load: "4,4"
report_gear_scale: 10
output: fig5_4_stiffness.h5
