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


def test_person_03_m_from_a_wall_is_a_blob_not_wall():
    peds = np.array([[3.0, 3.7]])           # 0.3 m from the wall y = 4 (0.05 m gap)
    segs = lidar.walls_to_segments((ROOM,))
    blobs, found = perception.extract(_scan(peds), known_walls=segs)
    assert len(blobs) == 1 and np.linalg.norm(blobs[0] - peds[0]) < 0.05
    # what the map does not know is nothing: the wall's hits are left out
    assert len(found) == 0
    # touching it (0.26 m), the map is what tells them apart
    touch = np.array([[3.0, 3.74]])
    assert len(perception.extract(_scan(touch))[0]) == 0
    blobs1, found1 = perception.extract(_scan(touch), known_walls=segs)
    assert len(blobs1) == 1 and np.linalg.norm(blobs1[0] - touch[0]) < 0.05
    assert len(found1) == 0


def test_two_people_side_by_side_are_two_blobs():
    peds = np.array([[3.0, 0.75], [3.0, 1.25]])  # touching shoulders
    blobs, _ = perception.extract(_scan(peds), known_walls=lidar.walls_to_segments((ROOM,)))
    assert len(blobs) == 2
    for p in peds:
        assert np.linalg.norm(blobs - p, axis=1).min() < 0.06


def test_a_box_is_not_split_into_people():
    box = np.array([[2.5, -0.6], [2.5, 0.6], [2.6, 0.6], [2.6, -0.6]])
    segs = lidar.walls_to_segments((ROOM, box))
    sc = lidar.scan(np.array([0.0, 0.0, 0.2]), VehicleParams(), LidarParams(), segs,
                    np.zeros((0, 2)), np.zeros(0))
    blobs, found = perception.extract(sc, known_walls=lidar.walls_to_segments((ROOM,)))
    assert len(blobs) == 0 and len(found) >= 1
    assert np.all(np.abs(found[..., 0] - 2.5) < 0.02)


def test_segments_to_polygons_extrude_away_from_robot():
    polys = perception.segments_to_polygons(np.array([[[1.0, -1.0], [1.0, 1.0]]]),
                                            np.zeros(2), thickness=0.1)
    assert len(polys) == 1
    assert polys[0][:, 0].min() == pytest.approx(1.0) and polys[0][:, 0].max() == \
        pytest.approx(1.1)
