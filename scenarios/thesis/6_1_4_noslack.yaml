# Thesis 6.1.4 (figures 6.8 and 6.9): the 6.1.3 set-up with the tightening
# dl = 0.5 m (dl_sl), without slack (hard position constraints).
# Compare with 6_1_4_slack.yaml: the clearance is larger with slack.
version: 1
name: "6.1.4 constraints without slack (hard position constraints)"
description: >-
  Same as 6.1.3 with dl = 0.5 m, without slack (hard position constraints).
  Must show: the clearance to the pedestrian is larger with slack than without.
seed: 0
map:
  bounds: [[0, 0], [8, 8]]
  resolution: 0.1
pedestrians:
  - {id: p1, position: [5.5, 5.5], velocity: [-0.5, -0.5], behaviour: constant}
robot:
  pose: [2, 2, 0.7854]
goals:
  - [6, 6]
# The thesis's soft tightening under study: one face per step (passing_people: 0), as
# in the thesis (the passing-side rows keep the same clearance with and without slack),
# and the thesis's cost (jerk_weight: 0; with the jerk term both runs keep 0.68-0.69 m).
mpc: {soft_position: false, dl_sl: 0.5, passing_people: 0, jerk_weight: 0, speed_ramp: 0, turn_jerk: 0, horizon_jerk_weight: 0, turn_row: false}
sim: {duration: 30}
