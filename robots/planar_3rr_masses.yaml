# planar_3rr with masses: the thesis's 3-drive planar robot (robots/planar_3rr.yaml, thesis 5.1.1,
# Fig. 2.3) with ASSUMED masses, for `rpmap simulate` (the thesis gives none): a 1 kg point
# platform, cranks and rods of 0.3 kg as slender 0.5 m links (inertia m l^2 / 12 = 0.00625 kg m^2
# about their centres). Geometry as in planar_3rr:
# From the thesis: drives 0.866 m apart (an equilateral triangle), both links 0.5 m.
# Assumed: the drives sit on a circle of radius 0.5 m around the origin at 90°, 210° and 330°;
# every crank on branch +1; drive limits of the 5.1.1 study (T_max 50 N m); no drive stiffness.
name: planar_3rr_masses
description: 3 rotary drives, point platform (thesis 5.1.1), assumed masses
platform:
  kind: point2d
  mass: 1.0
drives:
  T_min: 1.0e-6
  T_max: 50
  k_phi: 0
legs:
  - {kind: rotary, base: [0.0, 0.5], l1: 0.5, l2: 0.5, branch: 1,
     links: &links {crank: {mass: 0.3, inertia: 0.00625}, rod: {mass: 0.3, inertia: 0.00625}}}
  - {kind: rotary, base: [-0.4330127, -0.25], l1: 0.5, l2: 0.5, branch: 1, links: *links}
  - {kind: rotary, base: [0.4330127, -0.25], l1: 0.5, l2: 0.5, branch: 1, links: *links}
workspace:
  x: [-0.4, 0.4, 41]
  y: [-0.4, 0.4, 41]
