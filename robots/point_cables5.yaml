# point_cables5: a point held by 5 cables from the corners of an irregular pentagon (assumed
# geometry): its wrench-closure workspace is the pentagon (force closure of a point: inside the
# convex hull of the exit points; tests/test_cables.py checks it on random exit points).
name: point_cables5
platform: {kind: point2d}
drives: {T_min: 1.0, T_max: 1000}
legs:
  - {kind: cable, base: [0.0, 0.0]}
  - {kind: cable, base: [1.0, -0.2]}
  - {kind: cable, base: [1.4, 0.7]}
  - {kind: cable, base: [0.6, 1.3]}
  - {kind: cable, base: [-0.3, 0.8]}
workspace:
  x: [-0.5, 1.6, 43]
  y: [-0.4, 1.5, 39]
