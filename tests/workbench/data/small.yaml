version: 1
name: "workbench test room"
seed: 0
map:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.1
  walls:
    - [[0, 0], [10, 0], [10, 0.2], [0, 0.2]]
    - [[0, 9.8], [10, 9.8], [10, 10], [0, 10]]
    - [[4, 2], [4.2, 2], [4.2, 6], [4, 6]]
  obstacles:
    - {position: [7, 3], radius: 0.4, n_sides: 4}
crowds:
  - {polygon: [[5, 7], [9, 7], [9, 9], [5, 9]], probability: 0.6}
pedestrians:
  - {id: p1, position: [6.5, 5.5], velocity: [-0.5, -0.3], behaviour: constant}
  - {id: p2, position: [2.0, 7.0], velocity: [0.4, 0.0], behaviour: constant}
robot:
  pose: [1.5, 1.5, 0.5]
goals:
  - [8.0, 8.0]
global_planner:
  planner: rrt
  goal_region: {center: [8.5, 1.5], size: [1, 1]}
  iterations: 2000
sim: {duration: 20.0}
