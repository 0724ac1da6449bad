# Thesis Fig. 5.5 (section 5.2.1): 3-drive planar robot with a point platform (2 DOF), a circle
# discretised into 100 points, constant resulting load F_X = [5, 0] N, quasi-static (no dynamics).
# Use with the 3-rotary-drive point robot and T_min = 0.02 N·m (the thesis's reserve), e.g.
#   rpmap trajectory robots/<3rr robot>.yaml configs/circle_3rr.yaml --t-min 0.02
# The thesis does not give the circle: centre at the origin of the base frame (the centre of the
# drive triangle) and radius 0.1 m (as in Fig. 5.1) are our choice.
circle:
  center: {x: 0.0, y: 0.0}
  radius: 0.1
  points: 100
  start_angle_deg: 0
load: {constant: [5.0, 0.0]}   # N, F_e = F_X (quasi-static)
