"""Perception on recorded scans: frames of a bag -> tracks, streamed (``hawheel replay``).

Each frame (``rosbag_io.read_frames``) goes through the live loop's perception step
(``perception.extract`` with the map's walls and fixed obstacles when a scenario is
given, then ``tracker.step`` with dt the time since the previous frame), and the
confirmed tracks of the frame are handed to ``sink`` as they come, so a bag of any
length runs in bounded memory.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from hawheel_core import lidar, perception, tracker
from hawheel_core.lidar import Scan
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.rosbag_io import Frame
from hawheel_core.trace import Trace
from hawheel_core.world import World


@dataclass(frozen=True)
class MapPrior:
    """What the map knows: wall edges (S, 2, 2) [m], fixed obstacle centres (k, 2) [m]
    and radii (k,) [m]."""

    walls: np.ndarray
    fixed_pos: np.ndarray
    fixed_radius: np.ndarray


NO_MAP = MapPrior(np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0))


def track_frames(frames: Iterable[Frame], sink: Callable[[Frame, tracker.Tracks], None],
                 prior: MapPrior = NO_MAP, tp: tracker.TrackerParams | None = None,
                 pp: perception.PerceptionParams | None = None) -> int:
    """Run perception + tracking over frames; returns the number of frames."""
    st = tracker.TrackerState()
    prev_t: float | None = None
    n = 0
    for f in frames:
        a = f.scan.angles[0]
        ok = np.isfinite(a)
        res = float(abs(a[ok][1] - a[ok][0])) if ok.sum() >= 2 else np.radians(0.33)
        blobs, _ = perception.extract(f.scan, prior.fixed_pos, prior.fixed_radius, pp,
                                      resolution=res, known_walls=prior.walls)
        dt = 0.0 if prev_t is None else max(f.t - prev_t, 0.0)  # units' stamps may interleave
        st = tracker.step(st, blobs, dt, tp, scan=f.scan)
        prev_t = f.t
        sink(f, tracker.confirmed_tracks(st))
        n += 1
    return n


def map_prior(world: World) -> MapPrior:
    """The walls and fixed obstacles of a scenario's map."""
    obs = world.map.obstacles
    return MapPrior(lidar.walls_to_segments(tuple(world.map.walls)),
                    np.array([o.position for o in obs], float).reshape(-1, 2),
                    np.array([o.radius for o in obs], float))


def live_frames(trace: Trace, world: World, preroll: bool = True
                ) -> Iterator[tuple[float, np.ndarray, float, float, Scan]]:
    """(t, pose, v, w, scan) of every scan the live loop's perception saw in a run: the
    ``sim.PREROLL_SCANS`` before t = 0 (with ``preroll``; t then shifted so the first is
    0), then each step's."""
    from hawheel_core.sim import PREROLL_SCANS
    obs = world.map.obstacles
    fpos = np.array([o.position for o in obs], float).reshape(-1, 2)
    fbody = np.array([o.radius * np.cos(np.pi / max(o.n_sides, 3)) for o in obs], float)
    segs = lidar.walls_to_segments(tuple(world.map.walls))
    vp, lp = world.robot.vehicle, world.lidar
    tau = float(world.mpc.tau)
    j = len(trace.ped_ids)
    radii = np.concatenate([np.full(j, BODY_RADIUS_M), fbody])
    pose0 = np.asarray(world.robot.pose, float)
    p0, v0 = trace.ped_pos[0], np.nan_to_num(trace.ped_vel[0])
    shift = PREROLL_SCANS * tau if preroll else 0.0
    for n in range(PREROLL_SCANS, 0, -1) if preroll else ():
        t = (PREROLL_SCANS - n) * tau
        discs = np.vstack([p0 - n * tau * v0, fpos])
        yield t, pose0, 0.0, 0.0, lidar.scan(pose0, vp, lp, segs, discs, radii)
    for k in range(len(trace.t)):
        discs = np.vstack([trace.ped_pos[k], fpos])
        yield (float(trace.t[k]) + shift, trace.pose[k], float(trace.speed[k]),
               float(trace.omega[k]), lidar.scan(trace.pose[k], vp, lp, segs, discs, radii))


__all__ = ["NO_MAP", "MapPrior", "live_frames", "map_prior", "track_frames"]
