# Thesis 6.1.5, second simulation (figure 6.12): a pedestrian head-on in a corridor.
# Our drawing: a corridor 2.5 m wide (clear width between the wall faces,
# y in [3.75, 6.25]) along x, open at both ends.
version: 1
name: "6.1.5b corridor"
description: >-
  Corridor 2.5 m wide around y = 5; pedestrian from (5.8, 5) at (-0.7, 0) m/s; robot from
  (1.5, 5) to (6.5, 5). Must show: walls and pedestrian both respected.
seed: 0
map:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.1
  walls:
    - [[0, 3.55], [10, 3.55], [10, 3.75], [0, 3.75]]  # south wall of the corridor
    - [[0, 6.25], [10, 6.25], [10, 6.45], [0, 6.45]]  # north wall of the corridor
pedestrians:
  - {id: p1, position: [5.8, 5], velocity: [-0.7, 0]}
robot:
  pose: [1.5, 5, 0]
goals:
  - [6.5, 5]
sim: {duration: 30}
