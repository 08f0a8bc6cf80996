"""Bags in: round trip from our simulator, bad bags, streaming (``hawheel replay``)."""

from __future__ import annotations

import csv
import dataclasses
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import api, lidar, replay, rosbag_io, rosmsg
from hawheel_core.cli import main
from hawheel_core.params import LidarParams, VehicleParams
from hawheel_core.scenario import load_world
from hawheel_core.sim import PREROLL_SCANS

SCEN = Path(__file__).resolve().parents[1] / "scenarios" / "thesis" / "6_1_5a.yaml"


@pytest.fixture(scope="module")
def live():
    w = load_world(SCEN)
    w = dataclasses.replace(w, sim=dataclasses.replace(w.sim, perception=True))
    return w, api.run_closed_loop(w, rng=np.random.default_rng(0))


def _rows(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("ros", [1, 2])
def test_bag_round_trip_gives_the_live_tracks(live, tmp_path, ros):
    w, tr = live
    bag = tmp_path / ("run.bag" if ros == 1 else "run")
    topics = rosbag_io.write_bag(bag, replay.live_frames(tr, w), w.lidar, w.robot.vehicle,
                                 ros=ros)
    out = tmp_path / "out"
    rc = main(["replay", str(bag), "--scan-topic", topics[0], "--scan-topic", topics[1],
               "--odom-topic", "/odom", "--out", str(out), "-q"])
    assert rc == 0
    rows = _rows(out / "tracks_state.csv")
    by_t: dict[int, list[dict]] = {}
    for r in rows:
        by_t.setdefault(round(float(r["t"]) / 0.2), []).append(r)
    n_cmp = 0
    for k in range(len(tr.t)):
        live_ids = tr.track_ids[k][tr.track_ids[k] >= 0]
        got = by_t.get(k + PREROLL_SCANS, [])
        assert sorted(int(r["ped_id"]) for r in got) == sorted(live_ids.tolist()), k
        for r in got:
            i = int(np.flatnonzero(tr.track_ids[k] == int(r["ped_id"]))[0])
            assert abs(float(r["x"]) - tr.track_pos[k, i, 0]) < 1e-4
            assert abs(float(r["vy"]) - tr.track_vel[k, i, 1]) < 1e-3
            assert abs(float(r["var_x"]) - tr.track_pos_cov[k, i, 0, 0]) < 1e-6
            assert 0.0 < float(r["var_vx"]) < 1.0
            n_cmp += 1
    assert n_cmp > 4 * 40   # four people tracked through most of the run
    assert main(["validate", str(out / "replay.yaml")]) == 0
    # the scenario replays the perceived people: one per live track, on their positions
    wr = load_world(out / "replay.yaml")
    assert len(wr.pedestrians) == len({int(i) for i in tr.track_ids[tr.track_ids >= 0]})
    p0 = wr.pedestrians[0]
    assert p0.behaviour == "replay" and p0.track is not None and len(p0.track.t) > 40
    assert not list(out.glob(".*"))


def _frames(n: int, t0: float = 0.0, dt: float = 0.2):
    lp, vp = LidarParams(), VehicleParams()
    room = lidar.walls_to_segments((np.array([[-5.0, -5], [8, -5], [8, 5], [-5, 5]]),))
    for k in range(n):
        pose = np.array([0.1 * k, 0.0, 0.0])
        p = np.array([[4.0 - 0.1 * k, 1.0]])
        yield t0 + k * dt, pose, 0.5, 0.0, lidar.scan(pose, vp, lp, room, p, np.full(1, 0.25))


def _write_raw(path: Path, msgs: list[tuple[str, str, float, object]], ros: int = 2) -> None:
    b = rosmsg.Builder(ros)
    from rosbags.rosbag2 import Writer
    with Writer(path, version=9) as wr:
        conns: dict[str, object] = {}
        for i, (topic, typ, t, msg) in enumerate(msgs):
            if topic not in conns:
                conns[topic] = wr.add_connection(topic, typ, typestore=b.ts)
            wr.write(conns[topic], int(t * 1e9) + i, b.serialize(msg, typ))


def _replay(tmp_path: Path, bag: Path, *extra: str) -> int:
    return main(["replay", str(bag), "--scan-topic", "/scan_0", "--odom-topic", "/odom",
                 "--out", str(tmp_path / "out"), "-q", *extra])


def test_missing_topic_and_wrong_type(tmp_path, capsys):
    bag = tmp_path / "b"
    rosbag_io.write_bag(bag, _frames(3), LidarParams(), VehicleParams())
    assert main(["replay", str(bag), "--scan-topic", "/front", "--odom-topic", "/odom",
                 "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "no topic /front (--scan-topic)" in err and "/scan_0 (sensor_msgs/msg/LaserScan)" in err
    assert "Traceback" not in err
    assert main(["replay", str(bag), "--scan-topic", "/odom", "--odom-topic", "/scan_1",
                 "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "topic /odom (--scan-topic) is nav_msgs/msg/Odometry, expected " \
           "sensor_msgs/msg/LaserScan" in err
    assert not (tmp_path / "out").exists()


def test_not_a_bag(tmp_path, capsys):
    junk = tmp_path / "junk.bag"
    junk.write_text("not a bag\n")
    assert _replay(tmp_path, junk) == 1
    err = capsys.readouterr().err
    assert "not a readable rosbag1 or rosbag2" in err and "Traceback" not in err
    assert _replay(tmp_path, tmp_path / "nothing") == 1
    assert "no such file" in capsys.readouterr().err


def test_nan_ranges_time_backwards_and_a_bad_field(tmp_path, capsys):
    b = rosmsg.Builder(2)
    lp, vp = LidarParams(), VehicleParams()
    msgs: list = [("/tf_static", rosmsg.TF_TYPE, 0.0, b.static_tf(0.0, vp))]
    for k, (t, pose, v, w, sc) in enumerate(_frames(6)):
        r = sc.ranges[0].copy()
        r[:50] = np.nan
        r[50:60] = -np.inf
        msgs.append(("/odom", rosmsg.ODOM_TYPE, t, b.odometry(t, pose, v, w)))
        stamp = t if k != 3 else 0.1          # the 4th scan goes back in time
        msgs.append(("/scan_0", rosmsg.SCAN_TYPE, t + 1e-6, b.laser_scan(stamp, 0, r, lp)))
    _write_raw(tmp_path / "b", msgs)
    assert _replay(tmp_path, tmp_path / "b") == 0
    err = capsys.readouterr().err
    assert "topic /scan_0: 300 ranges NaN, -inf or outside" in err   # 5 scans kept x 60
    assert "topic /scan_0: 1 messages skipped, header.stamp went back in time " \
           "(first: message 3 at 0.100000 s after 0.400000 s)" in err
    rows = _rows(tmp_path / "out" / "tracks.csv")
    assert rows and all(math.isfinite(float(r["x"])) for r in rows)
    # a non-finite angle_increment is an error naming the topic, message and field
    bad = b.laser_scan(0.0, 0, np.ones(10), lp)
    bad.angle_increment = float("nan")
    _write_raw(tmp_path / "c", [("/tf_static", rosmsg.TF_TYPE, 0.0, b.static_tf(0.0, vp)),
                                ("/odom", rosmsg.ODOM_TYPE, 0.0,
                                 b.odometry(0.0, np.zeros(3), 0.0, 0.0)),
                                ("/scan_0", rosmsg.SCAN_TYPE, 0.1, bad)])
    out = tmp_path / "out2"
    assert main(["replay", str(tmp_path / "c"), "--scan-topic", "/scan_0", "--odom-topic",
                 "/odom", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "topic /scan_0 message 0: field angle_increment is nan" in err
    assert not out.exists()


def test_missing_laser_transform(tmp_path, capsys):
    b = rosmsg.Builder(2)
    t, pose, v, w, sc = next(_frames(1))
    _write_raw(tmp_path / "b", [("/odom", rosmsg.ODOM_TYPE, t, b.odometry(t, pose, v, w)),
                                ("/scan_0", rosmsg.SCAN_TYPE, t,
                                 b.laser_scan(t, 0, sc.ranges[0], LidarParams()))])
    assert _replay(tmp_path, tmp_path / "b") == 1
    assert "no static transform from base_link to its frame 'laser_0'" in \
        capsys.readouterr().err


def test_reading_streams(tmp_path):
    bag = tmp_path / "long"
    rosbag_io.write_bag(bag, _frames(600, dt=0.05), LidarParams(), VehicleParams())
    tracemalloc.start()
    n = 0
    for _ in rosbag_io.read_frames(bag, ["/scan_0", "/scan_1"], "/odom"):
        n += 1
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert n == 600
    assert peak < 2.5e6    # the bag's scans alone are 600 x 2 x 819 x 4 B = 3.9 MB
