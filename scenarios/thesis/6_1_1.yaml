# Thesis 6.1.1 (figure 6.1): convergence to the goal among walls, no pedestrians.
# Our drawing of the room: a 10 x 10 m room (perimeter walls 0.2 m thick) with two
# interior walls. The straight line start -> goal 1 crosses wall A (0.3 m before its
# free end) and goal 1 -> goal 2 crosses wall B (0.65 m below its free end); each goal
# lies beyond the free end, so the MPC slides along the wall and around its end.
version: 1
name: "6.1.1 convergence to the goal"
description: >-
  Room with two walls; start (1.5, 8); goals (3, 2) then (7, 5.5). The straight line
  to each goal crosses a wall. Must show: both goals reached, walls never crossed.
seed: 0
map:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.1
  walls:
    - [[0, 0], [10, 0], [10, 0.2], [0, 0.2]]          # south
    - [[0, 9.8], [10, 9.8], [10, 10], [0, 10]]        # north
    - [[0, 0.2], [0.2, 0.2], [0.2, 9.8], [0, 9.8]]    # west
    - [[9.8, 0.2], [10, 0.2], [10, 9.8], [9.8, 9.8]]  # east
    - [[0.2, 5.9], [2.3, 5.9], [2.3, 6.1], [0.2, 6.1]]  # wall A, from the west wall
    - [[4.9, 0.2], [5.1, 0.2], [5.1, 4.4], [4.9, 4.4]]  # wall B, from the south wall
robot:
  pose: [1.5, 8, -1.5708]
goals:
  - [3, 2]
  - [7, 5.5]
mpc: {q: 1, r: 1, n_aux: 2, tau: 0.2, horizon: 20}
sim: {duration: 60}
