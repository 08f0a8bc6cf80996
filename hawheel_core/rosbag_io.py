"""Lidar scans and odometry in and out of rosbag1 / rosbag2 files (``rosbags``).

``read_frames`` streams the bag in time order: static transforms (``tf_topic``, read
first, chains composed) give each scan frame's pose; each LaserScan becomes one unit's
beams (NaN, +-inf or out-of-range returns are no return, REP 117); scans within
``pair_s`` form one frame whose chair pose is the odometry interpolated at its time;
messages whose stamps go back in time are skipped and counted. ``write_bag`` writes
frames as ``/scan_u``, ``/odom`` and ``/tf_static`` (rosbag1, or rosbag2 with sqlite3
or mcap storage). Errors are ``BagError`` naming the topic or field.

Details: ``docs/internals.md`` (Bag reading and writing).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import rosmsg
from hawheel_core.lidar import Scan
from hawheel_core.params import LidarParams, VehicleParams

#: Scans whose stamps lie within this [s] are one frame (half a 15 Hz period).
PAIR_S = 0.03
TF_STATIC = "/tf_static"


class BagError(ValueError):
    """A bag that cannot be replayed; the message names the topic or field."""


@dataclass(frozen=True)
class Frame:
    """One scan pair with the chair pose at its time."""

    t: float
    """Time [s] (header stamp of its first scan)."""
    pose: np.ndarray
    """Chair pose (3,) in the odometry frame: x, y [m], heading [rad]."""
    scan: Scan
    """The units' beams in the odometry frame (units in ``scan_topics`` order present)."""


@dataclass
class ReadStats:
    """What reading skipped or dropped, for the report."""

    scans: int = 0
    frames: int = 0
    bad_ranges: dict[str, int] = field(default_factory=dict)
    backwards: dict[str, int] = field(default_factory=dict)
    first_backwards: dict[str, str] = field(default_factory=dict)
    no_odom: int = 0

    def notes(self) -> list[str]:
        out = [f"topic {t}: {n} ranges NaN, -inf or outside [range_min, range_max] "
               "read as no return (REP 117)" for t, n in self.bad_ranges.items() if n]
        out += [f"topic {t}: {n} messages skipped, header.stamp went back in time "
                f"(first: {self.first_backwards[t]})" for t, n in self.backwards.items()]
        if self.no_odom:
            out.append(f"{self.no_odom} scan frames before the first odometry message skipped")
        return out


def _open(path: Path) -> Any:
    from rosbags.highlevel import AnyReader
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    try:
        reader = AnyReader([path], default_typestore=rosmsg.typestore(2))
        reader.open()
    except Exception as exc:  # rosbags raises its own error types per format
        raise BagError(f"{path}: not a readable rosbag1 or rosbag2 ({exc})") from None
    return reader


def _connections(reader: Any, path: Path, topic: str, msgtype: str, option: str) -> list:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
        raise BagError(f"{path}: no topic {topic} ({option}); the bag has: "
                       + (", ".join(have) or "no topics"))
    bad = [c.msgtype for c in conns if c.msgtype != msgtype]
    if bad:
        raise BagError(f"{path}: topic {topic} ({option}) is {bad[0]}, expected {msgtype}")
    return conns


def _compose(a: tuple[float, float, float], b: tuple[float, float, float]
             ) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def _static_tf(reader: Any, tf_topic: str) -> dict[str, tuple[str, tuple[float, float, float]]]:
    """child frame -> (parent frame, planar transform) of the static transforms."""
    out: dict[str, tuple[str, tuple[float, float, float]]] = {}
    conns = [c for c in reader.connections if c.topic == tf_topic]
    if not conns:
        return out
    if conns[0].msgtype != rosmsg.TF_TYPE:
        raise BagError(f"topic {tf_topic} is {conns[0].msgtype}, expected {rosmsg.TF_TYPE}")
    for conn, _, raw in reader.messages(connections=conns):
        for tr in reader.deserialize(raw, conn.msgtype).transforms:
            t = tr.transform
            out[tr.child_frame_id.lstrip("/")] = (
                tr.header.frame_id.lstrip("/"),
                (float(t.translation.x), float(t.translation.y), rosmsg.yaw_of(t.rotation)))
    return out


