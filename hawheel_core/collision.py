"""Footprint clearance to pedestrians, fixed obstacles and walls (SPEC 9): the one place
that decides a contact (``Geometry.contacts``; ``sim.py`` at every sub-step, the
metrics at the logged steps) and labels it (``fault_of``).

The footprint is the oriented rectangle of ``vehicle.footprint_corners``; a point's
distance to it is ``hypot(max(|qx| - L/2, 0), max(|qy| - W/2, 0))`` in the chair frame.
A body disc is hit when that distance is below its radius (clearance = distance - r).
A wall polygon (convex or not; two vertices = a segment) is hit when an edge crosses
the rectangle or one contains the other. A contact is ``struck`` unless the chair moves
towards the other one faster than ``FAULT_SPEED``; then ``at_fault`` if the other one
had been in the world for the chair's ``stopping_time``, else ``unseen`` (passive
motion safety, Bouraine, Fraichard & Salhi 2012).

Details: ``docs/internals.md`` (Contacts and clearance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hawheel_core import wall_index
from hawheel_core.geometry import (
    distance_point_segment,
    point_in_polygon,
    segments_intersect,
)
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from hawheel_core.trace import ContactKind, Fault
from hawheel_core.vehicle import footprint_corners

#: Chair speed [m/s] towards the other one above which a contact is the chair's fault.
FAULT_SPEED = 0.05
_EMPTY_IDX = np.zeros(0, dtype=int)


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


def footprint_wall_clearance(pose: np.ndarray, vp: VehicleParams, segments: np.ndarray,
                             walls: tuple[np.ndarray, ...]) -> float:
    """Clearance [m] to walls: 0 when the footprint overlaps any wall polygon (also from
    inside), else the smallest edge clearance; inf without walls."""
    cl = wall_clearance(pose, vp, segments)
    if cl > 0.0:  # no edge crossing: only a polygon holding the whole footprint is hit
        corner = footprint_corners(pose, vp)[0]
        cand = wall_index.polygons_containing_box(tuple(walls), corner).tolist()
        if any(footprint_hits_polygon(pose, vp, walls[i]) for i in cand):
            return 0.0
    return cl


def nearest_footprint_point(pose: np.ndarray, vp: VehicleParams, pts: np.ndarray
                            ) -> np.ndarray:
    """World points (m, 2) of the footprint (its interior included) nearest to ``pts``."""
    loc = _to_local(pose, vp, np.asarray(pts, dtype=float).reshape(-1, 2))
    lx = np.clip(loc[:, 0], -vp.length / 2.0, vp.length / 2.0) + vp.footprint_offset
    ly = np.clip(loc[:, 1], -vp.width / 2.0, vp.width / 2.0)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.stack([pose[0] + c * lx - s * ly, pose[1] + s * lx + c * ly], axis=1)


def overlap_point(pose: np.ndarray, vp: VehicleParams, poly: np.ndarray) -> np.ndarray:
    """A point (2,) [m] where the footprint and a wall polygon overlap: a footprint
    corner inside the polygon, else a polygon vertex inside the footprint, else the
    mid-point of the crossings of their edges."""
    poly = np.asarray(poly, dtype=float)
    corners = footprint_corners(pose, vp)
    if len(poly) >= 3:
        inside = point_in_polygon(corners, poly)
        if np.any(inside):
            return corners[inside].mean(axis=0)
    d = point_footprint_distance(pose, vp, poly)
    if np.any(d == 0.0):
        return poly[d == 0.0].mean(axis=0)
    ra, rb = corners, np.roll(corners, -1, axis=0)
    pa, pb = (poly[:1], poly[1:2]) if len(poly) == 2 else (poly, np.roll(poly, -1, axis=0))
    pts = []
    for a0, a1 in zip(ra, rb, strict=True):
        for b0, b1 in zip(pa, pb, strict=True):
            da, db = a1 - a0, b1 - b0
            den = da[0] * db[1] - da[1] * db[0]
            if abs(den) < 1e-12:
                continue
            r = b0 - a0
            s_ = (r[0] * db[1] - r[1] * db[0]) / den
            u = (r[0] * da[1] - r[1] * da[0]) / den
            if -1e-9 <= s_ <= 1 + 1e-9 and -1e-9 <= u <= 1 + 1e-9:
                pts.append(a0 + s_ * da)
    return np.mean(pts, axis=0) if pts else np.asarray(pose[:2], dtype=float).copy()


def approach_speeds(pose: np.ndarray, v: float, w: float, vp: VehicleParams,
                    other: np.ndarray, other_vel: np.ndarray, inside: bool = False
                    ) -> tuple[float, float]:
    """(chair's, other's) speed [m/s] towards each other along the line from the
    footprint point nearest ``other`` (2,) to ``other`` (``inside``: ``other`` is a point
    of the overlap, the line runs from C to it); the chair's point moves at ``v`` along
    the heading plus ``w`` x its lever arm from C."""
    q = (np.asarray(other, dtype=float) if inside
         else nearest_footprint_point(pose, vp, other[None])[0])
    d = np.asarray(other, dtype=float) - q
    n = float(np.hypot(d[0], d[1]))
    if n < 1e-9:  # inside the footprint: use the line from C
        d = np.asarray(other, dtype=float) - pose[:2]
        n = float(np.hypot(d[0], d[1]))
        if n < 1e-9:
            return 0.0, 0.0
    e = d / n
    r = q - pose[:2]
    vq = v * np.array([math.cos(pose[2]), math.sin(pose[2])]) + w * np.array([-r[1], r[0]])
    ov = np.nan_to_num(np.asarray(other_vel, dtype=float))
    return float(vq @ e), float(-(ov @ e))


def emergency_decel(mp: MpcParams) -> float:
    """The chair's hardest braking [m/s^2]: ``mpc.guard_decel`` (a powered wheelchair's
    emergency stop), never less than ``mpc.a_max``; the same for every chair policy."""
    return max(float(mp.guard_decel), float(mp.a_max))


def stopping_time(speed: float, mp: MpcParams) -> float:
    """Time [s] the chair needs to notice someone and stand still from ``speed`` [m/s]:
    one control step ``tau`` (the next plan sees them) plus ``|speed| / emergency_decel``."""
    return float(mp.tau) + abs(float(speed)) / emergency_decel(mp)


def fault_of(chair_speed: float, present_s: float = math.inf,
             stop_s: float = 0.0) -> Fault:
    """The label of a contact: ``struck`` unless the chair moved towards the other one
    faster than FAULT_SPEED (``chair_speed``, ``approach_speeds``); then ``at_fault`` when
    the other one had been in the world ``present_s`` [s] >= the chair's stopping time
    ``stop_s`` [s] (``stopping_time``), else ``unseen`` (passive motion safety: a chair
    is to blame only for contacts it could have stopped short of)."""
    if chair_speed <= FAULT_SPEED:
        return Fault.STRUCK
    return Fault.AT_FAULT if present_s >= stop_s else Fault.UNSEEN


@dataclass(frozen=True)
class Hit:
    """One thing the footprint touches at a pose."""

    kind: ContactKind
    index: int
    point: np.ndarray
    """A body's or obstacle's centre, or a point of the overlap with a wall (2,) [m]."""


@dataclass(frozen=True)
class Geometry:
    """What the footprint can touch besides people: fixed obstacles and walls."""

    fixed_pos: np.ndarray
    """Obstacle centres (o, 2) [m]."""
    fixed_body: np.ndarray
    """Obstacle body radii (o,) [m] (apothem of their polygon)."""
    walls: tuple[np.ndarray, ...]
    """Wall polygons (n, 2) [m], convex or not."""
    segments: np.ndarray
    """All wall edges (S, 2, 2) [m]."""
    owner: np.ndarray
    """Wall index of each edge (S,)."""

    @classmethod
    def of(cls, walls: tuple[np.ndarray, ...], obstacles: tuple = ()) -> Geometry:
        """From wall polygons and ``world.FixedObstacle`` s."""
        ws = tuple(np.asarray(w, dtype=float).reshape(-1, 2) for w in walls)
        segs, owner = [], []
        for i, p in enumerate(ws):
            if len(p) < 2:
                continue
            e = p[None] if len(p) == 2 else np.stack([p, np.roll(p, -1, axis=0)], axis=1)
            segs.append(e)
            owner.append(np.full(len(e), i))
        fixed_pos = np.array([o.position for o in obstacles], dtype=float).reshape(-1, 2)
        fixed_body = np.array([o.radius * math.cos(math.pi / max(o.n_sides, 3))
                               for o in obstacles], dtype=float)
        return cls(fixed_pos=fixed_pos, fixed_body=fixed_body, walls=ws,
                   segments=np.concatenate(segs) if segs else np.zeros((0, 2, 2)),
                   owner=np.concatenate(owner).astype(int) if owner else _EMPTY_IDX)

    def near(self, c: np.ndarray, reach: float, p0: np.ndarray, p1: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Pedestrian (of ``p0``/``p1``), obstacle and wall indices within ``reach`` [m] of
        C (+ their radius) at either end of a step; None when nothing is."""
        cx, cy = float(c[0]), float(c[1])
        pi = oi = wi = _EMPTY_IDX
        if len(p0):
            d = np.fmin(np.hypot(p0[:, 0] - cx, p0[:, 1] - cy),
                        np.hypot(p1[:, 0] - cx, p1[:, 1] - cy))
            pi = np.flatnonzero(d < reach + BODY_RADIUS_M)  # NaN compares False
        if len(self.fixed_pos):
            d = np.hypot(self.fixed_pos[:, 0] - cx, self.fixed_pos[:, 1] - cy)
            oi = np.flatnonzero(d < reach + self.fixed_body)
        if len(self.segments):
            cand = wall_index.near(self.segments, c, reach)  # boxes: a superset
            d = distance_point_segment(np.array([cx, cy]), self.segments[cand, 0],
                                       self.segments[cand, 1])
            wi = np.unique(self.owner[cand[d < reach]])
            # C inside a wall polygon far from its edges (only those whose box holds C)
            for i in wall_index.polygons_containing_box(self.walls, c).tolist():
                if i not in wi and point_in_polygon(np.array([[cx, cy]]), self.walls[i])[0]:
                    wi = np.append(wi, i)
        if len(pi) == 0 and len(oi) == 0 and len(wi) == 0:
            return None
        return pi, oi, wi

    def contacts(self, pose: np.ndarray, vp: VehicleParams, ped: np.ndarray,
                 near: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> list[Hit]:
        """Everything (among ``near``) the footprint at ``pose`` touches: body discs of
        radius BODY_RADIUS_M about ``ped`` (J, 2), obstacle discs, wall polygons."""
        if near is None:
            return []
        hits: list[Hit] = []
        pi, oi, wi = near
        if len(pi):
            cl = disc_clearance(pose, vp, ped[pi], BODY_RADIUS_M)
            hits += [Hit(ContactKind.PEDESTRIAN, int(i), ped[i].copy())
                     for i in pi[np.nan_to_num(cl, nan=1.0) < 0.0]]
        if len(oi):
            cl = disc_clearance(pose, vp, self.fixed_pos[oi], self.fixed_body[oi])
            hits += [Hit(ContactKind.OBSTACLE, int(i), self.fixed_pos[i].copy())
                     for i in oi[cl < 0.0]]
        for i in wi:
            w = self.walls[int(i)]
            if footprint_hits_polygon(pose, vp, w):
                hits.append(Hit(ContactKind.WALL, int(i), overlap_point(pose, vp, w)))
        return hits

    def contacts_at(self, pose: np.ndarray, vp: VehicleParams, ped: np.ndarray) -> list[Hit]:
        """``contacts`` against everything (walls: those whose box meets the footprint's)."""
        ped = np.asarray(ped, dtype=float).reshape(-1, 2)
        fp = footprint_corners(pose, vp)
        near = (np.arange(len(ped)), np.arange(len(self.fixed_pos)),
                wall_index.walls_meeting_box(self.walls, fp.min(axis=0), fp.max(axis=0)))
        return self.contacts(pose, vp, ped, near)


__all__ = [
    "FAULT_SPEED",
    "Geometry",
    "Hit",
    "approach_speeds",
    "disc_clearance",
    "emergency_decel",
    "fault_of",
    "footprint_wall_clearance",
    "nearest_footprint_point",
    "overlap_point",
    "footprint_hits_polygon",
    "point_footprint_distance",
    "stopping_time",
    "wall_clearance",
]
