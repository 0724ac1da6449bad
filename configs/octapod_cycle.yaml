# Octapod work cycle for benchmarks (issue 5): lines and arcs inside the octapod's default
# workspace (x, y in ±0.1 m, z 0.4-0.6 m, angles ±10°), about 1 000 samples.
#   I   lift and tilt from A: z 0.45 -> 0.5 m, roll 0 -> 6°, yaw 0 -> -6°, accelerated from rest
#       and decelerated to rest (two lines in the same direction);
#   II  line to B, from rest to 0.1 m/s along +x;
#   III full circle of radius 0.05 m about (0, 0.05) at 0.1 m/s (counter-clockwise, tangent at B);
#   IV  half circle about (0, -0.025), clockwise, decelerating to rest at (0, -0.05).
# A constant load acts throughout: 50 N downwards (a tool and its workpiece) and 2 N m about z.
# Units: m, s, deg for *_deg keys.
time_step: 0.0077
start: {x: -0.05, y: 0.0, z: 0.45, roll_deg: 0, pitch_deg: 0, yaw_deg: 0}   # A
load: {constant: [0, 0, -50, 0, 0, 2]}
segments:
  - line:                                        # I a
      to: {z: 0.475, roll_deg: 3, yaw_deg: -3}
      profile: accelerate
      v0: 0
      v1: 0.05
  - line:                                        # I b
      to: {z: 0.5, roll_deg: 6, yaw_deg: -6}
      profile: decelerate
  - line:                                        # II: to B
      to: {x: 0.0}
      profile: accelerate
      v0: 0
      v1: 0.1
  - arc:                                         # III: full circle through B
      center: {x: 0.0, y: 0.05}
      angle_deg: 360
      profile: constant
  - arc:                                         # IV: half circle, decelerating to rest
      center: {x: 0.0, y: -0.025}
      angle_deg: -180
      profile: decelerate
