# The building (ours, after thesis figure 6.14): 20 x 20 m, four rooms and a hall
# (y in [7.1, 12.9]) across the middle; doors 1.6 m wide centred on lattice lines.
# The start is in the north-west room, the goal region in the south-east room.
version: 1
name: "hawheel default: building with crowds"
description: >-
  The bundled default: a 20 x 20 m building (four rooms, a hall, 1.6 m doors), crowd
  clusters, eight constant-velocity pedestrians and a few fixed obstacles. Plan from (1,
  18, 0) to the 1 x 1 m goal region at (17.5, 2.5) with the wheelchair database, then
  track the plan with the MPC.
seed: 0
map:
  bounds: [[0, 0], [20, 20]]
  resolution: 0.1
  walls:
    # outer walls, 0.2 m thick
    - [[0, 0], [20, 0], [20, 0.2], [0, 0.2]]
    - [[0, 19.8], [20, 19.8], [20, 20], [0, 20]]
    - [[0, 0.2], [0.2, 0.2], [0.2, 19.8], [0, 19.8]]
    - [[19.8, 0.2], [20, 0.2], [20, 19.8], [19.8, 19.8]]
    # north rooms | hall: wall at y = 13 with 1.6 m doors centred on x = 5 and x = 15
    - [[0.2, 12.9], [4.2, 12.9], [4.2, 13.1], [0.2, 13.1]]
    - [[5.8, 12.9], [14.2, 12.9], [14.2, 13.1], [5.8, 13.1]]
    - [[15.8, 12.9], [19.8, 12.9], [19.8, 13.1], [15.8, 13.1]]
    # hall | south rooms: wall at y = 7 with 1.6 m doors centred on x = 5 and x = 15
    - [[0.2, 6.9], [4.2, 6.9], [4.2, 7.1], [0.2, 7.1]]
    - [[5.8, 6.9], [14.2, 6.9], [14.2, 7.1], [5.8, 7.1]]
    - [[15.8, 6.9], [19.8, 6.9], [19.8, 7.1], [15.8, 7.1]]
    # north-west | north-east room: wall at x = 10, 1.6 m door centred on y = 16.5
    - [[9.9, 13.1], [10.1, 13.1], [10.1, 15.7], [9.9, 15.7]]
    - [[9.9, 17.3], [10.1, 17.3], [10.1, 19.8], [9.9, 19.8]]
    # south-west | south-east room: wall at x = 10, 1.6 m door centred on y = 3.5
    - [[9.9, 0.2], [10.1, 0.2], [10.1, 2.7], [9.9, 2.7]]
    - [[9.9, 4.3], [10.1, 4.3], [10.1, 6.9], [9.9, 6.9]]
  obstacles:                                          # furniture (virtual boxes)
    - {position: [3, 15.5], radius: 0.4, n_sides: 4}
    - {position: [17, 17.5], radius: 0.5, n_sides: 4}
    - {position: [12.5, 4.5], radius: 0.4, n_sides: 4}
    - {position: [10, 8], radius: 0.3, n_sides: 6}
crowds:
  # the dense cluster in the middle of the hall: the human-free route from door (5, 13)
  # to door (15, 7) runs straight through it
  - {polygon: [[7, 8.5], [13, 8.5], [13, 11.5], [7, 11.5]], probability: 0.8}
  - {polygon: [[12, 15], [17, 15], [17, 18], [12, 18]], probability: 0.4}
  - {polygon: [[13.5, 7.3], [16.5, 7.3], [16.5, 8.3], [13.5, 8.3]], probability: 0.2}
  - {polygon: [[2, 2], [6, 2], [6, 5], [2, 5]], counts: [6, 8, 10, 7]}   # people counted over time
robot:
  pose: [1, 18, 0]
global_planner:
  planner: rrt
  database: wheelchair
  iterations: 10000   # ~5 s on 2 cores (first plan of a process); the workbench opens planned and playing
  w_p: 10
  crowd_cost: exposure
  goal_region: {center: [17.5, 2.5], size: [1, 1]}
  segment_spacing: 1.0
pedestrians:
  - {id: p1, position: [18, 10], velocity: [-0.6, 0]}
  - {id: p2, position: [2, 8.5], velocity: [0.5, 0.1]}
  - {id: p3, position: [12, 12], velocity: [-0.4, -0.2]}
  - {id: p4, position: [8, 9.5], velocity: [0.3, 0.3]}
  - {id: p5, position: [6, 16], velocity: [0.3, -0.3]}
  - {id: p6, position: [14, 17], velocity: [-0.4, 0]}
  - {id: p7, position: [16, 4.5], velocity: [-0.3, 0.2]}
  - {id: p8, position: [4, 3], velocity: [0.2, 0.4]}
sim: {duration: 150}
