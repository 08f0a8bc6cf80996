"""Lidar perception: a scan -> pedestrian detections and wall segments (SPEC section 4).

1. Known walls: hits within ``wall_tol`` of the map's walls are left out.
2. Clustering: per unit, in beam order, broken at misses and at range jumps
   (``jump_min + 2 range sin(resolution)``).
3. Pedestrian blobs: short, curved clusters (extent, ``min_sagitta``); longer off-wall
   groups split at interior range maxima; centre by a least-squares circle of radius
   ``BODY_RADIUS_M``; the two units' blobs merged; blobs on known obstacles dropped.
4. Wall segments: split-and-merge of the other clusters; a segment that is a body's
   edge is dropped. For the MPC a segment becomes a thin quadrilateral (thesis 3.3).

Tracking is ``tracker.py``. Limitation: without the map's walls a person touching a
wall is seen as wall. Details: ``docs/internals.md`` (Lidar perception).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hawheel_core.geometry import distance_point_segment
from hawheel_core.lidar import Scan
from hawheel_core.params import BODY_RADIUS_M


@dataclass(frozen=True)
class PerceptionParams:
    """Thresholds of the perception pipeline [m unless stated] (module docstring):
    ``wall_tol`` hit-to-known-wall distance of a wall point, ``group_extent`` longest
    cluster split into bodies side by side, ``valley_depth`` least range rise at their
    junction, ``body_tol`` how far outside a found body a segment still belongs to it."""

    jump_min: float = 0.15
    min_points: int = 3
    extent_margin: float = 0.15
    min_sagitta: float = 0.04
    merge_dist: float = 0.3
    split_tol: float = 0.05
    min_segment_points: int = 3
    gate: float = 0.6
    wall_thickness: float = 0.1
    wall_tol: float = 0.04
    group_extent: float = 1.8
    valley_depth: float = 0.02
    body_tol: float = 0.05


def clusters(points: np.ndarray, ranges: np.ndarray, resolution: float,
             jump_min: float) -> list[np.ndarray]:
    """Clusters of one unit's hits, points (B, 2) in beam order (NaN = no hit)."""
    ok = np.all(np.isfinite(points), axis=1)
    if not ok.any():
        return []
    with np.errstate(invalid="ignore"):
        d = np.hypot(*np.diff(points, axis=0).T)
        jump = jump_min + 2.0 * np.nan_to_num(ranges[1:], posinf=0.0) * np.sin(resolution)
        link = ok[1:] & ok[:-1] & (d <= jump)
    before = np.concatenate([[False], link])   # linked to the previous beam
    after = np.concatenate([link, [False]])    # linked to the next beam
    starts = np.flatnonzero(ok & ~before)
    ends = np.flatnonzero(ok & ~after) + 1
    return [points[a:b] for a, b in zip(starts, ends, strict=True)]


def _chord_dist(c: np.ndarray) -> np.ndarray:
    a, b = c[0], c[-1]
    e = b - a
    n = np.hypot(*e)
    if n < 1e-12:
        return np.linalg.norm(c - a, axis=1)
    return np.abs(e[0] * (c[:, 1] - a[1]) - e[1] * (c[:, 0] - a[0])) / n


def is_blob(c: np.ndarray, pp: PerceptionParams) -> bool:
    """Pedestrian-sized and curved (module docstring, step 2)."""
    if len(c) < pp.min_points:
        return False
    if np.hypot(*(c[-1] - c[0])) > 2.0 * BODY_RADIUS_M + pp.extent_margin:
        return False
    return bool(_chord_dist(c).max() >= pp.min_sagitta)


def fit_disc(c: np.ndarray, sensor: np.ndarray, radius: float = BODY_RADIUS_M,
             iters: int = 10) -> np.ndarray:
    """Centre (2,) of the circle of given radius that best fits the points (n, 2)."""
    return fit_discs([c], np.asarray(sensor, float)[None], radius, iters)[0]


