# "Crosshead": planar robot, 4 rotary drives, square platform, 3 DOF (thesis Fig. 2.2, 5.2, 5.11-5.12).
# The thesis gives no dimensions. Assumed: drives at the corners of a 0.6 m square, a square
# platform of side 0.1 m whose corners are joined to the nearest drive, cranks 0.3 m, rods 0.35 m,
# every crank on branch +1; link masses of a light laboratory model (for the cycle dynamics).
name: crosshead
description: 4 rotary drives, square platform (thesis Fig. 2.2)
platform:
  kind: planar
  mass: 1.0
  inertia: 0.0017
drives:
  T_min: 1.0e-6
  T_max: 20
  k_phi: 1000
legs:
  - kind: rotary
    base: [0.0, 0.0]
    anchor: [-0.05, -0.05]
    l1: 0.3
    l2: 0.35
    links: &links {crank: {mass: 0.3, inertia: 0.00225}, rod: {mass: 0.3, inertia: 0.00306}}
  - {kind: rotary, base: [0.6, 0.0], anchor: [0.05, -0.05], l1: 0.3, l2: 0.35, links: *links}
  - {kind: rotary, base: [0.6, 0.6], anchor: [0.05, 0.05], l1: 0.3, l2: 0.35, links: *links}
  - {kind: rotary, base: [0.0, 0.6], anchor: [-0.05, 0.05], l1: 0.3, l2: 0.35, links: *links}
workspace:
  x: [0.1, 0.5, 41]
  y: [0.1, 0.5, 41]
  psi_deg: [-180, 180, 37]
