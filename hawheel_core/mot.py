"""Tracking quality against ground truth: CLEAR-MOT and estimation errors per run.

CLEAR-MOT (Bernardin and Stiefelhagen 2008) frame by frame with threshold ``max_dist``
[m]: a person keeps last frame's hypothesis while both are present and within
``max_dist``; the rest are matched by least total distance (``linear_sum_assignment``);
a match to another hypothesis than the person's last is an identity switch; unmatched
people are misses, unmatched hypotheses false positives. ``MOTA = 1 - (FN + FP + IDSW)
/ GT`` (None without people), ``MOTP`` the mean match distance; position and velocity
RMSE over the matches. The ground truth is the people in view at each step (within a
unit's range, not behind a wall or fixed obstacle: ``in_view``); people hidden by other
people count (the tracker is to coast through that).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from hawheel_core import lidar
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.trace import Trace
from hawheel_core.world import World

#: Match threshold [m] of CLEAR-MOT (a body diameter; 0.1 .. 2).
MATCH_DIST_M = 0.5


@dataclass(frozen=True)
class MotResult:
    """CLEAR-MOT counts and errors of a sequence of frames."""

    gt: int
    matches: int
    misses: int
    false_positives: int
    id_switches: int
    dist_sum: float
    pos_sq_sum: float
    vel_sq_sum: float

    @property
    def mota(self) -> float | None:
        """1 - (FN + FP + IDSW) / GT, None without ground truth."""
        if self.gt == 0:
            return None
        return 1.0 - (self.misses + self.false_positives + self.id_switches) / self.gt

    @property
    def motp_m(self) -> float | None:
        """Mean match distance [m], None without matches."""
        return self.dist_sum / self.matches if self.matches else None

    @property
    def pos_rmse_m(self) -> float | None:
        return float(np.sqrt(self.pos_sq_sum / self.matches)) if self.matches else None

    @property
    def vel_rmse_mps(self) -> float | None:
        return float(np.sqrt(self.vel_sq_sum / self.matches)) if self.matches else None

    def as_dict(self) -> dict[str, float | int | None]:
        """The JSON fields (``hawheel run``'s ``perception`` object)."""
        return {"mota": self.mota, "motp_m": self.motp_m, "id_switches": self.id_switches,
                "pos_rmse_m": self.pos_rmse_m, "vel_rmse_mps": self.vel_rmse_mps,
                "gt": self.gt, "matches": self.matches, "misses": self.misses,
                "false_positives": self.false_positives}


def _match_frame(gt_ids: np.ndarray, gt_pos: np.ndarray, hyp_ids: np.ndarray,
                 hyp_pos: np.ndarray, prev: dict[int, int], max_dist: float
                 ) -> list[tuple[int, int, float]]:
    """Matches (gt index, hyp index, distance) of one frame (module docstring, 1-2)."""
    d = np.linalg.norm(gt_pos[:, None, :] - hyp_pos[None, :, :], axis=2)
    out = []
    g_used = np.zeros(len(gt_ids), dtype=bool)
    h_used = np.zeros(len(hyp_ids), dtype=bool)
    hyp_index = {int(h): i for i, h in enumerate(hyp_ids)}
    for gi, o in enumerate(gt_ids):
        hi = hyp_index.get(prev.get(int(o), -1))
        if hi is not None and not h_used[hi] and d[gi, hi] <= max_dist:
            out.append((gi, hi, float(d[gi, hi])))
            g_used[gi] = h_used[hi] = True
    gi_f, hi_f = np.flatnonzero(~g_used), np.flatnonzero(~h_used)
    if len(gi_f) and len(hi_f):
        sub = d[np.ix_(gi_f, hi_f)]
        cost = np.where(sub <= max_dist, sub, 1e6)
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols, strict=True):
            if sub[r, c] <= max_dist:
                out.append((int(gi_f[r]), int(hi_f[c]), float(sub[r, c])))
    return out