def fit_discs(cs: list[np.ndarray], sensors: np.ndarray, radius: float = BODY_RADIUS_M,
              iters: int = 10) -> np.ndarray:
    """Centres (m, 2) of the known-radius circles fitting each cluster of ``cs`` (step 3):
    Gauss-Newton on ``sum (|p - c| - r)^2``, all clusters at once (padded, weight 0)."""
    m = len(cs)
    if m == 0:
        return np.zeros((0, 2))
    n = max(len(c) for c in cs)
    pts = np.zeros((m, n, 2))
    wt = np.zeros((m, n))
    for i, c in enumerate(cs):
        pts[i, :len(c)] = c
        wt[i, :len(c)] = 1.0
    mean = (pts * wt[..., None]).sum(axis=1) / wt.sum(axis=1)[:, None]
    u = mean - sensors
    u /= np.maximum(np.hypot(u[:, 0], u[:, 1]), 1e-9)[:, None]
    x = mean + 0.5 * radius * u
    for _ in range(iters):
        d = x[:, None, :] - pts
        nrm = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-9)
        res = (nrm - radius) * wt
        jx, jy = d[..., 0] / nrm * wt, d[..., 1] / nrm * wt
        a, b_, c_ = (jx * jx).sum(1), (jx * jy).sum(1), (jy * jy).sum(1)
        gx, gy = -(jx * res).sum(1), -(jy * res).sum(1)
        det = a * c_ - b_ * b_
        det = np.where(np.abs(det) < 1e-12, np.inf, det)
        step = np.stack([(c_ * gx - b_ * gy) / det, (a * gy - b_ * gx) / det], axis=1)
        x = x + step
        if np.abs(step).max() < 1e-7:
            break
    return x


