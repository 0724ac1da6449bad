# The design file designs/octapod.yaml at the shipped geometry of robots/octapod.yaml (r = 0.2 m,
# twist 30 deg, h = 0.5 m), with its reserve T_min = 100 N and its required grid: the "before" of
# docs/guide/design.md. Written by (then the name changed from octapod_design):
#   python -c "import numpy as np, rpmap; print(rpmap.load_design('designs/octapod.yaml').robot_yaml(np.array([0.2, 30, 0.5])), end='')"
name: octapod_before
description: 8 telescopic drives, 6 DOF; anchor radius, twist, home height free (rpmap design)
platform:
  kind: spatial
  mass: 5.0
  inertia:
  - [0.05, 0, 0]
  - [0, 0.05, 0]
  - [0, 0, 0.1]
drives: {T_min: 100, T_max: 2000, k_phi: 1.0e6}
legs:
- kind: telescopic
  base: [0.5, 0, 0.0]
  anchor: [0.17320508075688776, 0.09999999999999999, 0]
  stroke: [0.3, 0.9]
- kind: telescopic
  base: [0.353553390593, 0.353553390593, 0.0]
  anchor: [0.19318516525781368, 0.05176380902050416, 0]
  stroke: [0.3, 0.9]
- kind: telescopic
  base: [3.06161699787e-17, 0.5, 0.0]
  anchor: [-0.09999999999999996, 0.17320508075688776, 0]
  stroke: [0.3, 0.9]
- kind: telescopic
  base: [-0.353553390593, 0.353553390593, 0.0]
  anchor: [-0.051763809020504176, 0.19318516525781368, 0]
  stroke: [0.3, 0.9]
- kind: telescopic
  base: [-0.5, 6.12323399574e-17, 0.0]
  anchor: [-0.17320508075688779, -0.09999999999999995, 0]
  stroke: [0.3, 0.9]
- kind: telescopic
  base: [-0.353553390593, -0.353553390593, 0.0]
  anchor: [-0.19318516525781368, -0.05176380902050416, 0]
  stroke: [0.3, 0.9]
- kind: telescopic
  base: [-9.18485099361e-17, -0.5, 0.0]
  anchor: [0.10000000000000003, -0.17320508075688773, 0]
  stroke: [0.3, 0.9]
- kind: telescopic
  base: [0.353553390593, -0.353553390593, 0.0]
  anchor: [0.051763809020504065, -0.1931851652578137, 0]
  stroke: [0.3, 0.9]
workspace:
  x: [-0.15, 0.15, 3]
  y: [-0.15, 0.15, 3]
  z: [0.4, 0.6, 3]
  roll_deg: [-20, 20, 3]
  pitch_deg: [-20, 20, 3]
  yaw_deg: [-20, 20, 3]
