# "Sliding star": planar robot, 4 linear drives, square platform, 3 DOF (thesis Fig. 5.14-5.15, 5.18).
# The thesis gives no dimensions. Assumed: four guides along the half-axes +x, +y, -x, -y (a star),
# each starting 0.15 m from the centre, sliders moving outwards over a 0.6 m stroke; rods of 0.3 m
# to the corners of a square platform of side 0.1 m (corners at 45° to the guides).
name: sliding_star
description: 4 linear drives in a star, square platform (thesis Fig. 5.18)
platform:
  kind: planar
drives:
  T_min: 1.0e-6
  T_max: 200
  k_phi: 1.0e5
legs:
  - {kind: slider, base: [0.15, 0.0], direction: [1, 0], length: 0.3, branch: 1, stroke: [0.0, 0.6], anchor: [0.05, 0.05]}
  - {kind: slider, base: [0.0, 0.15], direction: [0, 1], length: 0.3, branch: 1, stroke: [0.0, 0.6], anchor: [-0.05, 0.05]}
  - {kind: slider, base: [-0.15, 0.0], direction: [-1, 0], length: 0.3, branch: 1, stroke: [0.0, 0.6], anchor: [-0.05, -0.05]}
  - {kind: slider, base: [0.0, -0.15], direction: [0, -1], length: 0.3, branch: 1, stroke: [0.0, 0.6], anchor: [0.05, -0.05]}
workspace:
  x: [-0.1, 0.1, 21]
  y: [-0.1, 0.1, 21]
  psi_deg: [-30, 30, 13]