def _mount(tfs: dict, frame: str, base: str, topic: str) -> tuple[float, float, float]:
    pose, f, seen = (0.0, 0.0, 0.0), frame.lstrip("/"), set()
    while f != base:
        if f not in tfs or f in seen:
            raise BagError(f"topic {topic}: no static transform from {base} to its frame "
                           f"{frame!r} (header.frame_id) in {TF_STATIC}")
        seen.add(f)
        parent, tr = tfs[f]
        pose = _compose(tr, pose)
        f = parent
    return pose


def _check_scan(msg: Any, topic: str, index: int) -> None:
    for name in ("angle_min", "angle_increment", "range_max"):
        v = float(getattr(msg, name))
        if not math.isfinite(v):
            raise BagError(f"topic {topic} message {index}: field {name} is {v}")
    if float(msg.angle_increment) == 0.0 and len(msg.ranges) > 1:
        raise BagError(f"topic {topic} message {index}: field angle_increment is 0")


def _odom_at(odoms: list[tuple[float, np.ndarray]], t: float) -> np.ndarray:
    if t <= odoms[0][0]:
        return odoms[0][1]
    for (t0, p0), (t1, p1) in zip(odoms[:-1], odoms[1:], strict=True):
        if t0 <= t <= t1:
            a = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
            yaw = p0[2] + a * math.remainder(p1[2] - p0[2], 2.0 * math.pi)
            return np.array([p0[0] + a * (p1[0] - p0[0]), p0[1] + a * (p1[1] - p0[1]), yaw])
    return odoms[-1][1]


def _frame(t: float, pose: np.ndarray, parts: list[tuple[int, Any, tuple]]) -> Frame:
    """Scan of the units in ``parts`` [(unit, LaserScan, mount)] at a chair pose."""
    b = max(len(m.ranges) for _, m, _ in parts)
    n = len(parts)
    origin, angles = np.zeros((n, 2)), np.full((n, b), np.nan)
    ranges = np.full((n, b), np.inf)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    for i, (_, m, mnt) in enumerate(sorted(parts, key=lambda q: q[0])):
        origin[i] = pose[:2] + np.array([c * mnt[0] - s * mnt[1], s * mnt[0] + c * mnt[1]])
        k = len(m.ranges)
        r = np.asarray(m.ranges, dtype=float)
        ok = np.isfinite(r) & (r >= float(m.range_min)) & (r <= float(m.range_max))
        ranges[i, :k] = np.where(ok, r, np.inf)
        angles[i, :k] = (pose[2] + mnt[2] + float(np.float32(m.angle_min))
                         + np.arange(k) * float(np.float32(m.angle_increment)))
    with np.errstate(invalid="ignore"):
        d = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
        points = origin[:, None, :] + d * np.where(np.isfinite(ranges), ranges, np.nan)[..., None]
    return Frame(t=t, pose=np.asarray(pose, float), scan=Scan(origin=origin, angles=angles,
                                                              ranges=ranges, points=points))


def read_frames(path: str | Path, scan_topics: list[str], odom_topic: str,
                stats: ReadStats | None = None, tf_topic: str = TF_STATIC,
                pair_s: float = PAIR_S) -> Iterator[Frame]:
    """Scan-pair frames of a bag, streamed in time order (module docstring)."""
    path = Path(path)
    stats = stats if stats is not None else ReadStats()
    reader = _open(path)
    try:
        sconns = {t: _connections(reader, path, t, rosmsg.SCAN_TYPE, "--scan-topic")
                  for t in scan_topics}
        oconns = _connections(reader, path, odom_topic, rosmsg.ODOM_TYPE, "--odom-topic")
        tfs = _static_tf(reader, tf_topic)
        unit_of = {c.id: (u, t) for u, t in enumerate(scan_topics) for c in sconns[t]}
        odom_ids = {c.id for c in oconns}
        base: str | None = None
        mounts: dict[str, tuple[float, float, float]] = {}
        odoms: list[tuple[float, np.ndarray]] = []
        last_t: dict[str, float] = {}
        count: dict[str, int] = {}
        pending: list[tuple[int, Any, tuple]] = []
        pending_t = 0.0
        conns = [c for t in scan_topics for c in sconns[t]] + oconns
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            topic = conn.topic
            t = rosmsg.stamp_s(msg.header.stamp)
            count[topic] = count.get(topic, 0) + 1
            if not _in_order(topic, t, count[topic] - 1, last_t, stats):
                continue
            if conn.id in odom_ids:
                base = base or (msg.child_frame_id.lstrip("/") or rosmsg.BASE_FRAME)
                odoms.append((t, _odom_pose(msg, topic, count[topic] - 1)))
                if len(odoms) > 64:
                    del odoms[:-64]
                continue
            u, _ = unit_of[conn.id]
            _check_scan(msg, topic, count[topic] - 1)
            stats.bad_ranges[topic] = stats.bad_ranges.get(topic, 0) + _bad_ranges(msg)
            stats.scans += 1
            if pending and (t - pending_t > pair_s or any(q[0] == u for q in pending)):
                yield from _flush(pending_t, pending, odoms, stats)
                pending = []
            if not pending:
                pending_t = t
            frame_id = msg.header.frame_id
            if frame_id not in mounts:
                mounts[frame_id] = _mount(tfs, frame_id, base or rosmsg.BASE_FRAME, topic)
            pending.append((u, msg, mounts[frame_id]))
        if pending:
            yield from _flush(pending_t, pending, odoms, stats)
    finally:
        reader.close()


