# "Octapod": spatial robot, 8 telescopic linear drives (UPS legs), 6 DOF (thesis Fig. 5.13, 5.19).
# The thesis gives no dimensions. Assumed: base joints on a circle of radius 0.5 m at z = 0, every
# 45°; platform joints on a circle of radius 0.2 m, leg k's joint turned by +30° (even k) or -30°
# (odd k) from its base joint; home pose 0.5 m above the base; strokes 0.3-0.9 m.
# Orientation: R = Rz(yaw) Ry(pitch) Rx(roll), angles in degrees in this file.
name: octapod
description: 8 telescopic drives, 6 DOF (thesis Fig. 5.19)
platform:
  kind: spatial
  mass: 5.0
  inertia: [[0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.1]]
drives:
  T_min: 1.0e-6
  T_max: 2000
  k_phi: 1.0e6
legs:
  - {kind: telescopic, base: [0.5, 0.0, 0.0], anchor: [0.173205080757, 0.1, 0.0], stroke: [0.3, 0.9]}
  - {kind: telescopic, base: [0.353553390593, 0.353553390593, 0.0], anchor: [0.193185165258, 0.051763809021, 0.0], stroke: [0.3, 0.9]}
  - {kind: telescopic, base: [0.0, 0.5, 0.0], anchor: [-0.1, 0.173205080757, 0.0], stroke: [0.3, 0.9]}
  - {kind: telescopic, base: [-0.353553390593, 0.353553390593, 0.0], anchor: [-0.051763809021, 0.193185165258, 0.0], stroke: [0.3, 0.9]}
  - {kind: telescopic, base: [-0.5, 0.0, 0.0], anchor: [-0.173205080757, -0.1, 0.0], stroke: [0.3, 0.9]}
  - {kind: telescopic, base: [-0.353553390593, -0.353553390593, 0.0], anchor: [-0.193185165258, -0.051763809021, 0.0], stroke: [0.3, 0.9]}
  - {kind: telescopic, base: [0.0, -0.5, 0.0], anchor: [0.1, -0.173205080757, 0.0], stroke: [0.3, 0.9]}
  - {kind: telescopic, base: [0.353553390593, -0.353553390593, 0.0], anchor: [0.051763809021, -0.193185165258, 0.0], stroke: [0.3, 0.9]}
workspace:
  x: [-0.1, 0.1, 5]
  y: [-0.1, 0.1, 5]
  z: [0.4, 0.6, 5]
  roll_deg: [-10, 10, 5]
  pitch_deg: [-10, 10, 5]
  yaw_deg: [-10, 10, 5]
