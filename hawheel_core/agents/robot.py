"""Baseline robot policies for the benchmark: ORCA, social force, straight line.

Every policy returns the command ``u`` (2,) [m/s] of the chair's point P, the MPC's
output quantity, so feedback linearisation (thesis 3.1.2), wheel saturation and exact
integration are shared by all planners; :func:`limit_command` applies ``|u| <= v_max``
and ``|u - u_prev| <= a_max dt``. For the policies the chair is its footprint's
circumscribed disc about C. :class:`StraightLinePolicy`: to the goal, braking to stop
there, blind to everyone (a lower bound). :class:`OrcaPolicy`: the chair as an RVO2
agent (CrowdNav's ORCA robot, Chen et al. 2019), walls as obstacles.
:class:`SocialForcePolicy`: the chair as a pysocialforce agent, the humans as agents
and body rings, the obstacle force within ``obstacle_range`` = 0.5 m of the chair's
disc. Details: ``docs/internals.md`` (Baseline robot policies).
"""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np

from hawheel_core.agents.common import as_vec2, polygon_segments, wall_polygons_ccw
from hawheel_core.agents.orca import RVO_DEFAULT, RvoSettings, import_pyrvo
from hawheel_core.agents.social_force import _as_obstacles, _ring, import_pysocialforce
from hawheel_core.params import BODY_RADIUS_M


def limit_command(u_des: np.ndarray, u_prev: np.ndarray, v_max: float, dv_max: float
                  ) -> np.ndarray:
    """``u_des`` (2,) clipped to ``|u - u_prev| <= dv_max`` then ``|u| <= v_max`` [m/s]."""
    du = np.asarray(u_des, dtype=float) - np.asarray(u_prev, dtype=float)
    n = float(np.hypot(du[0], du[1]))
    if n > dv_max > 0.0:
        du *= dv_max / n
    u = np.asarray(u_prev, dtype=float) + du
    s = float(np.hypot(u[0], u[1]))
    if s > v_max:
        u *= v_max / s
    return u


def _goal_speed(dist: float, v_max: float, a_max: float) -> float:
    return min(v_max, math.sqrt(2.0 * a_max * max(dist, 0.0)))


class StraightLinePolicy:
    """Straight to the goal at constant speed, blind to humans and walls."""

    name = "straight"

    def __init__(self, goal: np.ndarray, v_max: float, a_max: float, dt: float) -> None:
        self.goal = as_vec2(goal, "goal")
        self.v_max, self.a_max, self.dt = float(v_max), float(a_max), float(dt)

    def act(self, p: np.ndarray, u_prev: np.ndarray, ped_pos: np.ndarray,
            ped_vel: np.ndarray) -> np.ndarray:
        """Command (2,) [m/s] for P at ``p`` (2,) after ``u_prev`` (2,)."""
        d = self.goal - p
        dist = float(np.hypot(d[0], d[1]))
        e = d / dist if dist > 1e-9 else np.zeros(2)
        u = e * _goal_speed(dist, self.v_max, self.a_max)
        return limit_command(u, u_prev, self.v_max, self.a_max * self.dt)


class OrcaPolicy:
    """The chair as an ORCA agent among the observed humans (rebuilt when their count changes)."""

    name = "orca"

    def __init__(self, goal: np.ndarray, v_max: float, a_max: float, dt: float, radius: float,
                 walls: tuple[np.ndarray, ...] = (), human_radius: float = 0.3,
                 rvo: RvoSettings = RVO_DEFAULT, safety: float = 0.05) -> None:
        self.goal = as_vec2(goal, "goal")
        self.v_max, self.a_max, self.dt = float(v_max), float(a_max), float(dt)
        self.radius = float(radius) + float(safety)
        self.walls = wall_polygons_ccw(walls)
        self.human_radius = float(human_radius)
        self._args = (float(rvo.neighbor_dist), int(rvo.max_neighbors),
                      float(rvo.time_horizon), float(rvo.time_horizon_obst))
        self._sim = None
        self._m = -1

    def _build(self, m: int) -> None:
        rvo = import_pyrvo()
        nd, mn, th, tho = self._args
        sim = rvo.RVOSimulator(self.dt, nd, mn, th, tho, self.human_radius, 2.0)
        sim.add_agent((0.0, 0.0))
        sim.set_agent_radius(0, self.radius)
        sim.set_agent_max_speed(0, self.v_max)
        for _ in range(m):
            sim.add_agent((1e6, 1e6))
        for w in self.walls:
            sim.add_obstacle([(float(x), float(y)) for x, y in w])
        sim.process_obstacles()
        self._sim, self._m = sim, m

    def act(self, p: np.ndarray, u_prev: np.ndarray, ped_pos: np.ndarray,
            ped_vel: np.ndarray) -> np.ndarray:
        """Command (2,) [m/s] for P at ``p`` (2,); humans at ``ped_pos`` (m, 2) [m]."""
        m = len(ped_pos)
        if m != self._m:
            self._build(m)
        sim = self._sim
        sim.set_agent_position(0, (float(p[0]), float(p[1])))
        sim.set_agent_velocity(0, (float(u_prev[0]), float(u_prev[1])))
        d = self.goal - p
        dist = float(np.hypot(d[0], d[1]))
        e = d / dist if dist > 1e-9 else np.zeros(2)
        pref = e * min(_goal_speed(dist, self.v_max, self.a_max), dist / self.dt)
        sim.set_agent_pref_velocity(0, (float(pref[0]), float(pref[1])))
        for i in range(m):
            xy = (float(ped_pos[i, 0]), float(ped_pos[i, 1]))
            v = (float(ped_vel[i, 0]), float(ped_vel[i, 1]))
            sim.set_agent_position(i + 1, xy)
            sim.set_agent_velocity(i + 1, v)
            sim.set_agent_pref_velocity(i + 1, v)
        sim.do_step()
        u = np.array(sim.get_agent_velocity(0).to_tuple(), dtype=float)
        return limit_command(u, u_prev, self.v_max, self.a_max * self.dt)


