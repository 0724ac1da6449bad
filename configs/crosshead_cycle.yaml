# Crosshead work cycle of thesis Fig. 5.6 (sections 5.2.1): psi = 0 throughout.
#   I   line AB, uniformly accelerated from rest to 0.2 m/s;
#   II  full circle through B at that constant speed (counter-clockwise, tangent to AB at B);
#   III half-circle, uniformly decelerated to rest at C (clockwise, tangent at B: an S-curve).
# The thesis gives the shape only (no dimensions): A, B, C and the radii below are our choice,
# placed in the middle of robots/crosshead.yaml's workspace (drives at the corners of
# [0, 0.6]²); move them to fit another robot's workspace.
# Units: m, s, deg for *_deg keys. No interaction with the environment (F_e = 0): the load is
# the robot's own dynamics F_D (Appendix A), added by `rpmap trajectory`.
time_step: 0.01
start: {x: 0.2, y: 0.25, psi_deg: 0}             # A
segments:
  - line:                                       # I: A -> B
      to: {x: 0.3, y: 0.25}                     # B
      profile: accelerate
      v0: 0
      v1: 0.2                                   # m/s, reached at B (duration 1 s)
  - arc:                                        # II: full circle at constant speed
      center: {x: 0.3, y: 0.3}
      angle_deg: 360
      profile: constant                         # speed inherited: 0.2 m/s
  - arc:                                        # III: half circle to C, decelerating to rest
      center: {x: 0.3, y: 0.2}
      angle_deg: -180
      profile: decelerate                       # from 0.2 m/s to v1 = 0 at C = (0.3, 0.15)
