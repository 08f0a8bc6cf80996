"""The footprint swept over one step, against walls and people's body discs.

The MPC's rows hold P's positions at the sample times; a turn on the spot sweeps the
rectangle's corners around C, which those rows do not see. :func:`turn_is_free`
samples the headings of one step's turn and checks the footprint's clearance.
"""

from __future__ import annotations

import math

import numpy as np

from hawheel_core import collision, geometry
from hawheel_core.mpc.obstacles import Obstacles
from hawheel_core.mpc.workspace import ControllerWorkspace, wall_segments
from hawheel_core.params import BODY_RADIUS_M


def turn_is_free(ws: ControllerWorkspace, pose: np.ndarray, w: float, obs: Obstacles) -> bool:
    """Whether turning on the spot at ``w`` [rad/s] for one step keeps the footprint at
    least ``turn_clearance`` [m] from walls and pedestrians' body discs (headings
    sampled every <= 0.05 rad over the step). A pose that is already closer is not
    blocked by an obstacle the turn moves away from (clearance not decreasing)."""
    vp, clr = ws.vehicle, ws.params.turn_clearance
    dth = w * ws.params.tau
    n = max(1, int(math.ceil(abs(dth) / 0.05)))
    segs = wall_segments(ws, obs.walls)
    peds = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    peds = peds[np.isfinite(peds).all(axis=1)]
    if len(peds):
        peds = peds[np.hypot(*(peds - pose[:2]).T) <= vp.circumradius + BODY_RADIUS_M + 1.0]
    if len(segs):
        near = np.minimum(
            np.hypot(*(segs[:, 0] - pose[:2]).T), np.hypot(*(segs[:, 1] - pose[:2]).T))
        mid = geometry.distance_point_segment(pose[None, :2], segs[:, 0], segs[:, 1])
        segs = segs[np.minimum(near, mid) <= vp.circumradius + 1.0]
    if not len(segs) and not len(peds):
        return True

    def clearance(q: np.ndarray) -> float:
        c = collision.wall_clearance(q, vp, segs) if len(segs) else math.inf
        if len(peds):
            c = min(c, float(collision.disc_clearance(q, vp, peds, BODY_RADIUS_M).min()))
        return c

    now = clearance(pose)
    for k in range(1, n + 1):
        c = clearance(np.array([pose[0], pose[1], pose[2] + dth * k / n]))
        if c < clr and c < now - 1e-9:
            return False
    return True
