# Thesis 6.1.2 (figures 6.2, 6.3): speed and acceleration bounds.
# Our drawing: a 10 x 10 m room with one central wall; three long legs (the first
# one 7 m straight so the chair reaches v_max), the last goal with a final heading.
version: 1
name: "6.1.2 speed and acceleration limits"
description: >-
  v_max 0.7 m/s, a_max 0.35 m/s^2 on a loop around a central wall.
  Must show: speed and acceleration within their limits all along.
seed: 0
map:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.1
  walls:
    - [[0, 0], [10, 0], [10, 0.2], [0, 0.2]]
    - [[0, 9.8], [10, 9.8], [10, 10], [0, 10]]
    - [[0, 0.2], [0.2, 0.2], [0.2, 9.8], [0, 9.8]]
    - [[9.8, 0.2], [10, 0.2], [10, 9.8], [9.8, 9.8]]
    - [[3, 4.9], [7, 4.9], [7, 5.1], [3, 5.1]]        # central wall
robot:
  pose: [1.5, 1.5, 0]
goals:
  - [8.5, 1.5]
  - [8.5, 8]
  - [1.5, 8, 3.1416]                                  # final heading: facing west
mpc: {v_max: 0.7, a_max: 0.35}
sim: {duration: 60}