def _in_order(topic: str, t: float, index: int, last_t: dict[str, float],
              stats: ReadStats) -> bool:
    """Whether message ``index`` of ``topic`` (stamp ``t``) is not older than the last
    one kept; an older one is counted in ``stats`` and skipped."""
    if topic in last_t and t < last_t[topic]:
        stats.backwards[topic] = stats.backwards.get(topic, 0) + 1
        stats.first_backwards.setdefault(
            topic, f"message {index} at {t:.6f} s after {last_t[topic]:.6f} s")
        return False
    last_t[topic] = t
    return True


def _odom_pose(msg: Any, topic: str, index: int) -> np.ndarray:
    """(x, y, yaw) of an odometry message; a non-finite pose is a BagError."""
    p = msg.pose.pose
    pose = np.array([p.position.x, p.position.y, rosmsg.yaw_of(p.orientation)])
    if not np.all(np.isfinite(pose)):
        raise BagError(f"topic {topic} message {index}: field pose.pose is not finite")
    return pose


def _bad_ranges(msg: Any) -> int:
    """Ranges of a scan that are NaN, -inf or outside [range_min, range_max] (+inf is the
    ordinary "no return")."""
    r = np.asarray(msg.ranges, dtype=float)
    lo, hi = float(msg.range_min), float(msg.range_max)
    with np.errstate(invalid="ignore"):
        return int(np.sum(np.isnan(r) | (r == -np.inf)
                          | (np.isfinite(r) & ((r < lo) | (r > hi)))))


def _flush(t: float, parts: list, odoms: list, stats: ReadStats) -> Iterator[Frame]:
    if not odoms:
        stats.no_odom += 1
        return
    stats.frames += 1
    yield _frame(t, _odom_at(odoms, t), parts)


def write_bag(path: str | Path, frames: Iterable[tuple[float, np.ndarray, float, float, Scan]],
              lp: LidarParams, vp: VehicleParams, ros: int = 2, storage: str = "sqlite3",
              odom_topic: str = "/odom") -> list[str]:
    """Write frames as a rosbag1 (ros=1, a ``.bag`` file) or rosbag2 (ros=2, a directory);
    returns the scan topics (``/scan_u``)."""
    path = Path(path)
    b = rosmsg.Builder(ros)
    topics = [f"/scan_{u}" for u in range(2)]
    if ros == 1:
        from rosbags.rosbag1 import Writer as Writer1
        writer: Any = Writer1(path)
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        kw = {"typestore": b.ts}
        c_tf = writer.add_connection(TF_STATIC, rosmsg.TF_TYPE, **kw)
        c_odom = writer.add_connection(odom_topic, rosmsg.ODOM_TYPE, **kw)
        c_scan = [writer.add_connection(t, rosmsg.SCAN_TYPE, **kw) for t in topics]
        first = True
        for t, pose, v, w, scan in frames:
            ns = int(round(t * 1e9))
            if first:
                writer.write(c_tf, ns, b.serialize(b.static_tf(t, vp), rosmsg.TF_TYPE))
                first = False
            writer.write(c_odom, ns, b.serialize(b.odometry(t, pose, v, w), rosmsg.ODOM_TYPE))
            for u in range(scan.ranges.shape[0]):
                msg = b.laser_scan(t, u, scan.ranges[u], lp)
                writer.write(c_scan[u], ns + 1000, b.serialize(msg, rosmsg.SCAN_TYPE))
    return topics


__all__ = ["PAIR_S", "TF_STATIC", "BagError", "Frame", "ReadStats", "read_frames", "write_bag"]
