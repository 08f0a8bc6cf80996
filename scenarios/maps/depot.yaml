# Nav2's "depot" map (ROS map_server, 604 x 307 cells at 0.05 m, assets/maps/, Apache
# License 2.0: see assets/maps/SOURCE.md), imported as it is: its non-free cells (walls,
# pillars, the outlines of the boxes and shelves, their unknown interiors) are traced
# into wall polygons that the planner, the MPC, the lidar, collision checks and the
# workbench all see. The start is in the open west hall, the goal region east of the
# two rows of boxes; a crowd gathers in the hall and among the pillars.
version: 1
name: "depot: Nav2's real depot map with a crowd"
description: >-
  A real ROS map (Nav2 depot, 30.2 x 15.35 m): plan from the west hall (3, 7.5) to the
  1 x 1 m goal region at (28.6, 4.5) east of the boxes with the wheelchair database, then
  track the plan with the MPC among constant-velocity pedestrians, lidar on. Must show:
  goal region reached, no collision, the footprint never over a non-free cell.
seed: 0
map:
  bounds: [[0, 0], [30.2, 15.35]]
  resolution: 0.1
  ros_map: {yaml: ../../assets/maps/depot.yaml}
crowds:
  - {polygon: [[8, 5], [13, 5], [13, 10], [8, 10]], probability: 0.6}
  - {polygon: [[17, 8.4], [25, 8.4], [25, 9.9], [17, 9.9]], probability: 0.3}
robot:
  pose: [3, 7.5, 0]
global_planner:
  planner: rrt
  database: wheelchair
  iterations: 10000
  w_p: 10
  crowd_cost: exposure
  goal_region: {center: [28.6, 4.5], size: [1, 1]}
  segment_spacing: 1.0
pedestrians:
  - {id: p1, position: [14, 12], velocity: [-0.5, -0.1]}
  - {id: p2, position: [6, 3], velocity: [0.4, 0.2]}
  - {id: p3, position: [22, 11.5], velocity: [-0.3, 0.0]}
  - {id: p4, position: [27, 8], velocity: [0.0, 0.3]}
sim: {duration: 120}
