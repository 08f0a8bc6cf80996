"""Kalman tracker: hand-worked filter steps, global assignment, M of N, occlusion."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core import lidar, perception, tracker
from hawheel_core.params import LidarParams, VehicleParams

ROOM = np.array([[-6.0, -6.0], [9.0, -6.0], [9.0, 8.0], [-6.0, 8.0]])
SEGS = lidar.walls_to_segments((ROOM,))


def _one_track(x, p) -> tracker.TrackerState:
    return tracker.TrackerState(
        ids=np.array([7]), x=np.array([x], float), cov=np.array([p], float),
        hits=np.array([1]), confirmed=np.array([True]), since_hit=np.zeros(1),
        seen_absent=np.zeros(1, dtype=np.int64), age=np.array([3]), next_id=8)


def test_predict_and_update_match_hand_worked_values():
    tp = tracker.TrackerParams(accel_std=2.0, meas_std=0.1)
    st = _one_track([1.0, 2.0, 0.5, -1.0], np.diag([0.01, 0.01, 0.25, 0.25]))
    pr = tracker.predict(st, 0.5, tp)
    np.testing.assert_allclose(pr.x[0], [1.25, 1.5, 0.5, -1.0])
    # P = F P F^T + Q: var x = 0.01 + 0.25^2... by hand: 0.01 + 0.25 * 0.5^2 + 4 * 0.5^4 / 4
    assert pr.cov[0, 0, 0] == pytest.approx(0.01 + 0.0625 + 0.0625)
    assert pr.cov[0, 0, 2] == pytest.approx(0.25 * 0.5 + 4 * 0.5 ** 3 / 2)
    assert pr.cov[0, 2, 2] == pytest.approx(0.25 + 4 * 0.25)
    # one measurement: K_pos = Pxx / (Pxx + r^2) per axis
    out = tracker.step(st, np.array([[1.35, 1.5]]), 0.5, tp)
    pxx = 0.135
    k = pxx / (pxx + 0.01)
    assert out.x[0, 0] == pytest.approx(1.25 + k * 0.1)
    kv = pr.cov[0, 0, 2] / (pxx + 0.01)
    assert out.x[0, 2] == pytest.approx(0.5 + kv * 0.1)
    assert out.cov[0, 0, 0] == pytest.approx((1 - k) * pxx)
    assert list(out.ids) == [7]


def test_assignment_is_global_not_greedy():
    # greedy would give track 0 the detection at 0.3 (closest pair) and leave track 1
    # outside its gate; the optimum pairs 0-0.0 and 1-0.3
    cost = np.array([[1.0, 0.9], [np.inf, 1.0]])
    assert sorted(tracker.assign(cost)) == [(0, 0), (1, 1)]
    assert tracker.assign(np.full((2, 2), np.inf)) == []


def test_mahalanobis_gate():
    st = _one_track([0.0, 0.0, 0.0, 0.0], np.diag([0.04, 0.01, 1.0, 1.0]))
    tp = tracker.TrackerParams(meas_std=0.0, gate_chi2=9.0, gate_max=10.0)
    d2, cost = tracker.gate_costs(st, np.array([[0.5, 0.0], [0.0, 0.5]]), tp)
    np.testing.assert_allclose(d2[0], [0.25 / 0.04, 0.25 / 0.01])
    assert np.isfinite(cost[0, 0]) and np.isinf(cost[0, 1])


def test_m_of_n_confirmation_and_tentative_drop():
    tp = tracker.TrackerParams(confirm_m=2, confirm_n=3)
    st = tracker.step(tracker.TrackerState(), np.array([[1.0, 1.0]]), 0.2, tp)
    assert len(tracker.confirmed_tracks(st).ids) == 0 and len(st.ids) == 1
    st2 = tracker.step(st, np.zeros((0, 2)), 0.2, tp)      # miss: 1 of 2, can still confirm
    assert len(st2.ids) == 1
    st3 = tracker.step(st2, np.array([[1.0, 1.0]]), 0.2, tp)  # 2 of 3: confirmed
    assert list(tracker.confirmed_tracks(st3).ids) == [0]
    st2b = tracker.step(st2, np.zeros((0, 2)), 0.2, tp)    # 1 of 3: dropped
    assert len(st2b.ids) == 0


def test_confirmed_track_coasts_then_is_dropped():
    tp = tracker.TrackerParams(coast_s=1.0)
    st = tracker.TrackerState()
    for k in range(4):
        st = tracker.step(st, np.array([[0.5 * 0.2 * k, 0.0]]), 0.2, tp)
    sd0 = tracker.confirmed_tracks(st).pos_std[0]
    for _ in range(5):
        st = tracker.step(st, np.zeros((0, 2)), 0.2, tp)
    t = tracker.confirmed_tracks(st)
    assert list(t.ids) == [0] and t.pos_std[0] > 2 * sd0
    st = tracker.step(st, np.zeros((0, 2)), 0.2, tp)
    assert len(st.ids) == 0


def _diagonal_view() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chair pose whose two units lie on one ray (unit 1 behind unit 0), and the ray."""
    pose = np.array([0.0, 0.0, 0.0])
    o, _ = lidar.mount_poses(pose, VehicleParams())
    d = (o[0] - o[1]) / np.linalg.norm(o[0] - o[1])
    return pose, o[0], d


def test_person_occluded_one_second_keeps_id_and_velocity():
    pose, o, d = _diagonal_view()
    n = np.array([-d[1], d[0]])
    b = o + 2.0 * d                       # the occluder, standing
    v = 1.0 * n                           # the walker crosses behind it at 1 m/s
    tau, st = 0.2, tracker.TrackerState()
    hidden, run, ids, vel_err = 0, 0, set(), []
    for k in range(30):
        a = o + 4.5 * d + (k * tau - 3.0) * v
        sc = lidar.scan(pose, VehicleParams(), LidarParams(), SEGS, np.array([a, b]),
                        np.full(2, 0.25))
        blobs, _ = perception.extract(sc, known_walls=SEGS)
        seen = len(blobs) and np.linalg.norm(blobs - a, axis=1).min() < 0.15
        run = 0 if seen else run + 1
        hidden = max(hidden, run)
        st = tracker.step(st, blobs, tau, scan=sc)
        t = tracker.confirmed_tracks(st)
        if k >= 3:
            i = int(np.argmin(np.linalg.norm(t.pos - a, axis=1)))
            assert np.linalg.norm(t.pos[i] - a) < 0.3
            ids.add(int(t.ids[i]))
            vel_err.append(float(np.linalg.norm(t.vel[i] - v)))
    assert hidden >= 5                    # at least 1 s without a detection of the walker
    assert len(ids) == 1
    assert max(vel_err) <= 0.2