class SocialForcePolicy:
    """The chair as a social-force agent; the observed humans walk on at constant velocity."""

    name = "sf"

    def __init__(self, goal: np.ndarray, v_max: float, a_max: float, dt: float, radius: float,
                 walls: tuple[np.ndarray, ...] = (), obstacle_range: float = 0.5) -> None:
        self.goal = as_vec2(goal, "goal")
        self.v_max, self.a_max, self.dt = float(v_max), float(a_max), float(dt)
        self.radius = float(radius)
        self.obstacle_range = float(obstacle_range)
        self._walls = _as_obstacles(polygon_segments(walls))
        self._sim = None
        self._m = -1

    def _build(self, m: int) -> None:
        psf = import_pysocialforce()
        state = np.zeros((m + 1, 6))
        state[:, 2] = 1e-3
        state[:, 4] = 1e3
        with tempfile.TemporaryDirectory(prefix="hawheel-psf-") as tmp:
            cfg = os.path.join(tmp, "sf.toml")
            with open(cfg, "w", encoding="utf-8") as f:
                # agent_radius only enters the obstacle force, which here acts on the
                # chair: its body disc against the humans' rings and the walls.
                f.write(f"step_width = {self.dt!r}\nagent_radius = {self.radius!r}\n"
                        "max_speed_multiplier = 1.3\ntau = 0.5\nresolution = 10.0\n"
                        "[scene]\nenable_group = false\n"
                        f"[obstacle_force]\nfactor = 10.0\nsigma = 0.2\n"
                        f"threshold = {self.obstacle_range - self.radius!r}\n")
            sim = psf.Simulator(state, groups=None, obstacles=self._walls or None,
                                config_file=cfg)
        peds = sim.peds
        peds.initial_speeds = np.full(m + 1, 1.0)
        peds.initial_speeds[0] = self.v_max / 1.3
        peds.max_speeds = peds.max_speed_multiplier * peds.initial_speeds
        self._sim, self._m = sim, m

    def act(self, p: np.ndarray, u_prev: np.ndarray, ped_pos: np.ndarray,
            ped_vel: np.ndarray) -> np.ndarray:
        """Command (2,) [m/s] for P at ``p`` (2,); humans at ``ped_pos`` (m, 2) [m]."""
        m = len(ped_pos)
        if m != self._m:
            self._build(m)
        sim = self._sim
        st = sim.peds.state
        st[0, 0:2] = p
        st[0, 2:4] = u_prev if np.any(u_prev) else (1e-3, 0.0)
        d = self.goal - p
        dist = float(np.hypot(d[0], d[1]))
        # the library stops an agent within 0.5 m of its goal: aim past it, brake below
        st[0, 4:6] = p + (d / dist if dist > 1e-9 else np.zeros(2)) * max(dist, 1.0)
        if m:
            st[1:, 0:2] = ped_pos
            st[1:, 2:4] = ped_vel
            st[1:, 4:6] = ped_pos + 1e3 * ped_vel
            speed = np.linalg.norm(ped_vel, axis=1)
            sim.peds.max_speeds[1:] = np.maximum(speed, 1e-3)
        rings = []
        for c in ped_pos:
            r = _ring(np.asarray(c, float), BODY_RADIUS_M)
            rings.append(np.stack([r, np.roll(r, -1, axis=0)], axis=1))
        segs = np.concatenate(rings, axis=0) if rings else np.zeros((0, 2, 2))
        sim.env.obstacles = self._walls + _as_obstacles(segs)
        sim.step_once()
        sim.peds.ped_states = sim.peds.ped_states[-1:]
        sim.peds.group_states = sim.peds.group_states[-1:]
        u = np.array(sim.peds.vel()[0], dtype=float)
        s = float(np.hypot(u[0], u[1]))
        cap = _goal_speed(dist, self.v_max, self.a_max)
        if s > cap:
            u *= cap / s
        return limit_command(u, u_prev, self.v_max, self.a_max * self.dt)


__all__ = ["OrcaPolicy", "SocialForcePolicy", "StraightLinePolicy", "limit_command"]