def clear_mot(frames: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                 np.ndarray]], max_dist: float = MATCH_DIST_M) -> MotResult:
    """CLEAR-MOT over frames of (gt ids (g,), gt pos (g, 2), gt vel (g, 2), hyp ids (h,),
    hyp pos (h, 2), hyp vel (h, 2)) (module docstring)."""
    prev: dict[int, int] = {}   # last frame's matches
    last: dict[int, int] = {}   # the hypothesis each person was last matched to, ever
    gt = matches = fn = fp = idsw = 0
    dsum = psq = vsq = 0.0
    for g_ids, g_pos, g_vel, h_ids, h_pos, h_vel in frames:
        m = _match_frame(np.asarray(g_ids), np.asarray(g_pos, float).reshape(-1, 2),
                         np.asarray(h_ids), np.asarray(h_pos, float).reshape(-1, 2),
                         prev, max_dist)
        gt += len(g_ids)
        matches += len(m)
        fn += len(g_ids) - len(m)
        fp += len(h_ids) - len(m)
        prev = {}
        for gi, hi, dist in m:
            o, h = int(g_ids[gi]), int(h_ids[hi])
            if o in last and last[o] != h:
                idsw += 1
            last[o] = prev[o] = h
            dsum += dist
            psq += dist * dist
            dv = np.asarray(h_vel[hi], float) - np.asarray(g_vel[gi], float)
            vsq += float(dv @ dv)
    return MotResult(gt, matches, fn, fp, idsw, dsum, psq, vsq)


def in_view(pose: np.ndarray, people: np.ndarray, world: World) -> np.ndarray:
    """People (n, 2) a lidar unit could see at a chair pose but for other people: within
    range of a unit and not behind a wall or fixed obstacle (the line to their centre is
    clear), present (finite)."""
    ok = np.all(np.isfinite(people), axis=1)
    origin, _ = lidar.mount_poses(pose, world.robot.vehicle)
    segs = lidar.walls_to_segments(tuple(world.map.walls))
    obs = world.map.obstacles
    fpos = np.array([o.position for o in obs], float).reshape(-1, 2)
    frad = np.array([o.radius * np.cos(np.pi / max(o.n_sides, 3)) for o in obs], float)
    seen = np.zeros(len(people), dtype=bool)
    idx = np.flatnonzero(ok)
    rmax = float(world.lidar.range_max)
    for o in origin:
        d = people[idx] - o
        dist = np.hypot(d[:, 0], d[:, 1])
        dirs = d / np.maximum(dist, 1e-9)[:, None]
        hit = lidar.cast_rays(o[None], dirs, segs, fpos, frad, np.inf)
        seen[idx] |= (dist <= rmax) & (hit >= dist - BODY_RADIUS_M)
    return seen


def trace_frames(trace: Trace, world: World) -> list[tuple[np.ndarray, ...]]:
    """Frames of a run with perception: the people in view (``in_view``; ground truth,
    index = id) against the confirmed tracks of each step."""
    frames = []
    pose = np.asarray(trace.pose)
    tid = np.asarray(trace.track_ids)
    for k in range(len(pose)):
        p, v = trace.ped_pos[k], trace.ped_vel[k]
        ok = in_view(pose[k], p, world)
        g = np.flatnonzero(ok)
        h = np.flatnonzero(tid[k] >= 0) if k < len(tid) else np.zeros(0, dtype=int)
        frames.append((g, p[g], v[g], tid[k][h] if len(h) else np.zeros(0, dtype=int),
                       trace.track_pos[k][h] if len(h) else np.zeros((0, 2)),
                       trace.track_vel[k][h] if len(h) else np.zeros((0, 2))))
    return frames


def perception_metrics(trace: Trace, world: World) -> dict[str, float | int | None]:
    """``hawheel run``'s ``perception`` object of a run with ``sim.perception``."""
    return clear_mot(trace_frames(trace, world)).as_dict()


__all__ = ["MATCH_DIST_M", "MotResult", "clear_mot", "in_view", "perception_metrics",
           "trace_frames"]
