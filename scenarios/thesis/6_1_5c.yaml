# Thesis 6.1.5, third simulation (figure 6.13): several goals, pedestrians and a
# fixed obstacle. Pedestrian p1 walks slowly ahead of the chair on its first leg
# (follow, then overtake). Our drawing: the fixed obstacle sits 0.12 m from the
# straight line of the last leg (4, 8.5) -> (6.5, 2), so the chair must detour.
version: 1
name: "6.1.5c goals, pedestrians and a fixed obstacle"
description: >-
  Pedestrians (1.5,7)@(0,-0.3), (4,7.5)@(-0.1,-0.5), (5.5,6.5)@(0.3,-0.6) and a fixed
  obstacle at (5.8, 3.5); robot from (1.5, 8.5) to (1.5, 1.5), (4, 1.5), (4, 8.5), (6.5, 2).
  Must show: all goals reached; the chair follows the slow pedestrian, then overtakes it;
  it goes around the fixed obstacle on the last leg.
seed: 0
map:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.1
  obstacles:
    - {position: [5.8, 3.5], radius: 0.5, n_sides: 4}
pedestrians:
  - {id: p1, position: [1.5, 7], velocity: [0, -0.3]}
  - {id: p2, position: [4, 7.5], velocity: [-0.1, -0.5]}
  - {id: p3, position: [5.5, 6.5], velocity: [0.3, -0.6]}
robot:
  pose: [1.5, 8.5, -1.5708]
goals:
  - [1.5, 1.5]
  - [4, 1.5]
  - [4, 8.5]
  - [6.5, 2]
# The thesis's local planner (one face per step, passing_people: 0): with the passing-side
# rows 6.1.5c has 0 violation steps (5 here) but takes 53 s (42 s) and the applied P
# acceleration after the w_max saturation reaches 1.0 m/s^2 (0.70 m/s^2 here).
mpc: {passing_people: 0}
sim: {duration: 90}
