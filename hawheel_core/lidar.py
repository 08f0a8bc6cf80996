"""Simulated SICK TiM561 pair: vectorised 2-D ray casting (SPEC section 4).

Unit 0 sits on the footprint's front-left corner facing +45 deg from the heading, unit
1 on the rear-right corner facing -135 deg; 270 deg each, together 360 deg, neither
seeing the chair's body. Beams: ``round(fov / resolution) + 1``, evenly across the
field of view. All beams at once, exact intersections with wall segments and with
discs; no hit within ``range_max`` gives range ``inf`` and a NaN point. :func:`scan`
takes the candidate edges from the spatial index (``wall_index``) and tests each only
against the beams within the angle it subtends, so a map of thousands of edges costs
about the beams' depth in edges. Fixed obstacles are solid discs of their polygon's
inscribed radius (thesis 3.3), the same bodies ``collision.py`` uses.

Details: ``docs/internals.md`` (Simulated lidar).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hawheel_core import wall_index
from hawheel_core.geometry import distance_point_segment
from hawheel_core.params import LidarParams, VehicleParams
from hawheel_core.vehicle import footprint_corners

#: Unit axes relative to the heading [rad]: front-left +45 deg, rear-right -135 deg.
UNIT_YAW = (np.pi / 4.0, -3.0 * np.pi / 4.0)
#: Footprint corner of each unit (index into ``vehicle.footprint_corners``).
UNIT_CORNER = (1, 3)


@dataclass(frozen=True)
class Scan:
    """One scan of both units."""

    origin: np.ndarray
    """Unit positions (2, 2) [m]."""
    angles: np.ndarray
    """World beam angles (2, B) [rad]."""
    ranges: np.ndarray
    """Ranges (2, B) [m]; inf where nothing was hit within range."""
    points: np.ndarray
    """Hit points (2, B, 2) [m]; NaN where nothing was hit."""


def beam_count(lp: LidarParams) -> int:
    """Beams per unit."""
    return int(round(lp.fov / lp.resolution)) + 1


def beam_offsets(lp: LidarParams) -> np.ndarray:
    """Beam angles (B,) [rad] relative to a unit's axis."""
    return np.linspace(-lp.fov / 2.0, lp.fov / 2.0, beam_count(lp))


