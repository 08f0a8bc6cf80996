"""hawheel run --mcap: the run as MCAP, read back with the mcap reader and rosbags."""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from hawheel_core import api, lidar, mcap_out, rosmsg
from hawheel_core.cli import main
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.scenario import load_world

THESIS = Path(__file__).resolve().parents[1] / "scenarios" / "thesis"


def _read(path: Path):
    ts = rosmsg.typestore(2)
    out: dict[str, list] = {}
    schemas = {}
    with open(path, "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        for schema, channel, message in r.iter_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            schemas[channel.topic] = schema.name
            out.setdefault(channel.topic, []).append(
                (message.log_time, ts.deserialize_cdr(message.data, schema.name)))
    return schemas, out


@pytest.fixture(scope="module")
def run():
    w = load_world(THESIS / "6_1_5b.yaml")        # walls and a pedestrian
    w = dataclasses.replace(w, sim=dataclasses.replace(w.sim, perception=True))
    return w, api.run_closed_loop(w, rng=np.random.default_rng(0))


def test_mcap_reads_back(run, tmp_path):
    w, tr = run
    path = tmp_path / "run.mcap"
    mcap_out.write_run(path, tr, w)
    schemas, msgs = _read(path)
    k = len(tr.t)
    assert schemas["/scan_0"] == "sensor_msgs/msg/LaserScan"
    assert schemas["/odom"] == "nav_msgs/msg/Odometry"
    assert schemas["/tf"] == schemas["/tf_static"] == "tf2_msgs/msg/TFMessage"
    assert schemas["/plan"] == "nav_msgs/msg/Path"
    assert schemas["/people"] == "visualization_msgs/msg/MarkerArray"
    counts = Counter({t: len(v) for t, v in msgs.items()})
    for topic in ("/tf", "/odom", "/scan_0", "/scan_1", "/mpc/predicted", "/people",
                  "/tracks", "/boxes"):
        assert counts[topic] == k, topic
    assert counts["/tf_static"] == counts["/walls"] == counts["/plan"] == 1
    # odometry = the trace's poses, log times = t + T0
    for i in (0, k // 2, k - 1):
        t_ns, od = msgs["/odom"][i]
        assert t_ns == round((tr.t[i] + mcap_out.T0_S) * 1e9)
        p = od.pose.pose
        assert p.position.x == pytest.approx(tr.pose[i, 0])
        assert rosmsg.yaw_of(p.orientation) == pytest.approx(tr.pose[i, 2])
    # a scan = the lidar simulated at that pose (float32); beams in the laser frame
    i = k // 2
    segs = lidar.walls_to_segments(tuple(w.map.walls))
    sc = lidar.scan(tr.pose[i], w.robot.vehicle, w.lidar, segs, tr.ped_pos[i],
                    np.full(len(tr.ped_ids), BODY_RADIUS_M))
    got = np.asarray(msgs["/scan_1"][i][1].ranges)
    np.testing.assert_allclose(got, sc.ranges[1].astype(np.float32))
    assert msgs["/scan_1"][i][1].header.frame_id == "laser_1"
    st = msgs["/tf_static"][0][1].transforms
    mount = rosmsg.unit_mounts(w.robot.vehicle)
    assert [x.child_frame_id for x in st] == ["laser_0", "laser_1"]
    assert st[1].transform.translation.x == pytest.approx(mount[1, 0])
    # one cylinder per person, one box per track the MPC saw
    people = msgs["/people"][i][1].markers
    assert sum(m.type == mcap_out.CYLINDER for m in people) == len(tr.ped_ids)
    n_tracks = int((tr.track_ids[i] >= 0).sum())
    assert len(msgs["/boxes"][i][1].markers) == n_tracks
    assert len(msgs["/walls"][0][1].markers) == len(w.map.walls)
    pred = msgs["/mpc/predicted"][i][1].poses
    assert len(pred) == w.mpc.horizon + 1
    assert pred[3].pose.position.x == pytest.approx(tr.predicted[i, 3, 0])


def test_run_cli_mcap(tmp_path, capsys):
    path = tmp_path / "r.mcap"
    assert main(["run", str(THESIS / "6_1_3.yaml"), "--mcap", str(path), "-q"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["success"]
    schemas, msgs = _read(path)
    assert len(msgs["/odom"]) == res["steps"]
    assert "/tracks" not in msgs             # no perception: no tracks
    # Foxglove's own ROS 2 decoder reads every message with the schemas in the file
    from mcap_ros2.decoder import DecoderFactory
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        n = Counter()
        for _, channel, _, msg in r.iter_decoded_messages():
            n[channel.topic] += 1
            if channel.topic == "/scan_0":
                assert msg.header.frame_id == "laser_0" and len(msg.ranges) == 819
    assert n["/scan_0"] == n["/boxes"] == res["steps"]
    assert main(["run", str(THESIS / "6_1_3.yaml"), "--mcap",
                 str(tmp_path / "nowhere" / "r.mcap"), "-q"]) == 1
    assert "--mcap" in capsys.readouterr().err
    assert not list(tmp_path.glob(".*"))
