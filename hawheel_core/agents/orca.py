"""ORCA pedestrians (van den Berg et al. 2011, RVO2 2.0.3) via pyrvo.

Each step every human prefers ``v_pref`` towards its goal, slowed to reach it in one
step when closer than ``v_pref dt`` and still within ``goal_tolerance``; ORCA picks the
velocity nearest to that preference outside the velocity obstacles of its neighbours
(reciprocal: each agent takes half the avoidance) and of the walls, over
``time_horizon`` (agents) and ``time_horizon_obst`` (walls). Parameters default to
CrowdNav's ORCA humans (Chen et al. 2019): neighbour distance 10 m, 10 neighbours,
horizons 5 s, radius 0.3 m, v_pref 1 m/s.

When ``see_robot``, the chair is one more agent of radius ``robot_radius`` whose
position and velocity are overwritten with the chair's before every step: the humans
avoid it as if it took its half, which it does not (as in CrowdNav's visible robot).
Walls are RVO2 obstacles (polygons counter-clockwise, then ``process_obstacles``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hawheel_core.agents.common import CrowdState, as_points, as_vec2, wall_polygons_ccw


def import_pyrvo():  # noqa: ANN201 - an extension module
    """The pyrvo extension (a clear error when it is missing)."""
    try:
        import pyrvo
    except ImportError as exc:  # pragma: no cover - installed in the dev image
        raise ImportError("ORCA agents need pyrvo: pip install --no-deps pyrvo") from exc
    return pyrvo


def pref_velocity(pos: np.ndarray, goal: np.ndarray, v_pref: np.ndarray, dt: float,
                  tol: float) -> np.ndarray:
    """Preferred velocities (m, 2) [m/s]: v_pref towards the goal, never past it."""
    d = goal - pos
    dist = np.linalg.norm(d, axis=1)
    speed = np.minimum(v_pref, dist / dt)
    e = np.divide(d, dist[:, None], out=np.zeros_like(d), where=dist[:, None] > 1e-9)
    v = e * speed[:, None]
    v[dist <= tol] = 0.0
    return v


class RvoSettings(NamedTuple):
    """RVO2's neighbour search and time horizons (the library's usual values)."""

    neighbor_dist: float = 10.0
    """Neighbours considered within this distance [m]."""
    max_neighbors: int = 10
    time_horizon: float = 5.0
    """Horizon of the velocity obstacles of other agents [s]."""
    time_horizon_obst: float = 5.0
    """Horizon of the velocity obstacles of walls [s]."""


#: The settings used unless one is given.
RVO_DEFAULT = RvoSettings()


class OrcaCrowd(CrowdState):
    """A crowd of ORCA humans walking to their goals (same API as SocialForceCrowd).

    ``positions``, ``velocities``, ``goals``: (m, 2) [m, m/s, m]; ``dt`` [s];
    ``walls``: polygons (n, 2) [m]; ``see_robot``: humans avoid the chair;
    ``robot_radius`` [m]; ``v_pref``: desired speeds (m,) or one value [m/s];
    ``rvo``: RVO2's neighbour search and horizons.
    """

    def __init__(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        goals: np.ndarray,
        dt: float,
        walls: tuple[np.ndarray, ...] = (),
        see_robot: bool = True,
        robot_radius: float = 0.5,
        v_pref: np.ndarray | float = 1.0,
        agent_radius: float = 0.3,
        rvo: RvoSettings = RVO_DEFAULT,
        goal_tolerance: float = 0.05,
    ) -> None:
        pos = as_points(positions, "positions")
        m = pos.shape[0]
        vel = as_points(velocities, "velocities", m)
        self.goals = as_points(goals, "goals", m)
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        if robot_radius <= 0.0:
            raise ValueError(f"robot_radius must be positive, got {robot_radius}")
        self.v_pref = np.broadcast_to(np.asarray(v_pref, dtype=float), (m,)).copy()
        if np.any(self.v_pref <= 0.0):
            raise ValueError("v_pref must be positive")
        self.m = m
        self.dt = float(dt)
        self.see_robot = bool(see_robot)
        self.goal_tolerance = float(goal_tolerance)
        vmax = float(self.v_pref.max()) if m else 1.0
        sim = import_pyrvo().RVOSimulator(
            self.dt, float(rvo.neighbor_dist), int(rvo.max_neighbors),
            float(rvo.time_horizon), float(rvo.time_horizon_obst), float(agent_radius), vmax)
        for i in range(m):
            sim.add_agent((float(pos[i, 0]), float(pos[i, 1])))
            sim.set_agent_max_speed(i, float(self.v_pref[i]))
            sim.set_agent_velocity(i, (float(vel[i, 0]), float(vel[i, 1])))
        self._robot = -1
        if self.see_robot:
            self._robot = sim.add_agent((1e6, 1e6))
            sim.set_agent_radius(self._robot, float(robot_radius))
            sim.set_agent_max_speed(self._robot, 1e3)
        for w in wall_polygons_ccw(walls):
            sim.add_obstacle([(float(x), float(y)) for x, y in w])
        sim.process_obstacles()
        self._sim = sim
        self._pos = pos
        self._vel = vel

    def step(self, robot_xy: np.ndarray, robot_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance dt with the chair at ``robot_xy`` (2,) [m] moving at ``robot_vel`` (2,) [m/s]."""
        rxy = as_vec2(robot_xy, "robot_xy")
        rv = as_vec2(robot_vel, "robot_vel")
        sim = self._sim
        pref = pref_velocity(self._pos, self.goals, self.v_pref, self.dt, self.goal_tolerance)
        for i in range(self.m):
            sim.set_agent_pref_velocity(i, (float(pref[i, 0]), float(pref[i, 1])))
        if self._robot >= 0:
            r = self._robot
            sim.set_agent_position(r, (float(rxy[0]), float(rxy[1])))
            sim.set_agent_velocity(r, (float(rv[0]), float(rv[1])))
            sim.set_agent_pref_velocity(r, (float(rv[0]), float(rv[1])))
        sim.do_step()
        if self.m:
            self._pos = np.array([sim.get_agent_position(i).to_tuple() for i in range(self.m)])
            self._vel = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(self.m)])
        return self.positions, self.velocities