def mount_poses(pose: np.ndarray, vp: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Unit positions (2, 2) [m] and axis angles (2,) [rad] for a chair pose."""
    corners = footprint_corners(pose, vp)
    origin = corners[list(UNIT_CORNER)]
    yaw = float(pose[2]) + np.asarray(UNIT_YAW)
    return origin, yaw


def walls_to_segments(polygons: tuple[np.ndarray, ...] | list[np.ndarray]) -> np.ndarray:
    """Closed polygons -> their edges (S, 2, 2) [m] (start, end), in polygon order.

    An edge that two polygons share with their interiors on either side (it appears
    reversed once both are counter-clockwise, e.g. between two triangles of a traced
    map) lies inside the walls' union: nothing outside can reach it, and it is dropped.
    Polygons of equal vertex count are handled together (a traced map has thousands).
    """
    polys = [np.asarray(p, dtype=float).reshape(-1, 2) for p in polygons]
    counts = np.array([len(p) for p in polys], dtype=np.int64)
    parts: list[np.ndarray | None] = [None] * len(polys)
    for n in np.unique(counts[counts >= 2]).tolist():
        idx = np.flatnonzero(counts == n)
        p = np.stack([polys[i] for i in idx])  # (k, n, 2)
        if n == 2:  # open walls: one segment each
            e = p[:, None]
        else:
            area = np.sum(p[..., 0] * np.roll(p[..., 1], -1, axis=1)
                          - np.roll(p[..., 0], -1, axis=1) * p[..., 1], axis=1)
            p = np.where((area < 0.0)[:, None, None], p[:, ::-1], p)
            e = np.stack([p, np.roll(p, -1, axis=1)], axis=2)  # (k, n, 2, 2)
        for j, i in enumerate(idx.tolist()):
            parts[i] = e[j]
    segs = [e for e in parts if e is not None]
    if not segs:
        return np.zeros((0, 2, 2))
    out = np.concatenate(segs, axis=0)
    closed = np.repeat([len(e) > 1 or counts[i] > 2 for i, e in
                        ((i, e) for i, e in enumerate(parts) if e is not None)],
                       [len(e) for e in segs])
    if len(segs) > 1 and closed.any():
        flat = np.ascontiguousarray(out.reshape(-1, 4))
        rev = np.ascontiguousarray(out[:, ::-1].reshape(-1, 4))
        key = np.dtype((np.void, 32))
        inner = np.isin(rev.view(key).ravel(), flat[closed].view(key).ravel()) & closed
        out = out[~inner]
    return out


def _cast_segments_one_origin(o: np.ndarray, dirs: np.ndarray, segments: np.ndarray
                              ) -> np.ndarray:
    """Nearest segment hit (R,) [m] of rays from one origin (2,); inf where none. The
    numerator of t depends on the segment only, so it is computed once per segment."""
    ax = segments[:, 0, 0] - o[0]
    ay = segments[:, 0, 1] - o[1]
    ex = segments[:, 1, 0] - segments[:, 0, 0]
    ey = segments[:, 1, 1] - segments[:, 0, 1]
    tn = ax * ey - ay * ex
    dx, dy = dirs[:, 0:1], dirs[:, 1:2]
    den = dx * ey - dy * ex
    sn = ax * dy - ay * dx
    with np.errstate(divide="ignore", invalid="ignore"):
        t = tn / den
        s = sn / den
    t[~((t > 0.0) & (s >= 0.0) & (s <= 1.0))] = np.inf  # also drops parallel (NaN, inf)
    return t.min(axis=1)


def cast_rays(origins: np.ndarray, dirs: np.ndarray, segments: np.ndarray,
              discs_c: np.ndarray, discs_r: np.ndarray, range_max: float) -> np.ndarray:
    """Ranges (R,) [m] of rays from origins (R, 2) (or one (1, 2)) along unit dirs (R, 2).

    ``segments`` (S, 2, 2), discs centres (D, 2) and radii (D,); inf where no hit
    within ``range_max``. NaN disc centres are ignored.
    """
    n = len(dirs)
    best = np.full(n, np.inf)
    ox, oy = origins[:, 0:1], origins[:, 1:2]
    dx, dy = dirs[:, 0:1], dirs[:, 1:2]
    if len(segments) and len(origins) == 1:
        best = np.minimum(best, _cast_segments_one_origin(origins[0], dirs, segments))
    elif len(segments):
        ax, ay = segments[None, :, 0, 0], segments[None, :, 0, 1]
        ex = segments[None, :, 1, 0] - ax
        ey = segments[None, :, 1, 1] - ay
        wx, wy = ax - ox, ay - oy
        den = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / den
            t = (wx * ey - wy * ex) * inv
            s = (wx * dy - wy * dx) * inv
        ok = (den != 0.0) & (t > 0.0) & (s >= 0.0) & (s <= 1.0)
        t = np.where(ok, t, np.inf)
        best = np.minimum(best, t.min(axis=1))
    if len(discs_c):
        c = np.asarray(discs_c, dtype=float)
        r = np.asarray(discs_r, dtype=float)
        keep = np.all(np.isfinite(c), axis=1)
        c, r = c[keep], r[keep]
        if len(c):
            cx = c[None, :, 0] - ox
            cy = c[None, :, 1] - oy
            proj = dx * cx + dy * cy
            dist2 = cx * cx + cy * cy
            disc = r[None, :] ** 2 - dist2 + proj * proj
            with np.errstate(invalid="ignore"):
                root = np.sqrt(disc)
            t = proj - root
            inside = dist2 <= r[None, :] ** 2
            t = np.where(inside, 0.0, t)
            ok = inside | ((disc >= 0.0) & (t > 0.0))
            t = np.where(ok, t, np.inf)
            best = np.minimum(best, t.min(axis=1))
    best[best > range_max] = np.inf
    return best


@functools.lru_cache(maxsize=8)
def _beam_table(fov: float, resolution: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    off = np.linspace(-fov / 2.0, fov / 2.0, int(round(fov / resolution)) + 1)
    cs, sn = np.cos(off), np.sin(off)
    for a in (off, cs, sn):
        a.setflags(write=False)
    return off, cs, sn


def _cast_discs_sorted(o: np.ndarray, yaw: float, off: np.ndarray, dirs: np.ndarray,
                       centres: np.ndarray, radii: np.ndarray, best: np.ndarray) -> None:
    """Discs against one unit's fan of beams (angles ``yaw + off``, off increasing): each
    disc only meets the beams within its angular half-width ``asin(r / d)``."""
    for c, r in zip(centres, radii, strict=True):
        if not np.all(np.isfinite(c)):
            continue
        d = c - o
        dist = math.hypot(d[0], d[1])
        if dist <= r:
            best[:] = 0.0
            return
        bearing = math.remainder(math.atan2(d[1], d[0]) - yaw, 2.0 * math.pi)
        half = math.asin(r / dist)
        # beams whose relative angle is within bearing +- half (mod 2 pi)
        shifts = [0.0]
        if bearing - half < -math.pi:
            shifts.append(2.0 * math.pi)
        if bearing + half > math.pi:
            shifts.append(-2.0 * math.pi)
        for shift in shifts:
            lo = np.searchsorted(off, bearing + shift - half, side="left")
            hi = np.searchsorted(off, bearing + shift + half, side="right")
            if hi <= lo:
                continue
            dd = dirs[lo:hi]
            proj = dd[:, 0] * d[0] + dd[:, 1] * d[1]
            disc = r * r - dist * dist + proj * proj
            ok = (disc >= 0.0) & (proj > 0.0)
            t = np.where(ok, proj - np.sqrt(np.maximum(disc, 0.0)), np.inf)
            np.minimum(best[lo:hi], t, out=best[lo:hi])


def _fan_pairs(o: np.ndarray, yaw: float, off: np.ndarray, segs: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """(segment, beam) index pairs: the beams (angles ``yaw + off``, off increasing) whose
    direction lies within the angle each segment subtends at ``o`` (padded by 1e-9 rad),
    the only beams that can meet it."""
    rel = segs - o
    ang = np.arctan2(rel[..., 1], rel[..., 0]) - yaw
    ang = np.mod(ang + np.pi, 2.0 * np.pi) - np.pi  # (S, 2) in [-pi, pi)
    lo, hi = ang.min(axis=1), ang.max(axis=1)
    wrap = hi - lo > np.pi  # the short arc crosses +-pi: [hi, pi) and [-pi, lo]
    pad = 1e-9
    a0 = np.where(wrap, hi, lo) - pad
    a1 = np.where(wrap, np.pi, hi) + pad
    b1 = np.where(wrap, lo + pad, -np.inf)
    i0 = np.searchsorted(off, a0, side="left")
    i1 = np.searchsorted(off, a1, side="right")
    j1 = np.searchsorted(off, b1, side="right")  # second range [0, j1) when wrapped
    sid = np.concatenate([np.arange(len(segs)), np.arange(len(segs))])
    first = np.concatenate([i0, np.zeros_like(j1)])
    count = np.maximum(np.concatenate([i1 - i0, j1]), 0)
    seg = np.repeat(sid, count)
    beam = np.repeat(first - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))
    return seg, beam


def _cast_segments_fan(o: np.ndarray, yaw: float, off: np.ndarray, dirs: np.ndarray,
                       segs: np.ndarray, best: np.ndarray) -> None:
    """Segments against one unit's fan of beams, each only against the beams of
    :func:`_fan_pairs` (same t and s as :func:`_cast_segments_one_origin`)."""
    if not len(segs):
        return
    seg, beam = _fan_pairs(o, yaw, off, segs)
    ax = segs[seg, 0, 0] - o[0]
    ay = segs[seg, 0, 1] - o[1]
    ex = segs[seg, 1, 0] - segs[seg, 0, 0]
    ey = segs[seg, 1, 1] - segs[seg, 0, 1]
    tn = ax * ey - ay * ex
    dx, dy = dirs[beam, 0], dirs[beam, 1]
    den = dx * ey - dy * ex
    sn = ax * dy - ay * dx
    with np.errstate(divide="ignore", invalid="ignore"):
        t = tn / den
        s = sn / den
    ok = (t > 0.0) & (s >= 0.0) & (s <= 1.0)
    np.minimum.at(best, beam[ok], t[ok])


def scan(pose: np.ndarray, vp: VehicleParams, lp: LidarParams, segments: np.ndarray,
         discs_c: np.ndarray, discs_r: np.ndarray) -> Scan:
    """Scan of both units at a chair pose against segments and discs (see module doc)."""
    origin, yaw = mount_poses(pose, vp)
    off, cs, sn = _beam_table(float(lp.fov), float(lp.resolution))
    b = len(off)
    ranges = np.empty((2, b))
    points = np.empty((2, b, 2))
    angles = yaw[:, None] + off[None, :]
    dc = np.asarray(discs_c, dtype=float).reshape(-1, 2)
    dr = np.asarray(discs_r, dtype=float).reshape(-1)
    for u in range(2):
        cy, sy = np.cos(yaw[u]), np.sin(yaw[u])
        dirs = np.stack([cy * cs - sy * sn, sy * cs + cy * sn], axis=1)
        o = origin[u]
        best = np.full(b, np.inf)
        if len(segments):  # edges out of range cannot be hit (index, then exact)
            segs = segments[wall_index.near(segments, o, lp.range_max)]
            segs = segs[distance_point_segment(o, segs[:, 0], segs[:, 1]) <= lp.range_max]
            _cast_segments_fan(o, float(yaw[u]), off, dirs, segs, best)
        _cast_discs_sorted(o, float(yaw[u]), off, dirs, dc, dr, best)
        best[best > lp.range_max] = np.inf
        ranges[u] = best
        points[u] = o + dirs * np.where(np.isfinite(best), best, np.nan)[:, None]
    return Scan(origin=origin, angles=angles, ranges=ranges, points=points)


__all__ = [
    "UNIT_CORNER",
    "UNIT_YAW",
    "Scan",
    "beam_count",
    "beam_offsets",
    "cast_rays",
    "mount_poses",
    "scan",
    "walls_to_segments",
]
