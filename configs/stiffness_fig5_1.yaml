# Thesis Fig. 5.1 (section 5.1.1): maximised directional stiffness along a circle, task 4.1.2.4.
#   rpmap stiffness control robots/planar_3rr.yaml --config configs/stiffness_fig5_1.yaml
# From the thesis: 3 rotary drives 0.866 m apart, both links 0.5 m (robots/planar_3rr.yaml),
# T_max 50 N·m, K_Φ = 0, a circle of radius 0.1 m inside the workspace, a 50 N load normal to the
# circle, K_S maximised along the normal. Our choices (not in the thesis): the circle's centre is
# the centre of the drive triangle (the origin); the robot presses outward, i.e. the environment's
# load on the platform is F_e = −50 N × the outward normal; 72 positions (every 5°).
# Output: /result/objective = the maximised K_S at each position; /directional/K_S (72 × 72) =
# K_S of that solution's K_X along every direction (the surface of Fig. 5.1 over position ×
# direction, the maximised value on its diagonal-like ridge where direction = normal).
# For the other reading of the figure (K_S maximised separately along each direction) replace
# `directions: 72` by `sweep: 72` (one LP per position and direction).
task: max-directional
circle: "0,0,0.1,72"
circle_load: -50
normal_to_circle: true
directions: 72
k_phi: "0"
T_max: "50"
output: fig5_1_stiffness.h5
