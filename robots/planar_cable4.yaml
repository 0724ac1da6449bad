# planar_cable4: a planar cable robot, 4 cables on a 3-DOF platform (x, y, psi).
# ASSUMED geometry (no publication): exit points at the corners of a 2 m x 1.5 m frame, a
# 0.2 m x 0.1 m platform whose corners take the cable of the nearest frame corner (no crossing),
# 2 kg; tensions 1..500 N.
name: planar_cable4
platform: {kind: planar, mass: 2.0, com: [0, 0], inertia: 0.0083}
drives: {T_min: 1.0, T_max: 500}
legs:
  - {kind: cable, base: [0.0, 0.0], anchor: [-0.1, -0.05]}
  - {kind: cable, base: [2.0, 0.0], anchor: [0.1, -0.05]}
  - {kind: cable, base: [2.0, 1.5], anchor: [0.1, 0.05]}
  - {kind: cable, base: [0.0, 1.5], anchor: [-0.1, 0.05]}
workspace:
  x: [0.2, 1.8, 17]
  y: [0.15, 1.35, 13]
  psi_deg: [-20, 20, 5]
