# planar_4rr.yaml without its 4th drive (thesis Fig. 5.9): 3 rotary drives, point platform, 2 DOF.
# Same assumptions as planar_4rr.yaml; same default grid, so the two maps compare pose by pose.
name: planar_3rr_of_4rr
description: planar_4rr without drive 4 (thesis Fig. 5.9)
platform:
  kind: point2d
drives:
  T_min: 1.0e-6
  T_max: 10
  k_phi: 1000
legs:
  - {kind: rotary, base: [0.0, 0.0], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.5, 0.0], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.5, 0.5], l1: 0.6, l2: 0.6, branch: 1}
workspace:
  x: [-0.1, 0.6, 36]
  y: [-0.1, 0.6, 36]
