"""Social-force pedestrians (Helbing and Molnar 1995, Moussaid et al. 2009) via pysocialforce.

The library integrates ``v <- cap(v + h F)``, ``x <- x + h v`` with the goal, social and
obstacle forces. This wrapper sets the step ``h = dt / ceil(dt / 0.1)`` through the
top-level ``step_width`` key (the ``[scene]`` key is ignored by the library), a desired
speed ``v_pref`` per pedestrian (else 1.3 x the start speed, 1.0 m/s from rest), turns
walls into the library's obstacle segments, adds the chair as an agent plus a ring of
obstacle segments of its body when ``see_robot``, and imports the library from a
temporary directory with the root logger restored (its import sets DEBUG and opens
``file.log`` in the cwd). The first step compiles the library's numba kernels, once per
process.

Details: ``docs/internals.md`` (Social-force pedestrians).
"""

from __future__ import annotations

import logging
import math
import os
import tempfile
import threading
from types import ModuleType
from typing import Any

import numpy as np

from hawheel_core.agents.common import CrowdState, as_points, as_vec2, polygon_segments
from hawheel_core.params import BODY_RADIUS_M

_LOCK = threading.Lock()
_PSF: ModuleType | None = None

#: Largest internal integration step [s].
MAX_SUBSTEP_S = 0.1
#: Desired speed [m/s] given to pedestrians that start at rest.
DEFAULT_V_PREF = 1.0
#: Segments of the ring that stands for the chair's body.
RING_SEGMENTS = 12


def import_pysocialforce() -> ModuleType:
    """Import pysocialforce once, without its logging side effects."""
    global _PSF
    with _LOCK:
        if _PSF is not None:
            return _PSF
        root = logging.getLogger()
        level, handlers = root.level, list(root.handlers)
        disabled = root.manager.disable
        cwd = os.getcwd()
        tmp = tempfile.mkdtemp(prefix="hawheel-psf-")
        try:
            logging.disable(logging.CRITICAL)
            os.chdir(tmp)
            import pysocialforce as psf
        finally:
            os.chdir(cwd)
            logging.disable(disabled)
            for h in list(root.handlers):
                if h not in handlers:
                    root.removeHandler(h)
                    h.close()
            root.setLevel(level)
            for name in os.listdir(tmp):
                os.remove(os.path.join(tmp, name))
            os.rmdir(tmp)
        _PSF = psf
        return psf


def _ring(center: np.ndarray, radius: float) -> np.ndarray:
    ang = 2.0 * np.pi * np.arange(RING_SEGMENTS) / RING_SEGMENTS
    return center + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def _as_obstacles(segs: np.ndarray) -> list[tuple[float, float, float, float]]:
    """Segments (e, 2, 2) in pysocialforce's (x1, x2, y1, y2) order."""
    return [(float(s[0, 0]), float(s[1, 0]), float(s[0, 1]), float(s[1, 1])) for s in segs]


