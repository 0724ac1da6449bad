# cubic_spatial: a fully constrained 8-cable spatial robot: exit points at the corners of a 1 m
# cube, a 0.12 x 0.06 x 0.03 m, 1 kg platform, tensions up to 80 N (IPAnema-like layout).
# Numbers from the CASPR model library: repository darwinlau/CASPR,
# data/model_config/models/SCDM/spatial_manipulators/Cubic_Spatial/Cubic_Spatial_bodies.xml and
# Cubic_Spatial_cables.xml, converted with `rpmap robot import caspr`: the base frame is CASPR's
# moved to the platform joint's parent location (0.12, 0.06, 0.03) m, so x, y, z are CASPR's
# q1..q3; CASPR's force_min 0 became T_min = 1e-6 N (rpmap needs T_min > 0). Grid: our choice.
name: cubic_spatial
platform:
  kind: spatial
  mass: 1.0
  com: [0.0, 0.0, 0.0]
  inertia: [[0.000375, 0.0, 0.0], [0.0, 0.001275, 0.0], [0.0, 0.0, 0.0015]]
legs:
  - {kind: cable, base: [-0.12, -0.06, -0.03], anchor: [-0.06, -0.03, -0.015], T_min: 1e-06, T_max: 80.0}  # cable 1
  - {kind: cable, base: [-0.12, -0.06, 0.97], anchor: [-0.06, -0.03, 0.015], T_min: 1e-06, T_max: 80.0}  # cable 2
  - {kind: cable, base: [-0.12, 0.94, -0.03], anchor: [-0.06, 0.03, -0.015], T_min: 1e-06, T_max: 80.0}  # cable 3
  - {kind: cable, base: [-0.12, 0.94, 0.97], anchor: [-0.06, 0.03, 0.015], T_min: 1e-06, T_max: 80.0}  # cable 4
  - {kind: cable, base: [0.88, -0.06, -0.03], anchor: [0.06, -0.03, -0.015], T_min: 1e-06, T_max: 80.0}  # cable 5
  - {kind: cable, base: [0.88, -0.06, 0.97], anchor: [0.06, -0.03, 0.015], T_min: 1e-06, T_max: 80.0}  # cable 6
  - {kind: cable, base: [0.88, 0.94, -0.03], anchor: [0.06, 0.03, -0.015], T_min: 1e-06, T_max: 80.0}  # cable 7
  - {kind: cable, base: [0.88, 0.94, 0.97], anchor: [0.06, 0.03, 0.015], T_min: 1e-06, T_max: 80.0}  # cable 8
workspace:
  x: [0.08, 0.68, 7]
  y: [0.14, 0.74, 7]
  z: [0.17, 0.77, 7]
  roll_deg: [-10, 10, 3]
  pitch_deg: [0, 0, 1]
  yaw_deg: [-10, 10, 3]
