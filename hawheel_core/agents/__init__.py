"""Reactive pedestrian crowds (social force, ORCA) and baseline robot policies.

Both crowd wrappers share one API: ``Crowd(positions, velocities, goals, dt, walls,
see_robot, robot_radius)`` and ``.step(robot_xy, robot_vel) -> (positions, velocities)``.
"""

from hawheel_core.agents.common import polygon_segments, wall_polygons_ccw

__all__ = ["polygon_segments", "wall_polygons_ccw"]
