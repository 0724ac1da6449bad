# cogiro: CoGiRo, the suspended 8-cable parallel robot of LIRMM and Tecnalia (Lamaury, Gouttefarde
# et al., "Design and control of a redundant suspended cable-driven parallel robot", 2013).
# Numbers (exit points, platform attachment points, force_min 100 N, force_max 5000 N, mass,
# centre of mass, inertia about it) from the CASPR model library: repository darwinlau/CASPR,
# data/model_config/models/SCDM/spatial_manipulators/CoGiRo/CoGiRo_bodies.xml and
# CoGiRo_cables.xml, converted with `rpmap robot import caspr` (base frame = CASPR's; angles are
# rpmap's roll/pitch/yaw). The workspace grid (orientation fixed at 0) is our choice.
# Weight: 91.058 kg * 9.81 m/s^2 = 893.28 N at the centre of mass, i.e. the load at zero
# orientation F_e = (0, 0, -893.28 N, 11.61 N m, -30.37 N m, 0).
name: cogiro
platform:
  kind: spatial
  mass: 91.058
  com: [-0.034, -0.013, 0.264]
  inertia: [[36.598, -0.453, 3.012], [-0.453, 35.982, -1.539], [3.012, -1.539, 25.439]]
legs:
  - {kind: cable, base: [-7.1775, -5.4361, 5.3911], anchor: [0.5032, -0.4928, 0.0], T_min: 100.0, T_max: 5000.0}  # cable 1
  - {kind: cable, base: [-7.4594, -5.1504, 5.3999], anchor: [-0.5097, 0.3508, 0.9976], T_min: 100.0, T_max: 5000.0}  # cable 2
  - {kind: cable, base: [-7.3911, 5.194, 5.3976], anchor: [-0.5032, -0.27, 0.0], T_min: 100.0, T_max: 5000.0}  # cable 3
  - {kind: cable, base: [-7.1026, 5.4753, 5.4094], anchor: [0.496, 0.3561, 0.9996], T_min: 100.0, T_max: 5000.0}  # cable 4
  - {kind: cable, base: [7.2398, 5.3759, 5.4093], anchor: [-0.5032, 0.4928, 0.0], T_min: 100.0, T_max: 5000.0}  # cable 5
  - {kind: cable, base: [7.5208, 5.0851, 5.42], anchor: [0.4998, -0.3404, 0.9991], T_min: 100.0, T_max: 5000.0}  # cable 6
  - {kind: cable, base: [7.4461, -5.2539, 5.3874], anchor: [0.5021, 0.275, -0.0007], T_min: 100.0, T_max: 5000.0}  # cable 7
  - {kind: cable, base: [7.1608, -5.5342, 5.3973], anchor: [-0.5045, -0.3463, 0.9976], T_min: 100.0, T_max: 5000.0}  # cable 8
workspace:
  x: [-6.0, 6.0, 25]
  y: [-4.5, 4.5, 19]
  z: [0.5, 4.5, 9]
  roll_deg: [0, 0, 1]
  pitch_deg: [0, 0, 1]
  yaw_deg: [0, 0, 1]
