# The thesis's 3-drive circle (Fig. 5.5, configs/circle_3rr.yaml) as a timed cycle for
# `rpmap simulate`: the same circle (centre at the origin, radius 0.1 m, our choice as there) and
# the same constant load F_X = [5, 0] N, driven once round at a constant 0.2 m/s (our choice: the
# thesis's circle is quasi-static), sampled every 5 ms. Use with robots/planar_3rr_masses.yaml:
#   rpmap simulate robots/planar_3rr_masses.yaml configs/circle_3rr_timed.yaml
time_step: 0.005
start: {x: 0.1, y: 0.0}
load: {constant: [5.0, 0.0]}   # N
segments:
  - arc: {center: {x: 0.0, y: 0.0}, angle_deg: 360, profile: constant, speed: 0.2}
