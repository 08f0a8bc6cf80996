# Thesis 6.1.5, first simulation (figures 6.10, 6.11): four pedestrians.
# Open floor: constant-velocity pedestrians would otherwise walk through room walls.
version: 1
name: "6.1.5a four pedestrians"
description: >-
  Pedestrians (6,5)@(-0.5,0), (6.5,7)@(-0.5,-0.3), (5,8)@(0,-1), (1.5,3)@(0.9,-0.3);
  robot from (2, 4) to (7, 7). Must show: no collision, goal reached.
seed: 0
map:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.1
pedestrians:
  - {id: p1, position: [6, 5], velocity: [-0.5, 0]}
  - {id: p2, position: [6.5, 7], velocity: [-0.5, -0.3]}
  - {id: p3, position: [5, 8], velocity: [0, -1]}
  - {id: p4, position: [1.5, 3], velocity: [0.9, -0.3]}
robot:
  pose: [2, 4, 0.5404]
goals:
  - [7, 7]
sim: {duration: 30}
