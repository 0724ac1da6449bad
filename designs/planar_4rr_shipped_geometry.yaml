# The design file designs/planar_4rr.yaml at the shipped geometry (a = 0.5, l1 = l2 = 0.6 m),
# with its reserve T_min = 2 N m and its required grid: the "before" of docs/guide/design.md.
name: planar_4rr_before
description: 4 rotary drives on a square of side a, links l1, l2 (rpmap design)
platform: {kind: point2d}
drives: {T_min: 2, T_max: 10, k_phi: 1000}
legs:
  - {kind: rotary, base: [0.0, 0.0], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.5, 0.0], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.5, 0.5], l1: 0.6, l2: 0.6, branch: 1}
  - {kind: rotary, base: [0.0, 0.5], l1: 0.6, l2: 0.6, branch: 1}

workspace:
  x: [-0.1, 0.6, 36]
  y: [-0.1, 0.6, 36]
