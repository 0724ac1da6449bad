# Planar redundantly actuated robot: 3 rotary drives, point platform, 2 DOF (thesis 5.1.1, Fig. 2.3).
# From the thesis: drives 0.866 m apart (an equilateral triangle), both links 0.5 m.
# Assumed: the drives sit on a circle of radius 0.5 m around the origin at 90°, 210° and 330°;
# every crank on branch +1; drive limits of the 5.1.1 study (T_max 50 N m); no drive stiffness.
name: planar_3rr
description: 3 rotary drives, point platform (thesis 5.1.1)
platform:
  kind: point2d
drives:
  T_min: 1.0e-6
  T_max: 50
  k_phi: 0
legs:
  - {kind: rotary, base: [0.0, 0.5], l1: 0.5, l2: 0.5, branch: 1}
  - {kind: rotary, base: [-0.4330127, -0.25], l1: 0.5, l2: 0.5, branch: 1}
  - {kind: rotary, base: [0.4330127, -0.25], l1: 0.5, l2: 0.5, branch: 1}
workspace:
  x: [-0.4, 0.4, 41]
  y: [-0.4, 0.4, 41]
