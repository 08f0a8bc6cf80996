"""Perception on synthetic scans from the lidar simulator."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core import lidar, perception
from hawheel_core.params import LidarParams, VehicleParams

ROOM = np.array([[-4.0, -3.0], [6.0, -3.0], [6.0, 4.0], [-4.0, 4.0]])


def _scan(peds: np.ndarray, pose=(0.0, 0.0, 0.2)):
    segs = lidar.walls_to_segments((ROOM,))
    return lidar.scan(np.array(pose), VehicleParams(), LidarParams(), segs, peds,
                      np.full(len(peds), 0.25))


def _on_room_boundary(p: np.ndarray, tol: float) -> np.ndarray:
    dx = np.minimum(np.abs(p[..., 0] + 4.0), np.abs(p[..., 0] - 6.0))
    dy = np.minimum(np.abs(p[..., 1] + 3.0), np.abs(p[..., 1] - 4.0))
    return np.minimum(dx, dy) < tol


def test_pedestrians_found_and_walls_are_segments():
    peds = np.array([[2.5, 1.0], [-2.0, -1.5], [4.0, -2.0]])
    blobs, segs = perception.extract(_scan(peds))
    assert len(blobs) == 3
    for p in peds:
        d = np.linalg.norm(blobs - p, axis=1).min()
        assert d < 0.05
    assert len(segs) >= 4
    assert np.all(_on_room_boundary(segs, 0.02))
    # the room's four sides are each covered by some long segment
    lengths = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
    assert lengths.sum() > 20.0


def test_fixed_obstacle_blob_dropped():
    peds = np.array([[2.5, 1.0], [-2.0, -1.5]])
    blobs, _ = perception.extract(_scan(peds), fixed_pos=np.array([[-2.0, -1.5]]),
                                  fixed_radius=np.array([0.3]))
    assert len(blobs) == 1 and np.linalg.norm(blobs[0] - peds[0]) < 0.05


def test_split_and_merge_on_an_l_shape():
    a = np.stack([np.linspace(0, 2, 21), np.zeros(21)], axis=1)
    b = np.stack([np.full(20, 2.0), np.linspace(0.1, 2, 20)], axis=1)
    segs = perception.split_segments(np.vstack([a, b]), 0.05, 3)
    assert len(segs) == 2
    np.testing.assert_allclose(segs[0], [[0, 0], [2, 0]], atol=1e-12)
    np.testing.assert_allclose(segs[1][1], [2, 2], atol=1e-12)


def test_tracks_finite_difference_velocity():
    tau = 0.2
    p0 = np.array([[2.5, 1.0], [-2.0, -1.5]])
    v = np.array([[-0.5, 0.2], [0.4, 0.0]])
    tracks = perception.empty_tracks()
    pos = []
    for k in range(3):
        blobs, _ = perception.extract(_scan(p0 + k * tau * v))
        tracks = perception.associate(tracks, blobs, tau)
        pos.append(tracks)
    t0, t2 = pos[0], pos[2]
    assert len(t2.ids) == 2 and sorted(t2.ids) == sorted(t0.ids)
    assert np.all(t0.vel == 0.0)
    for i, tid in enumerate(t2.ids):
        j = int(np.flatnonzero(pos[1].ids == tid)[0])
        fd = (t2.pos[i] - pos[1].pos[j]) / tau
        np.testing.assert_allclose(t2.vel[i], fd, atol=1e-12)
        true = v[np.argmin(np.linalg.norm(p0 + 2 * tau * v - t2.pos[i], axis=1))]
        np.testing.assert_allclose(t2.vel[i], true, atol=0.3)


def test_new_and_lost_tracks():
    t = perception.associate(perception.empty_tracks(), np.array([[0.0, 0.0]]), 0.2)
    t = perception.associate(t, np.array([[0.1, 0.0], [3.0, 3.0]]), 0.2)
    assert list(t.ids) == [0, 1] and t.next_id == 2
    np.testing.assert_allclose(t.vel, [[0.5, 0.0], [0.0, 0.0]])
    t = perception.associate(t, np.array([[3.0, 3.1]]), 0.2)
    assert list(t.ids) == [1]


def test_segments_to_polygons_extrude_away_from_robot():
    polys = perception.segments_to_polygons(np.array([[[1.0, -1.0], [1.0, 1.0]]]),
                                            np.zeros(2), thickness=0.1)
    assert len(polys) == 1
    assert polys[0][:, 0].min() == pytest.approx(1.0) and polys[0][:, 0].max() == \
        pytest.approx(1.1)
