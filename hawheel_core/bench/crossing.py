"""The MPC step benchmark's loop: the chair laps an 8 m square among crossing pedestrians.

Used by ``benchmarks/mpc_step.py`` (latency targets of issue #3), ``benchmarks/mpc_phases.py``
and the tests that replay that loop's QPs. Waypoints are the corners (1, 1)-(9, 1)-(9, 9)-(1, 9)
repeated, without a final heading (NaN). Half of the pedestrians walk along x, half along y, at
0.4-1.0 m/s either way, starting uniformly in [2, 8]^2 m; they wrap around on
``[LO, SIDE - LO]`` (outside the chair's square) so the crowd density stays constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIDE = 10.0
"""Side of the square the chair laps within [m]."""
LO = -3.0
"""Pedestrians wrap around on [LO, SIDE - LO] [m]."""
CORNERS = np.array([[1.0, 1.0], [9.0, 1.0], [9.0, 9.0], [1.0, 9.0]])
"""The lap's corners, (4, 2) [m]."""


@dataclass(frozen=True)
class CrossingLoop:
    """Initial state of one benchmark loop."""

    waypoints: np.ndarray
    """(4 laps, 3) waypoints x, y [m], heading [rad] (NaN: any)."""
    pose: np.ndarray
    """(3,) chair pose x, y [m], heading [rad]."""
    ped_pos: np.ndarray
    """(n, 2) pedestrian positions [m]."""
    ped_vel: np.ndarray
    """(n, 2) pedestrian velocities [m/s] (constant)."""


def crossing_loop(n_peds: int, rng: np.random.Generator, laps: int = 60) -> CrossingLoop:
    """The loop's start: ``laps`` laps of waypoints and ``n_peds`` crossing pedestrians."""
    k = 4 * laps
    waypoints = np.hstack([np.tile(CORNERS, (laps, 1)), np.full((k, 1), np.nan)])
    ped = rng.uniform(2.0, 8.0, (n_peds, 2))
    speed = rng.uniform(0.4, 1.0, n_peds) * rng.choice([-1.0, 1.0], n_peds)
    vel = np.zeros((n_peds, 2))
    vel[0::2, 0] = speed[0::2]
    vel[1::2, 1] = speed[1::2]
    return CrossingLoop(waypoints=waypoints, pose=np.array([1.0, 1.0, 0.0]),
                        ped_pos=ped, ped_vel=vel)


def advance_pedestrians(ped: np.ndarray, vel: np.ndarray, dt: float) -> np.ndarray:
    """Positions after ``dt`` [s] of constant velocity, wrapped on [LO, SIDE - LO] [m]."""
    return np.mod(ped + dt * vel - LO, SIDE - 2 * LO) + LO
