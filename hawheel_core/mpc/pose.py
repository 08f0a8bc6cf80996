"""Final pose control and waypoints (thesis 4.6, SPEC 3).

The MPC regulates P, the goals are for C: the P reference is ``g + eps (cos phi, sin
phi)`` with phi the approach direction ``atan2(g - C)`` farther than ``2 eps`` from the
goal, the current heading within ``eps`` (where ``P - P_ref = C - g`` exactly), blended
linearly in between so that the reference never jumps.

Waypoints ``(x, y, heading)`` (NaN = free): an intermediate one is reached within
``switch_radius`` of C, the last within ``goal_tolerance`` at a speed of at most
``dv_max``. Then, if it has a heading, the chair turns on the spot with
``w = sat(k_theta wrap(theta_ref - theta), w_max)`` until within
``heading_tolerance``.
"""

from __future__ import annotations

import math

import numpy as np

from hawheel_core.vehicle import wrap_angle

PHASE_MPC = 0
PHASE_TURNING = 1
PHASE_DONE = 2


def p_reference(goal: np.ndarray, pose: np.ndarray, eps: float) -> np.ndarray:
    """Reference (2,) [m] for P so that C reaches ``goal`` (2,) [m]."""
    gx, gy = float(goal[0]), float(goal[1])
    dx, dy = gx - float(pose[0]), gy - float(pose[1])
    dist, theta = math.hypot(dx, dy), float(pose[2])
    wgt = min(max((dist - eps) / eps, 0.0), 1.0) if eps > 0 else 1.0
    phi = theta
    if wgt > 0.0:
        phi = theta + wgt * _wrap(math.atan2(dy, dx) - theta)
    return np.array([gx + eps * math.cos(phi), gy + eps * math.sin(phi)])


def _wrap(a: float) -> float:
    """``vehicle.wrap_angle`` of one float, in plain floats (the same value, to the bit:
    Python's ``%`` and ``np.mod`` are both fmod with the sign of the divisor)."""
    w = math.pi - (math.pi - a) % (2.0 * math.pi)
    return w + 2.0 * math.pi if w <= -math.pi else w


def heading_rate(theta_ref: float, theta: float, k_theta: float, w_max: float) -> float:
    """Saturated proportional turn rate [rad/s] on the wrapped heading error."""
    err = float(wrap_angle(theta_ref - theta))
    return float(np.clip(k_theta * err, -w_max, w_max))


def check_waypoints(waypoints: np.ndarray) -> np.ndarray:
    """Validated float copy (w, 3) of the waypoints (x, y [m], heading [rad] or NaN)."""
    wp = np.array(waypoints, dtype=float)
    if wp.ndim == 1 and wp.shape[0] in (2, 3):
        wp = wp[None, :]
    if wp.ndim != 2 or wp.shape[1] not in (2, 3) or len(wp) == 0:
        raise ValueError(f"waypoints must have shape (w, 3) (x, y, heading), got {wp.shape}")
    if wp.shape[1] == 2:
        wp = np.hstack([wp, np.full((len(wp), 1), np.nan)])
    if not np.all(np.isfinite(wp[:, :2])):
        raise ValueError("waypoint positions must be finite")
    return wp


def advance(waypoints: np.ndarray, index: int, centre: np.ndarray, speed_p: float,
            switch_radius: float, goal_tolerance: float, dv_max: float) -> tuple[int, bool]:
    """Next waypoint index and whether the last waypoint is reached.

    ``centre`` (2,) is C [m]; ``speed_p`` |u| [m/s] of the last applied command.
    """
    last = len(waypoints) - 1
    while index < last and math.dist(centre, waypoints[index, :2]) <= switch_radius:
        index += 1
    reached = (index == last and math.dist(centre, waypoints[last, :2]) <= goal_tolerance
               and speed_p <= dv_max + 1e-9)
    return index, reached
