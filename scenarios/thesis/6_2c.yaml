# Thesis 6.2, last experiment (figure 6.20): a crowd on the only passage.
# Ours: two solid blocks (y in [8, 12]) leave a single passage x in [7, 13]; a dense
# crowd fills the passage, a lighter one surrounds it. The robot must go through.
version: 1
name: "6.2c crowd on the only passage"
description: >-
  20 x 20 m map whose only passage between the north and the south half is filled by a
  dense crowd; start (1, 18, 0); goal region 1 x 1 m at (17.5, 2.5). Thesis database.
  Must show: the path crosses the crowd by the shortest way (turning to cross it
  vertically) instead of diagonally as the human-free plan does.
seed: 0
map:
  bounds: [[0, 0], [20, 20]]
  resolution: 0.1
  walls:
    - [[0, 0], [20, 0], [20, 0.2], [0, 0.2]]
    - [[0, 19.8], [20, 19.8], [20, 20], [0, 20]]
    - [[0, 0.2], [0.2, 0.2], [0.2, 19.8], [0, 19.8]]
    - [[19.8, 0.2], [20, 0.2], [20, 19.8], [19.8, 19.8]]
    - [[0.2, 8], [7, 8], [7, 12], [0.2, 12]]          # west block
    - [[13, 8], [19.8, 8], [19.8, 12], [13, 12]]      # east block
crowds:
  - {polygon: [[7, 8], [13, 8], [13, 12], [7, 12]], probability: 0.9}      # the passage
  - {polygon: [[6, 12], [14, 12], [14, 13.5], [6, 13.5]], probability: 0.3}
  - {polygon: [[6, 6.5], [14, 6.5], [14, 8], [6, 8]], probability: 0.3}
robot:
  pose: [1, 18, 0]
global_planner:
  planner: rrt
  database: thesis
  iterations: 50000
  w_p: 10
  crowd_cost: exposure
  goal_region: {center: [17.5, 2.5], size: [1, 1]}
