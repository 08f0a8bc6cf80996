"""Ray casting against hand-computed hits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core import lidar
from hawheel_core.params import LidarParams, VehicleParams
from hawheel_core.vehicle import footprint_corners


def _ray(angle: float) -> np.ndarray:
    return np.array([[math.cos(angle), math.sin(angle)]])


def test_ray_to_wall_at_known_distance():
    seg = np.array([[[3.0, -1.0], [3.0, 1.0]]])
    o = np.array([[1.0, 0.0]])
    assert lidar.cast_rays(o, _ray(0.0), seg, np.zeros((0, 2)), np.zeros(0), 10.0)[0] == \
        pytest.approx(2.0)
    # 30 deg up: hits x = 3 at t = 2 / cos 30, y = 2 tan 30 = 1.155 > 1: misses the segment
    assert np.isinf(lidar.cast_rays(o, _ray(math.radians(30)), seg, np.zeros((0, 2)),
                                    np.zeros(0), 10.0)[0])
    # 20 deg: y = 2 tan 20 = 0.728 inside
    r = lidar.cast_rays(o, _ray(math.radians(20)), seg, np.zeros((0, 2)), np.zeros(0), 10.0)[0]
    assert r == pytest.approx(2.0 / math.cos(math.radians(20)))
    # pointing away: no hit; parallel ray: no hit
    assert np.isinf(lidar.cast_rays(o, _ray(math.pi), seg, np.zeros((0, 2)), np.zeros(0), 10)[0])
    assert np.isinf(lidar.cast_rays(o, _ray(math.pi / 2), seg, np.zeros((0, 2)), np.zeros(0),
                                    10)[0])


def test_ray_to_disc_and_nearest_of_several():
    o = np.array([[0.0, 0.0]])
    c = np.array([[5.0, 0.0], [2.0, 0.1]])
    r = np.array([0.25, 0.25])
    # nearest: disc at (2, 0.1): t = 2 - sqrt(0.25^2 - 0.1^2)
    got = lidar.cast_rays(o, _ray(0.0), np.zeros((0, 2, 2)), c, r, 10.0)[0]
    assert got == pytest.approx(2.0 - math.sqrt(0.0625 - 0.01))
    # wall in front of the discs wins
    seg = np.array([[[1.0, -1.0], [1.0, 1.0]]])
    assert lidar.cast_rays(o, _ray(0.0), seg, c, r, 10.0)[0] == pytest.approx(1.0)
    # beyond range: no hit
    assert np.isinf(lidar.cast_rays(o, _ray(0.0), np.zeros((0, 2, 2)), c[:1], r[:1], 4.0)[0])
    miss = lidar.cast_rays(o, _ray(math.radians(5)), np.zeros((0, 2, 2)), c[:1], r[:1], 10.0)[0]
    assert np.isinf(miss)  # 5 sin 5 deg = 0.436 > 0.25
    # NaN discs (absent pedestrians) are ignored
    nan_c = np.array([[np.nan, np.nan], [5.0, 0.0]])
    assert lidar.cast_rays(o, _ray(0.0), np.zeros((0, 2, 2)), nan_c, r, 10.0)[0] == \
        pytest.approx(4.75)


def test_scan_geometry_in_a_room():
    """The chair at the centre of a 10 x 10 m room: every beam hits a wall, and each hit
    lies on the room boundary and on its beam at the reported range."""
    lp = LidarParams()
    vp = VehicleParams()
    room = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    segs = lidar.walls_to_segments((room,))
    pose = np.array([0.0, 0.0, 0.3])
    sc = lidar.scan(pose, vp, lp, segs, np.zeros((0, 2)), np.zeros(0))
    assert lidar.beam_count(lp) == 819 and sc.points.shape == (2, 819, 2)
    assert np.all(np.isfinite(sc.ranges))
    on_wall = np.isclose(np.abs(sc.points).max(axis=2), 5.0)
    assert np.all(on_wall)
    for u in range(2):
        d = np.stack([np.cos(sc.angles[u]), np.sin(sc.angles[u])], axis=1)
        np.testing.assert_allclose(sc.origin[u] + sc.ranges[u][:, None] * d, sc.points[u])
    corners = footprint_corners(pose, vp)
    np.testing.assert_allclose(sc.origin, corners[[1, 3]])
    # unit 0 axis at heading + 45 deg, unit 1 at heading - 135 deg
    np.testing.assert_allclose(sc.angles[:, 409], pose[2] + np.array([np.pi / 4, -3 * np.pi / 4]))
    # together the two units cover all directions
    allang = np.sort(np.mod(sc.angles.ravel(), 2 * np.pi))
    gaps = np.diff(np.concatenate([allang, allang[:1] + 2 * np.pi]))
    assert gaps.max() < math.radians(0.34)


def test_scan_sees_pedestrian_disc_and_not_the_chair():
    lp = LidarParams()
    vp = VehicleParams()
    pose = np.array([0.0, 0.0, 0.0])
    ped = np.array([[3.0, 2.0]])
    sc = lidar.scan(pose, vp, lp, np.zeros((0, 2, 2)), ped, np.array([0.25]))
    hit = np.isfinite(sc.ranges)
    assert hit.any()
    pts = sc.points[hit]
    np.testing.assert_allclose(np.linalg.norm(pts - ped[0], axis=1), 0.25, atol=1e-9)
    # the nearest hit of unit 0 is the disc's near side seen from the front-left corner
    fl = sc.origin[0]
    expected = math.hypot(*(ped[0] - fl)) - 0.25
    assert sc.ranges[0][np.isfinite(sc.ranges[0])].min() == pytest.approx(expected, abs=2e-3)


def test_scan_fast_path_equals_brute_force_casting():
    """``scan`` culls discs by angle; it must agree with casting every beam against every
    disc and segment (random poses, headings across +-pi, discs all around)."""
    lp, vp = LidarParams(), VehicleParams()
    segs = lidar.walls_to_segments((np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float),
                                    np.array([[4.0, 4.0], [6.0, 5.0]]),
                                    np.array([[25.0, -20.0], [25.0, 30.0]])))  # out of range
    for k in range(15):
        rng = np.random.default_rng(k)
        pose = np.array([rng.uniform(1, 9), rng.uniform(1, 9), rng.uniform(-3.2, 3.2)])
        cc = rng.uniform(0, 10, (6, 2))
        rr = rng.uniform(0.2, 0.5, 6)
        sc = lidar.scan(pose, vp, lp, segs, cc, rr)
        for u in range(2):
            d = np.stack([np.cos(sc.angles[u]), np.sin(sc.angles[u])], axis=1)
            ref = lidar.cast_rays(np.repeat(sc.origin[u][None], len(d), 0), d, segs, cc, rr,
                                  lp.range_max)
            np.testing.assert_array_equal(np.isinf(ref), np.isinf(sc.ranges[u]))
            fin = np.isfinite(ref)
            np.testing.assert_allclose(sc.ranges[u][fin], ref[fin], atol=1e-9)
