"""Pedestrian model for control (thesis 3.2 and 4.4.1, SPEC 1).

A pedestrian is a particle at its barycentre with constant velocity over the
horizon: ``p(i) = p(0) + i tau v``. Its virtual box is a regular polygon with
``n`` vertices on a circle of radius R about the barycentre, vertex i at angle
``2 pi i / n + phi0``. ``phi0 = atan2(vy, vx)`` (so one vertex points along the
velocity, which covers the thesis's three cases of chapter 3.2.2); when the
pedestrian is slower than ``v_still`` the box faces the robot instead:
``phi0 = atan2(p - robot)`` (thesis figure 4.15). Fixed obstacles of limited size
use the same polygon with zero velocity.

Velocity estimate from two successive detections: ``v(k) = (p(k) - p(k-1)) / tau_s``.
"""

from __future__ import annotations

import numpy as np


def box_phi0(velocity: np.ndarray, position: np.ndarray, robot: np.ndarray,
             v_still: float) -> float:
    """Orientation phi0 [rad] of a virtual box (velocity-aligned, robot-facing when still)."""
    vx, vy = float(velocity[0]), float(velocity[1])
    if np.hypot(vx, vy) >= v_still:
        return float(np.arctan2(vy, vx))
    d = np.asarray(position, dtype=float) - np.asarray(robot, dtype=float)
    if not np.any(d):
        return 0.0
    # One vertex on the robot-to-pedestrian line, as a moving box has one on its
    # velocity line (thesis fig. 4.15).
    return float(np.arctan2(d[1], d[0]))


def virtual_box(center: np.ndarray, radius: float, n_sides: int, phi0: float) -> np.ndarray:
    """Vertices (n_sides, 2) [m] of the virtual box, counter-clockwise."""
    if n_sides < 3:
        raise ValueError(f"a virtual box needs n_sides >= 3, got {n_sides}")
    if radius <= 0.0:
        raise ValueError(f"a virtual box needs a positive radius, got {radius}")
    ang = 2.0 * np.pi * np.arange(n_sides) / n_sides + phi0
    return np.asarray(center, dtype=float) + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def virtual_boxes(centers: np.ndarray, radius: float, n_sides: int,
                  phi0: np.ndarray) -> np.ndarray:
    """Vectorised :func:`virtual_box`: centres (m, 2), phi0 (m,) -> (m, n_sides, 2) [m]."""
    if n_sides < 3:
        raise ValueError(f"a virtual box needs n_sides >= 3, got {n_sides}")
    if radius <= 0.0:
        raise ValueError(f"a virtual box needs a positive radius, got {radius}")
    ang = 2.0 * np.pi * np.arange(n_sides)[None, :] / n_sides + np.asarray(phi0)[:, None]
    off = radius * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return np.asarray(centers, dtype=float)[:, None, :] + off


def predict_constant_velocity(position: np.ndarray, velocity: np.ndarray, tau: float,
                              steps: int) -> np.ndarray:
    """Positions (steps + 1, 2) [m] at i tau, i = 0..steps, at constant velocity."""
    i = np.arange(steps + 1, dtype=float)[:, None]
    return np.asarray(position, dtype=float)[None, :] + i * tau * np.asarray(velocity, float)


def finite_difference_velocity(p_now: np.ndarray, p_prev: np.ndarray, tau_s: float) -> np.ndarray:
    """Velocity (..., 2) [m/s] from two detections tau_s [s] apart."""
    if tau_s <= 0.0:
        raise ValueError("tau_s must be positive")
    return (np.asarray(p_now, dtype=float) - np.asarray(p_prev, dtype=float)) / tau_s
