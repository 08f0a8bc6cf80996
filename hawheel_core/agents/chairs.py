"""Chair policies as plug-ins of the closed loop: the MPC and the benchmark baselines.

A :class:`ChairPolicy` gets the chair's pose and speed and what it perceives
(:class:`Seen`) and returns a :class:`ChairCommand` (the requested (v, w), P's
velocity command u, its predicted P positions, a :class:`~hawheel_core.trace.StepStatus`,
the waypoint being tracked, ``done``); after saturation the loop tells it the applied
command (``applied``), which returns P's applied velocity as the policy counts it.

- :class:`MpcChair`: ``mpc.controller`` (or a stand-in with the same four names:
  ``Obstacles``, ``make_controller``, ``controller_step``, ``notify_applied``).
- :class:`BaselineChair`: ``agents.robot``'s ORCA, social-force or straight-line policy
  on P towards the last waypoint, ``(v, w) = T(theta, eps)^-1 u``; done within
  ``mpc.goal_tolerance`` of the goal. Its prediction is P moving on at u.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Protocol

import numpy as np

from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.trace import StepStatus
from hawheel_core.vehicle import fl_matrix, fl_matrix_inv, point_p


@dataclass(frozen=True)
class Seen:
    """What the chair perceives at a step."""

    ped_pos: np.ndarray
    """Detected pedestrian positions (m, 2) [m]."""
    ped_vel: np.ndarray
    """Their estimated velocities (m, 2) [m/s]."""
    fixed_pos: np.ndarray
    """Fixed obstacle centres (o, 2) [m]."""
    fixed_radius: np.ndarray
    """Their circumradii (o,) [m]."""
    fixed_sides: np.ndarray
    """Their polygons' vertex counts (o,)."""
    walls: tuple[np.ndarray, ...]
    """Wall polygons (n, 2) [m] (the map's, plus perceived ones with ``sim.perception``)."""
    ped_pos_cov: np.ndarray | None = None
    """Position covariances (m, 2, 2) [m^2] of perceived tracks (None: the detector's)."""
    ped_ids: np.ndarray | None = None
    """A persistent id (m,) per person: the world's person index (detector) or the track
    id (perception); None: unknown."""


@dataclass(frozen=True)
class ChairCommand:
    """A policy's answer for one step."""

    v: float
    """Requested longitudinal speed [m/s]."""
    w: float
    """Requested angular speed [rad/s]."""
    u: np.ndarray
    """P's velocity command (2,) [m/s]."""
    predicted: np.ndarray
    """Predicted P positions over the horizon (N+1, 2) [m]."""
    status: StepStatus = StepStatus.OK
    waypoint_index: int = 0
    done: bool = False
    solve_ms: float = 0.0
    """Time the policy took [ms]."""
    acc_slack: float = math.nan
    """Largest acceleration slack |s_acc| used [m/s] (NaN: not an MPC)."""
    guard: int = 0
    """What the MPC's footprint-sweep guard changed (``mpc.sweep.GUARD_NAMES``; 0 nothing)."""


class ChairPolicy(Protocol):
    """A chair policy (module docstring)."""

    name: str

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        """The command for the chair at ``pose`` (3,) moving at ``speed`` [m/s]."""
        ...

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        """Take the applied (saturated) command; P's applied velocity (2,) [m/s]."""
        ...


def mpc_module() -> ModuleType:
    """``hawheel_core.mpc.controller``."""
    from hawheel_core.mpc import controller

    return controller


