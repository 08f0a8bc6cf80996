"""Lidar perception: a scan -> pedestrian tracks and wall segments (SPEC section 4).

1. **Clustering.** Per unit, the hit points in beam order break into clusters where a
   beam hits nothing or two consecutive hits are more than ``jump`` apart
   (``jump = jump_min + 2 range sin(resolution)`` grows with the range).
2. **Pedestrian blobs.** A cluster of at least ``min_points`` whose end-to-end extent
   is at most ``2 BODY_RADIUS_M + extent_margin`` and whose points bulge from their
   chord by at least ``min_sagitta`` (a body disc is curved, a cut piece of wall is
   not) is a blob. Its centre is the least-squares circle of known radius
   BODY_RADIUS_M (Gauss-Newton on ``sum (|p - c| - r)^2`` from the centroid pushed
   ``r/2`` away from the unit). Blobs of the two units closer than ``merge_dist`` are
   averaged. Blobs on a known fixed obstacle (the map knows those) are dropped.
3. **Wall segments.** Every other cluster is split recursively at the point farthest
   from the chord while that distance exceeds ``split_tol`` (split-and-merge), then
   consecutive collinear pieces are merged back.
4. **Tracks.** Greedy nearest-neighbour association of the blobs with the previous
   tracks' predicted positions (``pos + dt vel``) within ``gate``; a matched track's
   velocity is the finite difference ``(c_k - c_{k-1}) / dt``, a new track starts at
   rest, an unmatched track is dropped.
For the MPC a wall segment becomes a thin quadrilateral extruded away from the robot.

Limitations: a pedestrian standing against a wall (or two walking shoulder to shoulder)
falls into one cluster with it and is seen as wall segments (still an obstacle, but
static); a track lost for one scan restarts at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hawheel_core.lidar import Scan
from hawheel_core.params import BODY_RADIUS_M


@dataclass(frozen=True)
class PerceptionParams:
    """Thresholds of the perception pipeline [m unless stated]."""

    jump_min: float = 0.15
    min_points: int = 3
    extent_margin: float = 0.15
    min_sagitta: float = 0.04
    merge_dist: float = 0.3
    split_tol: float = 0.05
    min_segment_points: int = 3
    gate: float = 0.6
    wall_thickness: float = 0.1


@dataclass(frozen=True)
class Tracks:
    """Perceived pedestrians."""

    ids: np.ndarray
    """Track ids (m,) int."""
    pos: np.ndarray
    """Centres (m, 2) [m]."""
    vel: np.ndarray
    """Finite-difference velocities (m, 2) [m/s]."""
    next_id: int = 0


def empty_tracks() -> Tracks:
    """No track yet."""
    return Tracks(ids=np.zeros(0, dtype=int), pos=np.zeros((0, 2)), vel=np.zeros((0, 2)))


def clusters(points: np.ndarray, ranges: np.ndarray, resolution: float,
             jump_min: float) -> list[np.ndarray]:
    """Clusters of one unit's hits, points (B, 2) in beam order (NaN = no hit)."""
    ok = np.all(np.isfinite(points), axis=1)
    d = np.linalg.norm(np.diff(points, axis=0), axis=1)
    jump = jump_min + 2.0 * np.nan_to_num(ranges[1:], posinf=0.0) * np.sin(resolution)
    brk = ~(ok[1:] & ok[:-1] & (d <= jump))
    starts = np.concatenate([[0], np.flatnonzero(brk) + 1])
    ends = np.concatenate([starts[1:], [len(points)]])
    out = []
    for a, b in zip(starts, ends, strict=True):
        c = points[a:b]
        c = c[np.all(np.isfinite(c), axis=1)]
        if len(c):
            out.append(c)
    return out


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
    m = c.mean(axis=0)
    u = m - sensor
    u = u / max(np.hypot(*u), 1e-9)
    x = m + 0.5 * radius * u
    for _ in range(iters):
        d = x - c
        n = np.maximum(np.linalg.norm(d, axis=1), 1e-9)
        res = n - radius
        jac = d / n[:, None]
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        x = x + step
        if np.hypot(*step) < 1e-6:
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


def extract(scan: Scan, fixed_pos: np.ndarray | None = None,
            fixed_radius: np.ndarray | None = None,
            pp: PerceptionParams | None = None,
            resolution: float = np.radians(0.33)) -> tuple[np.ndarray, np.ndarray]:
    """Pedestrian blob centres (m, 2) and wall segments (s, 2, 2) of a scan."""
    pp = pp or PerceptionParams()
    fpos = np.zeros((0, 2)) if fixed_pos is None else np.asarray(fixed_pos, float).reshape(-1, 2)
    frad = np.zeros(0) if fixed_radius is None else np.asarray(fixed_radius, float)
    blobs: list[np.ndarray] = []
    segs: list[np.ndarray] = []
    for u in range(scan.points.shape[0]):
        for c in clusters(scan.points[u], scan.ranges[u], resolution, pp.jump_min):
            on_fixed = False
            if len(fpos):
                m = c.mean(axis=0)
                on_fixed = bool(np.any(np.linalg.norm(fpos - m, axis=1) <= frad + 0.1))
            if is_blob(c, pp):
                if not on_fixed:
                    blobs.append(fit_disc(c, scan.origin[u]))
                continue
            if on_fixed:
                continue
            segs.extend(split_segments(c, pp.split_tol, pp.min_segment_points))
    centres = _merge_blobs(blobs, pp.merge_dist)
    seg_arr = np.asarray(segs, dtype=float).reshape(-1, 2, 2)
    return centres, seg_arr


def _merge_blobs(blobs: list[np.ndarray], dist: float) -> np.ndarray:
    out: list[list[np.ndarray]] = []
    for b in blobs:
        for group in out:
            if np.hypot(*(np.mean(group, axis=0) - b)) < dist:
                group.append(b)
                break
        else:
            out.append([b])
    return np.asarray([np.mean(g, axis=0) for g in out], dtype=float).reshape(-1, 2)


def associate(prev: Tracks, detections: np.ndarray, dt: float,
              gate: float = PerceptionParams.gate) -> Tracks:
    """New tracks from the previous ones and this scan's blob centres (m, 2)."""
    det = np.asarray(detections, dtype=float).reshape(-1, 2)
    m = len(det)
    ids = np.zeros(m, dtype=int)
    vel = np.zeros((m, 2))
    matched = np.zeros(m, dtype=bool)
    next_id = prev.next_id
    if len(prev.ids) and m:
        pred = prev.pos + dt * prev.vel
        d = np.linalg.norm(pred[:, None, :] - det[None, :, :], axis=2)
        used = np.zeros(len(prev.ids), dtype=bool)
        for flat in np.argsort(d, axis=None, kind="stable"):
            i, k = divmod(int(flat), m)
            if d[i, k] > gate:
                break
            if used[i] or matched[k]:
                continue
            used[i] = matched[k] = True
            ids[k] = prev.ids[i]
            vel[k] = (det[k] - prev.pos[i]) / dt
    for k in np.flatnonzero(~matched):
        ids[k] = next_id
        next_id += 1
    return Tracks(ids=ids, pos=det, vel=vel, next_id=next_id)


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
    "Tracks",
    "associate",
    "clusters",
    "empty_tracks",
    "extract",
    "fit_disc",
    "is_blob",
    "segments_to_polygons",
    "split_segments",
]
