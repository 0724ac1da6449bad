# "Sliding delta": planar robot, 4 linear drives, bar-shaped platform, 3 DOF (thesis Fig. 5.16-5.17).
# The thesis gives no dimensions. Assumed: four parallel vertical guides (as in linear delta robots)
# at x = -0.35, -0.15, 0.15, 0.35 m, sliders above the platform; rods of 0.4 m to anchors at
# x = -0.1, -0.05, 0.05, 0.1 m on the platform bar.
name: sliding_delta
description: 4 parallel linear drives, bar platform (thesis Fig. 5.17)
platform:
  kind: planar
drives:
  T_min: 1.0e-6
  T_max: 200
  k_phi: 1.0e5
legs:
  - {kind: slider, base: [-0.35, 0.0], direction: [0, 1], length: 0.4, branch: 1, anchor: [-0.1, 0.0]}
  - {kind: slider, base: [-0.15, 0.0], direction: [0, 1], length: 0.4, branch: 1, anchor: [-0.05, 0.0]}
  - {kind: slider, base: [0.15, 0.0], direction: [0, 1], length: 0.4, branch: 1, anchor: [0.05, 0.0]}
  - {kind: slider, base: [0.35, 0.0], direction: [0, 1], length: 0.4, branch: 1, anchor: [0.1, 0.0]}
workspace:
  x: [-0.1, 0.1, 21]
  y: [-0.1, 0.1, 21]
  psi_deg: [-20, 20, 9]