class MpcChair:
    """The MPC (or a stand-in backend with the controller's API)."""

    name = "mpc"

    def __init__(self, mp: MpcParams, vp: VehicleParams, waypoints: np.ndarray,
                 backend: Any | None = None, samples: np.ndarray | None = None) -> None:
        """``samples``: the plan's (``Plan.samples``) for ``mpc.reference: trajectory``
        (the real controller only; a stand-in backend gets the waypoints)."""
        self.backend = backend if backend is not None else mpc_module()
        self.mp, self.vp = mp, vp
        extra = {} if backend is not None or samples is None else {"trajectory": samples}
        self.ws = self.backend.make_controller(mp, vp, waypoints, **extra)

    def obstacles(self, seen: Seen, **extra: Any) -> Any:
        """The backend's ``Obstacles`` for ``seen`` (``extra``: more of its fields, e.g. a
        predictor plug-in's ``ped_future``)."""
        if seen.ped_pos_cov is not None:
            extra["ped_pos_cov"] = seen.ped_pos_cov
        if seen.ped_ids is not None and "ped_ids" in getattr(
                self.backend.Obstacles, "__dataclass_fields__", ()):  # a stand-in may lack it
            extra["ped_ids"] = seen.ped_ids
        return self.backend.Obstacles(
            ped_pos=np.asarray(seen.ped_pos, float).reshape(-1, 2),
            ped_vel=np.asarray(seen.ped_vel, float).reshape(-1, 2),
            fixed_pos=seen.fixed_pos, fixed_radius=seen.fixed_radius,
            fixed_sides=seen.fixed_sides, walls=tuple(seen.walls), **extra)

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        out = self.backend.controller_step(self.ws, pose.copy(), speed, self.obstacles(seen))
        sacc = getattr(out, "s_acc", None)
        return ChairCommand(
            v=float(out.v), w=float(out.w), u=np.asarray(out.u, dtype=float).reshape(2),
            predicted=np.asarray(out.predicted, dtype=float).reshape(-1, 2),
            status=StepStatus(int(out.status)),
            waypoint_index=int(getattr(out, "waypoint_index", 0)), done=bool(out.done),
            solve_ms=float(out.solve_ms),
            acc_slack=float(np.max(np.abs(sacc))) if sacc is not None else math.nan,
            guard=int(getattr(out, "guard", 0)))

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        self.backend.notify_applied(self.ws, v, w, pose.copy())
        u_last = getattr(self.ws, "u_last", None)
        if u_last is not None:  # as the MPC counts it (e.g. at the mid-step heading)
            return np.array(u_last, dtype=float).reshape(2)
        return fl_matrix(pose[2], self.mp.eps) @ np.array([v, w])


def _baseline(name: str, goal: np.ndarray, mp: MpcParams, vp: VehicleParams,
              walls: tuple[np.ndarray, ...]) -> Any:
    from hawheel_core.agents.robot import OrcaPolicy, SocialForcePolicy, StraightLinePolicy

    tau, r = float(mp.tau), vp.circumradius
    if name == "straight":
        return StraightLinePolicy(goal, mp.v_max, mp.a_max, tau)
    if name == "orca":
        return OrcaPolicy(goal, mp.v_max, mp.a_max, tau, r, walls=walls)
    if name == "sf":
        return SocialForcePolicy(goal, mp.v_max, mp.a_max, tau, r, walls=walls)
    raise ValueError(f"unknown chair policy {name!r}; expected mpc, orca, sf or straight")


class BaselineChair:
    """A benchmark baseline driving P to the last waypoint (module docstring)."""

    def __init__(self, name: str, mp: MpcParams, vp: VehicleParams, waypoints: np.ndarray,
                 walls: tuple[np.ndarray, ...], pose: np.ndarray, speed: float) -> None:
        self.name = name
        self.mp = mp
        self.goal = np.asarray(waypoints, dtype=float).reshape(-1, 3)[-1, :2].copy()
        self.policy = _baseline(name, self.goal, mp, vp, walls)
        self.u_prev = fl_matrix(float(pose[2]), mp.eps) @ np.array([float(speed), 0.0])

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        t0 = time.perf_counter()
        eps = float(self.mp.eps)
        p = point_p(pose, eps)
        n1 = self.mp.horizon + 1
        if float(np.hypot(*(pose[:2] - self.goal))) <= self.mp.goal_tolerance:
            return ChairCommand(v=0.0, w=0.0, u=np.zeros(2), predicted=np.tile(p, (n1, 1)),
                                status=StepStatus.DONE, done=True)
        u = self.policy.act(p, self.u_prev, np.asarray(seen.ped_pos, float).reshape(-1, 2),
                            np.asarray(seen.ped_vel, float).reshape(-1, 2))
        v, w = fl_matrix_inv(pose[2], eps) @ u
        pred = p + (self.mp.tau * np.arange(n1))[:, None] * u
        return ChairCommand(v=float(v), w=float(w), u=np.asarray(u, float), predicted=pred,
                            solve_ms=(time.perf_counter() - t0) * 1e3)

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        self.u_prev = fl_matrix(pose[2], self.mp.eps) @ np.array([v, w])
        return self.u_prev.copy()


__all__ = ["BaselineChair", "ChairCommand", "ChairPolicy", "MpcChair", "Seen", "mpc_module"]
