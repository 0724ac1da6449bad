# rpmap design: the octapod (robots/octapod.yaml) with one platform anchor radius r, one twist
# (leg k's platform joint turned by +twist for even k, -twist for odd k from its base joint) and
# the home height h (the base plane is h below the required workspace's centre, z = 0.5 m), shared
# by the eight legs through expressions. Objectives: the share of the required workspace where one
# sign vector keeps backlash closed (anti-backlash reserve T_min = 100 N, 5 % of T_max), and the
# payload: the least capacity margin of the best single sign vector for a box of loads.
#   rpmap design designs/octapod.yaml -o octapod.design.h5 --seed 1 --maxiter 6 --popsize 6 -j 2
robot:
  name: octapod_design
  description: 8 telescopic drives, 6 DOF; anchor radius, twist, home height free (rpmap design)
  platform:
    kind: spatial
    mass: 5.0
    inertia: [[0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.1]]
  drives: {T_min: 100, T_max: 2000, k_phi: 1.0e6}
  legs:
    - {kind: telescopic, base: [0.5, 0, "${0.5 - h}"], anchor: ["${r * cos(pi/4*0 + twist*pi/180)}", "${r * sin(pi/4*0 + twist*pi/180)}", 0], stroke: [0.3, 0.9]}
    - {kind: telescopic, base: [0.353553390593, 0.353553390593, "${0.5 - h}"], anchor: ["${r * cos(pi/4*1 - twist*pi/180)}", "${r * sin(pi/4*1 - twist*pi/180)}", 0], stroke: [0.3, 0.9]}
    - {kind: telescopic, base: [3.06161699787e-17, 0.5, "${0.5 - h}"], anchor: ["${r * cos(pi/4*2 + twist*pi/180)}", "${r * sin(pi/4*2 + twist*pi/180)}", 0], stroke: [0.3, 0.9]}
    - {kind: telescopic, base: [-0.353553390593, 0.353553390593, "${0.5 - h}"], anchor: ["${r * cos(pi/4*3 - twist*pi/180)}", "${r * sin(pi/4*3 - twist*pi/180)}", 0], stroke: [0.3, 0.9]}
    - {kind: telescopic, base: [-0.5, 6.12323399574e-17, "${0.5 - h}"], anchor: ["${r * cos(pi/4*4 + twist*pi/180)}", "${r * sin(pi/4*4 + twist*pi/180)}", 0], stroke: [0.3, 0.9]}
    - {kind: telescopic, base: [-0.353553390593, -0.353553390593, "${0.5 - h}"], anchor: ["${r * cos(pi/4*5 - twist*pi/180)}", "${r * sin(pi/4*5 - twist*pi/180)}", 0], stroke: [0.3, 0.9]}
    - {kind: telescopic, base: [-9.18485099361e-17, -0.5, "${0.5 - h}"], anchor: ["${r * cos(pi/4*6 + twist*pi/180)}", "${r * sin(pi/4*6 + twist*pi/180)}", 0], stroke: [0.3, 0.9]}
    - {kind: telescopic, base: [0.353553390593, -0.353553390593, "${0.5 - h}"], anchor: ["${r * cos(pi/4*7 - twist*pi/180)}", "${r * sin(pi/4*7 - twist*pi/180)}", 0], stroke: [0.3, 0.9]}
variables:
  r: [0.1, 0.4]        # m, platform anchor radius (shipped: 0.2)
  twist: [0, 60]       # deg (shipped: 30)
  h: [0.35, 0.75]      # m, home height above the base (shipped: 0.5)
workspace:
  x: [-0.15, 0.15, 3]
  y: [-0.15, 0.15, 3]
  z: [0.4, 0.6, 3]
  roll_deg: [-20, 20, 3]
  pitch_deg: [-20, 20, 3]
  yaw_deg: [-20, 20, 3]
objectives:
  - coverage
  - payload: {box: [50, 50, 50, 5, 5, 5]}
constraints: {reachable: 1.0, nonsingular: 1.0}
coarse: 2