class SocialForceCrowd(CrowdState):
    """A crowd of social-force pedestrians walking to their goals.

    ``positions``, ``velocities``, ``goals``: (m, 2) [m, m/s, m]; ``dt``: step of
    :meth:`step` [s]; ``walls``: polygons (n, 2) [m]; ``see_robot``: the humans avoid
    the chair; ``robot_radius``: radius of the chair's body disc [m];
    ``v_pref``: desired speeds (m,) or one value [m/s] (None: 1.3 x start speed).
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
        v_pref: np.ndarray | float | None = None,
        agent_radius: float = BODY_RADIUS_M,
    ) -> None:
        pos = as_points(positions, "positions")
        m = pos.shape[0]
        vel = as_points(velocities, "velocities", m)
        goal = as_points(goals, "goals", m)
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        if robot_radius <= 0.0:
            raise ValueError(f"robot_radius must be positive, got {robot_radius}")
        self.m = m
        self.dt = float(dt)
        self.substeps = max(1, math.ceil(self.dt / MAX_SUBSTEP_S - 1e-9))
        self.h = self.dt / self.substeps
        self.see_robot = bool(see_robot)
        self.robot_radius = float(robot_radius)
        self._walls = _as_obstacles(polygon_segments(walls))
        self._pos = pos
        self._vel = vel
        if m == 0:
            self._sim = None
            return
        speed = np.linalg.norm(vel, axis=1)
        state, speeds = self._library_state(pos, vel, goal, speed, v_pref)
        self._sim = self._simulator(state, float(agent_radius))
        peds = self._sim.peds
        peds.initial_speeds = speeds
        peds.max_speeds = peds.max_speed_multiplier * peds.initial_speeds
        self._pos = self._sim.peds.pos()[:m].copy()
        self._vel = vel.copy()

    def _library_state(self, pos: np.ndarray, vel: np.ndarray, goal: np.ndarray,
                       speed: np.ndarray, v_pref: np.ndarray | float | None
                       ) -> tuple[np.ndarray, np.ndarray]:
        """pysocialforce's state rows (x, y, vx, vy, goal) and initial speeds: the
        pedestrians, then the chair's placeholder when they see it."""
        if v_pref is None:
            desired = np.where(speed > 1e-6, 1.3 * speed, DEFAULT_V_PREF)
        else:
            desired = np.broadcast_to(np.asarray(v_pref, dtype=float), (self.m,)).copy()
            if np.any(desired <= 0.0):
                raise ValueError("v_pref must be positive")
        # The library needs a non-zero start speed: give resting agents a tiny step
        # towards the goal (it is overwritten by the first force update anyway).
        d = goal - pos
        dn = np.linalg.norm(d, axis=1, keepdims=True)
        e = np.divide(d, dn, out=np.zeros_like(d), where=dn > 1e-9)
        vel0 = np.where(speed[:, None] > 1e-6, vel, 1e-3 * e)
        rows = [np.hstack([pos, vel0, goal])]
        speeds = [desired / 1.3]
        if self.see_robot:
            rows.append(np.array([[0.0, 0.0, 1e-3, 0.0, 1e3, 0.0]]))
            speeds.append(np.array([1.0]))
        return np.vstack(rows), np.concatenate(speeds)

    def _simulator(self, state: np.ndarray, agent_radius: float) -> Any:
        """A pysocialforce Simulator of ``state`` with our step and body radius."""
        psf = import_pysocialforce()
        with tempfile.TemporaryDirectory(prefix="hawheel-psf-") as tmp:
            cfg = os.path.join(tmp, "sf.toml")
            with open(cfg, "w", encoding="utf-8") as f:
                f.write(
                    f"step_width = {self.h!r}\n"
                    f"agent_radius = {agent_radius!r}\n"
                    "max_speed_multiplier = 1.3\n"
                    "tau = 0.5\n"
                    "resolution = 10.0\n"
                    "[scene]\nenable_group = false\n"
                )
            return psf.Simulator(state, groups=None, obstacles=self._walls or None,
                                 config_file=cfg)

    def step(self, robot_xy: np.ndarray, robot_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance dt with the chair at ``robot_xy`` (2,) [m] moving at ``robot_vel`` (2,) [m/s].

        Returns the new positions (m, 2) [m] and velocities (m, 2) [m/s].
        """
        rxy = as_vec2(robot_xy, "robot_xy")
        rv = as_vec2(robot_vel, "robot_vel")
        sim = self._sim
        if sim is None:
            return self.positions, self.velocities
        for k in range(self.substeps):
            if self.see_robot:
                c = rxy + k * self.h * rv
                st = sim.peds.state
                st[self.m, 0:2] = c
                st[self.m, 2:4] = rv if np.any(rv) else (1e-3, 0.0)
                st[self.m, 4:6] = c + 1e3 * rv if np.any(rv) else c + (1e3, 0.0)
                ring = _ring(c, self.robot_radius)
                segs = np.stack([ring, np.roll(ring, -1, axis=0)], axis=1)
                sim.env.obstacles = self._walls + _as_obstacles(segs)
            sim.step_once()
            # the library keeps every state: drop the history
            sim.peds.ped_states = sim.peds.ped_states[-1:]
            sim.peds.group_states = sim.peds.group_states[-1:]
        self._pos = sim.peds.pos()[: self.m].copy()
        self._vel = sim.peds.vel()[: self.m].copy()
        return self.positions, self.velocities
