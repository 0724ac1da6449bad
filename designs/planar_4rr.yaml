# rpmap design: the planar 4RR robot (robots/planar_4rr.yaml) with the side of its square base and
# its link lengths (crank l1, rod l2, shared by the four legs) free, maximising the share of a
# required disc (centre of the shipped square, radius 0.35 m: the shipped workspace grid's
# inscribed disc) where ONE sign vector keeps backlash closed with an anti-backlash reserve of
# T_min = 2 N m (20 % of T_max) on every drive. The base square stays centred on the disc.
#   rpmap design designs/planar_4rr.yaml -o planar_4rr.design.h5 --seed 1 --maxiter 8 \
#     --best-yaml planar_4rr.best.yaml
robot:
  name: planar_4rr_design
  description: 4 rotary drives on a square of side a, links l1, l2 (rpmap design)
  platform: {kind: point2d}
  drives: {T_min: 2, T_max: 10, k_phi: 1000}
  legs:
    - {kind: rotary, base: ["${0.25 - a/2}", "${0.25 - a/2}"], l1: "${l1}", l2: "${l2}", branch: 1}
    - {kind: rotary, base: ["${0.25 + a/2}", "${0.25 - a/2}"], l1: "${l1}", l2: "${l2}", branch: 1}
    - {kind: rotary, base: ["${0.25 + a/2}", "${0.25 + a/2}"], l1: "${l1}", l2: "${l2}", branch: 1}
    - {kind: rotary, base: ["${0.25 - a/2}", "${0.25 + a/2}"], l1: "${l1}", l2: "${l2}", branch: 1}
variables:
  a: [0.2, 1.0]     # m, side of the base square (shipped: 0.5)
  l1: [0.3, 0.9]    # m, crank (shipped: 0.6)
  l2: [0.3, 0.9]    # m, rod (shipped: 0.6)
workspace:
  x: [-0.1, 0.6, 36]
  y: [-0.1, 0.6, 36]
disc: {centre: [0.25, 0.25], radius: 0.35}
objectives: [coverage]
constraints: {reachable: 1.0}
coarse: 2
