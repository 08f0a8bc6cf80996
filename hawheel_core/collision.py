"""Footprint clearance to pedestrians, fixed obstacles and walls (SPEC 9).

The footprint is the oriented rectangle of ``vehicle.footprint_corners``. In the
chair frame (origin at the footprint centre, x along the heading) a point q is at
distance ``hypot(max(|qx| - L/2, 0), max(|qy| - W/2, 0))`` from it (0 inside).
A body disc (centre c, radius r) is hit when that distance is below r; the
*clearance* is ``distance - r`` (negative when overlapping).

A wall polygon is hit when one of its edges crosses the rectangle or one contains
the other. Clearance to a wall edge: 0 when they cross, else the smallest of the
four end-point-to-other-shape distances (exact for two convex/segment shapes that
do not intersect).
"""

from __future__ import annotations

import numpy as np

from hawheel_core.geometry import distance_point_segment, point_in_polygon, segments_intersect
from hawheel_core.params import VehicleParams
from hawheel_core.vehicle import footprint_corners


def _to_local(pose: np.ndarray, vp: VehicleParams, pts: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = np.asarray(pts, dtype=float) - np.asarray(pose[:2], dtype=float)
    lx = c * d[..., 0] + s * d[..., 1] - vp.footprint_offset
    ly = -s * d[..., 0] + c * d[..., 1]
    return np.stack([lx, ly], axis=-1)


def point_footprint_distance(pose: np.ndarray, vp: VehicleParams,
                             pts: np.ndarray) -> np.ndarray:
    """Distance (...,) [m] from points (..., 2) to the footprint (0 inside; NaN stays NaN)."""
    loc = _to_local(pose, vp, pts)
    dx = np.maximum(np.abs(loc[..., 0]) - vp.length / 2.0, 0.0)
    dy = np.maximum(np.abs(loc[..., 1]) - vp.width / 2.0, 0.0)
    return np.hypot(dx, dy)


def disc_clearance(pose: np.ndarray, vp: VehicleParams, centres: np.ndarray,
                   radius: np.ndarray | float) -> np.ndarray:
    """Clearance (...,) [m] between the footprint and discs: distance minus radius."""
    return point_footprint_distance(pose, vp, centres) - np.asarray(radius, dtype=float)


def wall_clearance(pose: np.ndarray, vp: VehicleParams, segments: np.ndarray) -> float:
    """Smallest clearance [m] between the footprint and wall edges (S, 2, 2); inf if none."""
    if len(segments) == 0:
        return float("inf")
    corners = footprint_corners(pose, vp)
    ra, rb = corners, np.roll(corners, -1, axis=0)
    sa, sb = segments[:, 0], segments[:, 1]
    cross = segments_intersect(ra[:, None], rb[:, None], sa[None], sb[None])
    if np.any(cross):
        return 0.0
    d1 = point_footprint_distance(pose, vp, segments.reshape(-1, 2))
    d2 = distance_point_segment(corners[:, None, :], sa[None], sb[None])
    return float(min(d1.min(), np.min(d2)))


def footprint_hits_polygon(pose: np.ndarray, vp: VehicleParams, poly: np.ndarray) -> bool:
    """Whether the footprint and a closed polygon (m, 2) overlap."""
    poly = np.asarray(poly, dtype=float)
    corners = footprint_corners(pose, vp)
    ra, rb = corners, np.roll(corners, -1, axis=0)
    pa, pb = poly, np.roll(poly, -1, axis=0)
    if np.any(segments_intersect(ra[:, None], rb[:, None], pa[None], pb[None])):
        return True
    if np.any(point_in_polygon(corners[:1], poly)):
        return True
    return bool(np.any(point_footprint_distance(pose, vp, poly[:1]) == 0.0))


__all__ = [
    "disc_clearance",
    "footprint_hits_polygon",
    "point_footprint_distance",
    "wall_clearance",
]
