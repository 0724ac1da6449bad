# kntu_planar: the KNTU planar cable-driven parallel robot, 4 cables on a 3-DOF platform
# (x, y, psi). Published geometry: R. Babaghasabha, M. A. Khosravi and H. D. Taghirad, "Adaptive
# control of KNTU planar cable-driven parallel robot with uncertainties in dynamic and kinematic
# parameters", Cable-Driven Parallel Robots, Mech. Mach. Sci. 32, 2015, pp. 145-159; numbers as in
# the CASPR model library (repository darwinlau/CASPR,
# data/model_config/models/SCDM/planar_manipulators/KNTU_planar/): exit points at (+-1.12,
# +-1.05) m, cables 1, 2 on the platform point (-0.15, 0) m and cables 3, 4 on (0.15, 0) m, a 5 kg
# platform with Izz 0.1 kg m^2, tensions 0.001..60 N. Grid: our choice, inside CASPR's joint range
# (x, y in [-1, 1] m).
name: kntu_planar
platform: {kind: planar, mass: 5.0, com: [0, 0], inertia: 0.1}
drives: {T_min: 0.001, T_max: 60}
legs:
  - {kind: cable, base: [-1.12, -1.05], anchor: [-0.15, 0.0]}  # cable 1
  - {kind: cable, base: [-1.12, 1.05], anchor: [-0.15, 0.0]}   # cable 2
  - {kind: cable, base: [1.12, -1.05], anchor: [0.15, 0.0]}    # cable 3
  - {kind: cable, base: [1.12, 1.05], anchor: [0.15, 0.0]}     # cable 4
workspace:
  x: [-0.8, 0.8, 17]
  y: [-0.8, 0.8, 17]
  psi_deg: [-30, 30, 7]
