"""A closed-loop run as MCAP with ROS 2 schemas, for Foxglove / RViz (``hawheel run --mcap``).

Container: the ``mcap`` package (chunked, indexed, profile ``ros2``); messages: CDR from
``rosbags``' ROS 2 Humble type store, schemas ``ros2msg`` as rosbag2 writes them. Log
time = run time + 1 s. Topics (frames as in ``rosmsg``): ``/tf_static``, ``/tf``,
``/scan_0``, ``/scan_1``, ``/odom``, ``/plan``, ``/mpc/predicted`` and the marker arrays
``/people`` (true pedestrians), ``/tracks`` (perceived, with ``sim.perception``),
``/boxes`` (the virtual boxes the MPC kept P out of, thesis 3.2.2) and ``/walls``. A
step's markers live one step, so each array replaces the last.

Topic list with types: ``docs/internals.md`` (MCAP output).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import rosmsg
from hawheel_core.fileio import atomic_writer
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.pedestrian import box_phi0, virtual_box
from hawheel_core.trace import Trace
from hawheel_core.vehicle import point_p
from hawheel_core.world import World

#: Offset [s] of the run's t = 0 in log time.
T0_S = 1.0

CYLINDER, ARROW, LINE_STRIP, LINE_LIST, TEXT = 3, 0, 4, 5, 9


class _Out:
    def __init__(self, f: Any, b: rosmsg.Builder) -> None:
        from mcap.writer import CompressionType, Writer
        self.w = Writer(f, compression=CompressionType.ZSTD)
        self.w.start(profile="ros2", library="hawheel")
        self.b = b
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.seq = 0

    def channel(self, topic: str, msgtype: str) -> int:
        if topic not in self.channels:
            if msgtype not in self.schemas:
                self.schemas[msgtype] = self.w.register_schema(
                    name=msgtype, encoding="ros2msg", data=self.b.msgdef(msgtype).encode())
            self.channels[topic] = self.w.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self.schemas[msgtype])
        return self.channels[topic]

    def write(self, topic: str, msgtype: str, t: float, msg: Any) -> None:
        cid = self.channel(topic, msgtype)
        ns = int(round((t + T0_S) * 1e9))
        self.w.add_message(channel_id=cid, log_time=ns, publish_time=ns, sequence=self.seq,
                           data=self.b.serialize(msg, msgtype))
        self.seq += 1


def _boxes(trace: Trace, world: World, k: int) -> list[np.ndarray]:
    """The virtual boxes the MPC saw at step k (tracks with perception, else the truth)."""
    mp = world.mpc
    p = point_p(trace.pose[k], mp.eps)
    out = []
    if world.sim.perception and trace.track_ids.size:
        from hawheel_core.mpc.obstacles import cov_growth
        ok = trace.track_ids[k] >= 0
        pos, vel = trace.track_pos[k][ok], trace.track_vel[k][ok]
        grow = cov_growth(trace.track_pos_cov[k][ok])
    else:
        ok = np.all(np.isfinite(trace.ped_pos[k]), axis=1)
        pos, vel = trace.ped_pos[k][ok], np.nan_to_num(trace.ped_vel[k][ok])
        grow = np.zeros(len(pos))
    for c, v, g in zip(pos, vel, grow, strict=True):
        out.append(virtual_box(c, mp.ped_radius + mp.ped_margin + g, mp.ped_sides,
                               box_phi0(v, c, p, mp.v_still)))
    return out


def _people(b: rosmsg.Builder, t: float, life: float, ids: list[str], pos: np.ndarray,
            ns: str, rgba: tuple[float, float, float, float],
            vel: np.ndarray | None = None) -> Any:
    items = []
    for i, (name, c) in enumerate(zip(ids, pos, strict=True)):
        if not np.all(np.isfinite(c)):
            continue
        items.append(b.marker(t, ns, 3 * i, CYLINDER, pose=(c[0], c[1], 0.0),
                              scale=(2 * BODY_RADIUS_M, 2 * BODY_RADIUS_M, 1.7), rgba=rgba,
                              lifetime=life))
        items.append(b.marker(t, ns, 3 * i + 1, TEXT, pose=(c[0], c[1], 0.0),
                              scale=(0.3, 0.3, 0.3), rgba=(1, 1, 1, 1), text=name,
                              lifetime=life))
        if vel is not None:
            items.append(b.marker(t, ns, 3 * i + 2, ARROW,
                                  points=np.array([c, c + vel[i]]), scale=(0.05, 0.1, 0.1),
                                  rgba=rgba, lifetime=life))
    return b.markers(items)


def write_run(path: str | Path, trace: Trace, world: World) -> None:
    """Write a run as MCAP (module docstring), atomically (``fileio.atomic_writer``)."""
    from hawheel_core.replay import live_frames
    path = Path(path)
    b = rosmsg.Builder(2)
    tau = float(world.mpc.tau)
    with atomic_writer(path, what="--mcap") as f:
        out = _Out(f, b)
        vp, lp = world.robot.vehicle, world.lidar
        out.write("/tf_static", rosmsg.TF_TYPE, 0.0, b.static_tf(0.0, vp))
        walls = [b.marker(0.0, "walls", i, LINE_LIST,
                          points=np.concatenate([w, np.roll(w, -1, axis=0)], axis=1)
                          .reshape(-1, 2), scale=(0.05, 0.05, 0.05),
                          rgba=(0.6, 0.6, 0.6, 1.0))
                 for i, w in enumerate(np.asarray(x, float) for x in world.map.walls)]
        out.write("/walls", rosmsg.MARKERS_TYPE, 0.0, b.markers(walls))
        plan = trace.plan
        if plan is not None and len(plan.samples):
            pts = np.asarray(plan.samples)[:, [1, 2, 3]]
        else:
            wp = np.asarray(trace.waypoints, float).reshape(-1, 3)
            pts = np.vstack([trace.pose[:1], np.nan_to_num(wp)])
        out.write("/plan", rosmsg.PATH_TYPE, 0.0, b.path(0.0, pts))
        frames = live_frames(trace, world, preroll=False)
        for k, (t, pose, v, w, scan) in enumerate(frames):
            _step(out, b, trace, world, k, t, pose, v, w, scan, tau, lp)
        out.w.finish()


def _step(out: _Out, b: rosmsg.Builder, trace: Trace, world: World, k: int, t: float,
          pose: np.ndarray, v: float, w: float, scan: Any, tau: float, lp: Any) -> None:
    out.write("/tf", rosmsg.TF_TYPE, t, b.tf([b.transform(t, rosmsg.ODOM_FRAME,
                                                          rosmsg.BASE_FRAME, *pose)]))
    out.write("/odom", rosmsg.ODOM_TYPE, t, b.odometry(t, pose, v, w))
    for u in range(scan.ranges.shape[0]):
        out.write(f"/scan_{u}", rosmsg.SCAN_TYPE, t, b.laser_scan(t, u, scan.ranges[u], lp))
    pred = np.asarray(trace.predicted[k], float).reshape(-1, 2) if len(trace.predicted) else \
        np.zeros((0, 2))
    out.write("/mpc/predicted", rosmsg.PATH_TYPE, t,
              b.path(t, np.column_stack([pred, np.zeros(len(pred))])))
    life = 1.5 * tau
    out.write("/people", rosmsg.MARKERS_TYPE, t,
              _people(b, t, life, list(trace.ped_ids), trace.ped_pos[k], "people",
                      (0.2, 0.4, 1.0, 0.8)))
    if trace.track_ids.size:
        ok = trace.track_ids[k] >= 0
        out.write("/tracks", rosmsg.MARKERS_TYPE, t,
                  _people(b, t, life, [f"track {i}" for i in trace.track_ids[k][ok]],
                          trace.track_pos[k][ok], "tracks", (1.0, 0.5, 0.0, 0.6),
                          vel=trace.track_vel[k][ok]))
    boxes = [b.marker(t, "boxes", i, LINE_STRIP, points=np.vstack([bx, bx[:1]]),
                      scale=(0.03, 0.03, 0.03), rgba=(1.0, 0.2, 0.2, 1.0), lifetime=life)
             for i, bx in enumerate(_boxes(trace, world, k))]
    out.write("/boxes", rosmsg.MARKERS_TYPE, t, b.markers(boxes))


__all__ = ["T0_S", "write_run"]
