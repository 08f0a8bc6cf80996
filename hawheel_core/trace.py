"""The frozen record of one closed-loop run, which the workbench only renders.

Arrays are indexed by controller step k = 0..K-1 (time ``t[k]``), pedestrians by
j = 0..J-1 in the order of ``ped_ids``. The simulator (``sim.py``) is the only
producer; metrics (``metrics.py``) and the workbench are consumers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Plan:
    """A global plan and what the workbench shows of its search."""

    found: bool
    path: np.ndarray
    """Lattice states along the plan (m, 4): x [m], y [m], heading [rad], speed [m/s]."""
    samples: np.ndarray
    """Dense states along the plan (q, 5): t [s], x, y, heading, speed."""
    waypoints: np.ndarray
    """MPC waypoints (w, 3): x, y [m], heading [rad] (NaN where free)."""
    cost: float
    crowd_cost: float
    duration_s: float
    tree_segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    """Edges of the search tree as start/end points (e, 2, 2) [m] (chords of the primitives)."""
    anytime: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(iteration, seconds, best cost) rows of the anytime curve."""
    planner: str = "rrt"
    seconds: float = 0.0
    iterations: int = 0
    tree_nodes: int = 0


@dataclass(frozen=True)
class Trace:
    """A closed-loop run, step by step (fixed step order: sense, predict, plan,
    control, integrate, log)."""

    t: np.ndarray
    """Times (K,) [s]."""
    pose: np.ndarray
    """Chair pose (K, 3): x, y [m] of C, heading [rad]."""
    speed: np.ndarray
    """Applied longitudinal speed v (K,) [m/s]."""
    omega: np.ndarray
    """Applied angular speed w (K,) [rad/s]."""
    accel: np.ndarray
    """Longitudinal acceleration (K,) [m/s^2] (finite difference of ``speed``)."""
    u: np.ndarray
    """MPC command for P (K, 2) [m/s]."""
    predicted: np.ndarray
    """Predicted P positions of the MPC horizon (K, N+1, 2) [m]."""
    ped_ids: tuple[str, ...]
    ped_pos: np.ndarray
    """True pedestrian positions (K, J, 2) [m]; NaN where a replayed pedestrian is absent."""
    ped_vel: np.ndarray
    """True pedestrian velocities (K, J, 2) [m/s]."""
    waypoint_index: np.ndarray
    """Index of the waypoint being tracked (K,)."""
    status: np.ndarray
    """Per-step solver outcome codes (K,) int8: see ``sim.STATUS_NAMES``."""
    solve_ms: np.ndarray
    """Full MPC step time (K,) [ms]: constraint building + update + solve."""
    waypoints: np.ndarray
    """Waypoints tracked (w, 3): x, y [m], heading [rad] (NaN where free)."""
    lidar_origin: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    """Per step the two units' positions (K, 2, 2) [m] (empty when lidar is off)."""
    lidar_hits: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 0, 2)))
    """Per step and unit the beam end points (K, 2, B, 2) [m], float32."""
    u_applied: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """P velocity of the applied (saturated) command (K, 2) [m/s]: as the MPC counts it
    (its workspace's ``u_last``), else T(theta_k) [v, w]."""
    acc_slack: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Largest acceleration slack |s_acc| the MPC used per step (K,) [m/s]; NaN if unknown."""
    track_ids: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))
    """Perceived (confirmed) track ids per step (K, M), -1 in unused columns (``sim.perception``;
    empty otherwise)."""
    track_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    """Their estimated centres (K, M, 2) [m], NaN in unused columns."""
    track_vel: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    """Their estimated velocities (K, M, 2) [m/s]."""
    track_pos_cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2, 2)))
    """Their position covariances (K, M, 2, 2) [m^2]."""
    plan: Plan | None = None
    seed: int = 0
    reached: bool = False
    """All waypoints reached (and the final heading, if one was asked)."""
    events: tuple[tuple[float, str], ...] = ()
    """(t [s], text) of notable events: collisions, infeasible steps, goal reached."""
