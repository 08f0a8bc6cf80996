# Thesis 6.1.3 (figures 6.4-6.7): one pedestrian walking head-on towards the chair.
# Open floor (the thesis figure shows no walls).
version: 1
name: "6.1.3 pedestrian avoidance"
description: >-
  Pedestrian from (5.5, 5.5) at (-0.5, -0.5) m/s; robot from (2, 2) to (6, 6).
  Must show: the robot deviates, keeps about 0.5 m clearance (the virtual box), reaches
  the goal.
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
# The thesis's local planner (one face per step, passing_people: 0): the thesis's ~0.5 m
# safety distance to the virtual box; the passing-side rows keep 1.17 m (personal gap).
mpc: {ped_side: 0.5, ped_sides: 4, passing_people: 0}
sim: {duration: 30}