def split_segments(c: np.ndarray, tol: float, min_points: int) -> list[np.ndarray]:
    """Split-and-merge of an ordered point cluster into segments (s, 2, 2)."""
    out: list[tuple[int, int]] = []
    stack = [(0, len(c) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a + 1 < 2:
            continue
        d = _chord_dist(c[a:b + 1])
        i = int(np.argmax(d))
        if d[i] > tol and 0 < i < b - a:
            stack.append((a + i, b))
            stack.append((a, a + i))
        elif b - a + 1 >= min_points:
            out.append((a, b))
    out.sort()
    merged: list[tuple[int, int]] = []
    for a, b in out:
        if merged and merged[-1][1] == a:
            a0 = merged[-1][0]
            if _chord_dist(c[a0:b + 1]).max() <= tol:
                merged[-1] = (a0, b)
                continue
        merged.append((a, b))
    return [np.stack([c[a], c[b]]) for a, b in merged]


def known_wall_points(points: np.ndarray, walls: np.ndarray, tol: float) -> np.ndarray:
    """Hits (B, 2) within ``tol`` of a known wall edge (S, 2, 2) (NaN points: False)."""
    out = np.zeros(len(points), dtype=bool)
    ok = np.flatnonzero(np.all(np.isfinite(points), axis=1))
    if len(walls) == 0 or len(ok) == 0:
        return out
    p = points[ok]
    lo, hi = p.min(axis=0) - tol, p.max(axis=0) + tol
    smin, smax = walls.min(axis=1), walls.max(axis=1)
    w = walls[np.all((smax >= lo) & (smin <= hi), axis=1)]
    near = np.zeros(len(p), dtype=bool)
    for c in range(0, len(w), 64):
        d = distance_point_segment(p[:, None, :], w[None, c:c + 64, 0], w[None, c:c + 64, 1])
        near |= d.min(axis=1) <= tol
    out[ok] = near
    return out


def split_bodies(c: np.ndarray, sensor: np.ndarray, pp: PerceptionParams
                 ) -> list[np.ndarray] | None:
    """Pieces of a cluster (n, 2) cut at interior range maxima, if each is a blob."""
    if np.hypot(*(c[-1] - c[0])) > pp.group_extent:
        return None
    r = np.hypot(c[:, 0] - sensor[0], c[:, 1] - sensor[1])
    pieces, stack = [], [(0, len(c))]
    while stack:
        a, b = stack.pop()
        part = c[a:b]
        if is_blob(part, pp):
            pieces.append((a, part))
            continue
        if b - a < 2 * pp.min_points:
            return None
        rr, mp = r[a:b], pp.min_points
        i = mp + int(np.argmax(rr[mp:b - a - mp + 1]))
        if rr[i] - max(rr[:i].min(), rr[i:].min()) < pp.valley_depth:
            return None
        stack.extend([(a, a + i), (a + i, b)])
    return [p for _, p in sorted(pieces, key=lambda t: t[0])]


def extract(scan: Scan, fixed_pos: np.ndarray | None = None,
            fixed_radius: np.ndarray | None = None,
            pp: PerceptionParams | None = None,
            resolution: float = np.radians(0.33),
            known_walls: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pedestrian blob centres (m, 2) and wall segments (s, 2, 2) of a scan.

    ``known_walls``: the map's wall edges (S, 2, 2) [m] (step 1), or None; with them the
    segments are only what the map does not know (its walls' hits are left out)."""
    pp = pp or PerceptionParams()
    fpos = np.zeros((0, 2)) if fixed_pos is None else np.asarray(fixed_pos, float).reshape(-1, 2)
    frad = np.zeros(0) if fixed_radius is None else np.asarray(fixed_radius, float)
    kw = (np.zeros((0, 2, 2)) if known_walls is None
          else np.asarray(known_walls, float).reshape(-1, 2, 2))
    blobs: list[np.ndarray] = []
    blob_sensor: list[np.ndarray] = []
    segs: list[np.ndarray] = []
    for u in range(scan.points.shape[0]):
        pts = scan.points[u]
        on_wall = known_wall_points(pts, kw, pp.wall_tol)
        if on_wall.any():
            pts = np.where(on_wall[:, None], np.nan, pts)
        for c in clusters(pts, scan.ranges[u], resolution, pp.jump_min):
            on_fixed = False
            if len(fpos):
                m = c.mean(axis=0)
                on_fixed = bool(np.any(np.linalg.norm(fpos - m, axis=1) <= frad + 0.1))
            pieces = [c] if is_blob(c, pp) else split_bodies(c, scan.origin[u], pp)
            if pieces is not None:
                if not on_fixed:
                    blobs.extend(pieces)
                    blob_sensor.extend([scan.origin[u]] * len(pieces))
                continue
            if on_fixed:
                continue
            segs.extend(split_segments(c, pp.split_tol, pp.min_segment_points))
    fitted = fit_discs(blobs, np.asarray(blob_sensor, float).reshape(-1, 2))
    centres = _merge_blobs(list(fitted), pp.merge_dist)
    seg_arr = np.asarray(segs, dtype=float).reshape(-1, 2, 2)
    if len(centres) and len(seg_arr):  # a body's edge seen by one unit only is no wall
        d = np.linalg.norm(seg_arr[:, :, None, :] - centres[None, None], axis=3)
        on_body = np.any(np.all(d <= BODY_RADIUS_M + pp.body_tol, axis=1), axis=1)
        seg_arr = seg_arr[~on_body]
    return centres, seg_arr


def _merge_blobs(blobs: list[np.ndarray], dist: float) -> np.ndarray:
    """Greedy groups of centres closer than ``dist`` to their group's mean, averaged."""
    sums: list[list[float]] = []
    for bx, by in blobs:
        for g in sums:
            if np.hypot(g[0] / g[2] - bx, g[1] / g[2] - by) < dist:
                g[0] += bx
                g[1] += by
                g[2] += 1.0
                break
        else:
            sums.append([float(bx), float(by), 1.0])
    return np.array([[g[0] / g[2], g[1] / g[2]] for g in sums], dtype=float).reshape(-1, 2)


def segments_to_polygons(segments: np.ndarray, robot_xy: np.ndarray,
                         thickness: float = PerceptionParams.wall_thickness
                         ) -> tuple[np.ndarray, ...]:
    """Wall segments (s, 2, 2) -> quadrilaterals (4, 2) extruded away from the robot."""
    out = []
    r = np.asarray(robot_xy, dtype=float)
    for a, b in np.asarray(segments, dtype=float).reshape(-1, 2, 2):
        e = b - a
        n = np.array([-e[1], e[0]])
        ln = np.hypot(*n)
        if ln < 1e-9:
            continue
        n /= ln
        if np.dot(n, 0.5 * (a + b) - r) < 0:
            n = -n
        out.append(np.array([a, b, b + thickness * n, a + thickness * n]))
    return tuple(out)


__all__ = [
    "PerceptionParams",
    "clusters",
    "extract",
    "fit_disc",
    "fit_discs",
    "is_blob",
    "known_wall_points",
    "split_bodies",
    "segments_to_polygons",
    "split_segments",
]
