# rus8: a redundantly actuated spatial robot with 8 rotary drives (RUS legs) on 6 DOF.
# ASSUMED geometry (no publication): drives on a base circle of radius 0.4 m every 45 deg, each
# turning a 0.15 m crank about the circle's tangent (zero direction: radially outwards), 0.45 m
# rods on spherical joints to platform points on a 0.2 m circle, offset +-15 deg alternately;
# home pose z = 0.4 m. Masses and inertias are assumed round numbers.
name: rus8
platform:
  kind: spatial
  mass: 2.0
  com: [0, 0, 0]
  inertia: [[0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.04]]
drives: {T_min: 0.01, T_max: 20}
legs:
  - {kind: rotary3d, base: [0.4, 0, 0], anchor: [0.193185, 0.0517638, 0], axis: [-0, 1, 0], zero: [1, 0, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
  - {kind: rotary3d, base: [0.282843, 0.282843, 0], anchor: [0.173205, 0.1, 0], axis: [-0.707107, 0.707107, 0], zero: [0.707107, 0.707107, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
  - {kind: rotary3d, base: [2.44929e-17, 0.4, 0], anchor: [-0.0517638, 0.193185, 0], axis: [-1, 6.12323e-17, 0], zero: [6.12323e-17, 1, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
  - {kind: rotary3d, base: [-0.282843, 0.282843, 0], anchor: [-0.1, 0.173205, 0], axis: [-0.707107, -0.707107, 0], zero: [-0.707107, 0.707107, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
  - {kind: rotary3d, base: [-0.4, 4.89859e-17, 0], anchor: [-0.193185, -0.0517638, 0], axis: [-1.22465e-16, -1, 0], zero: [-1, 1.22465e-16, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
  - {kind: rotary3d, base: [-0.282843, -0.282843, 0], anchor: [-0.173205, -0.1, 0], axis: [0.707107, -0.707107, 0], zero: [-0.707107, -0.707107, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
  - {kind: rotary3d, base: [-7.34788e-17, -0.4, 0], anchor: [0.0517638, -0.193185, 0], axis: [1, -1.83697e-16, 0], zero: [-1.83697e-16, -1, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
  - {kind: rotary3d, base: [0.282843, -0.282843, 0], anchor: [0.1, -0.173205, 0], axis: [0.707107, 0.707107, 0], zero: [0.707107, -0.707107, 0], l1: 0.15, l2: 0.45, branch: 1,
     links: {crank: {mass: 0.3, inertia: 0.0006}, rod: {mass: 0.2, inertia: 0.0034}}}
workspace:
  x: [-0.05, 0.05, 3]
  y: [-0.05, 0.05, 3]
  z: [0.35, 0.45, 3]
  roll_deg: [-5, 5, 3]
  pitch_deg: [-5, 5, 3]
  yaw_deg: [-5, 5, 3]
