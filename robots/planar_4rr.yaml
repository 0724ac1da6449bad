# Planar redundantly actuated robot: 4 rotary drives, point platform, 2 DOF (thesis Fig. 4.1, 5.1.3).
# From the thesis: a square base of side 0.5 m, links 0.6 m, T_max 10 N m, k_phi 1e3 N m/rad.
# Assumed: drives at the square's corners (0,0), (0.5,0), (0.5,0.5), (0,0.5), counter-clockwise;
# every crank on branch +1; point masses of the links are not given (dynamics not used here).
name: planar_4rr
description: 4 rotary drives on a square, point platform (thesis Fig. 4.1)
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
  - {kind: rotary, base: [0.0, 0.5], l1: 0.6, l2: 0.6, branch: 1}
workspace:
  x: [-0.1, 0.6, 36]
  y: [-0.1, 0.6, 36]
