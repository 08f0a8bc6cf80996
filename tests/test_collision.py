"""Footprint clearance and contact tests on hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core import collision
from hawheel_core.params import VehicleParams
from hawheel_core.trace import Fault

VP = VehicleParams()  # 1.05 x 0.66 m about C


def test_point_distance_rotated_footprint():
    pose = np.array([1.0, 2.0, math.pi / 2])  # heading +y: length along y
    pts = np.array([[1.0, 2.0], [1.0, 2.0 + 0.525 + 0.3], [1.0 + 0.33 + 0.1, 2.0],
                    [1.0 + 0.33 + 0.3, 2.0 + 0.525 + 0.4]])
    d = collision.point_footprint_distance(pose, VP, pts)
    np.testing.assert_allclose(d, [0.0, 0.3, 0.1, 0.5], atol=1e-12)
    off = VehicleParams(footprint_offset=0.1)
    assert collision.point_footprint_distance(np.zeros(3), off, np.array([[0.725, 0.0]])) == \
        pytest.approx(0.1)


def test_disc_clearance_sign():
    c = collision.disc_clearance(np.zeros(3), VP, np.array([[1.0, 0.0], [0.6, 0.0]]), 0.25)
    np.testing.assert_allclose(c, [1.0 - 0.525 - 0.25, 0.6 - 0.525 - 0.25])
    assert c[1] < 0


def test_wall_clearance_and_hits():
    wall = np.array([[2.0, -1.0], [2.2, -1.0], [2.2, 1.0], [2.0, 1.0]])
    segs = np.stack([wall, np.roll(wall, -1, axis=0)], axis=1)
    assert collision.wall_clearance(np.zeros(3), VP, segs) == pytest.approx(2.0 - 0.525)
    # rotated 90 deg: the side at x = 0.33 faces the wall
    assert collision.wall_clearance(np.array([0, 0, math.pi / 2]), VP, segs) == \
        pytest.approx(2.0 - 0.33)
    assert collision.wall_clearance(np.array([1.6, 0, 0]), VP, segs) == 0.0
    assert collision.footprint_hits_polygon(np.array([1.6, 0, 0]), VP, wall)
    assert not collision.footprint_hits_polygon(np.zeros(3), VP, wall)
    # footprint entirely inside a big polygon, and a small polygon inside the footprint
    big = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    small = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1]])
    assert collision.footprint_hits_polygon(np.zeros(3), VP, big)
    assert collision.footprint_hits_polygon(np.zeros(3), VP, small)


def test_wall_clearance_corner_to_corner():
    sq = np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]])
    segs = np.stack([sq, np.roll(sq, -1, axis=0)], axis=1)
    expected = math.hypot(1.0 - 0.525, 1.0 - 0.33)
    assert collision.wall_clearance(np.zeros(3), VP, segs) == pytest.approx(expected)


def test_contacts_at_equals_all_walls_on_a_traced_map():
    # contacts_at tests only the walls whose box meets the footprint's: the same hits as
    # every wall (shapely), on depot's traced pieces at poses touching them and not
    from pathlib import Path

    import shapely

    from hawheel_core import api
    from hawheel_core.vehicle import footprint_corners

    w = api.load_world(Path(__file__).resolve().parents[1] / "scenarios/maps/depot.yaml")
    g = collision.Geometry.of(w.map.walls)
    polys = np.array([shapely.Polygon(p) for p in w.map.walls], dtype=object)
    vp = w.robot.vehicle
    rng = np.random.default_rng(3)
    centres = np.array([np.asarray(p, float).mean(axis=0) for p in w.map.walls])
    touched = 0
    for c in centres[rng.choice(len(centres), 60, replace=False)]:
        pose = np.array([*(c + rng.normal(0, 0.4, 2)), rng.uniform(-np.pi, np.pi)])
        got = sorted(h.index for h in g.contacts_at(pose, vp, np.zeros((0, 2))))
        fp = shapely.Polygon(footprint_corners(pose, vp))
        want = np.flatnonzero(shapely.intersects(fp, polys)
                              & (shapely.area(shapely.intersection(fp, polys)) > 1e-12)).tolist()
        assert set(want) <= set(got)  # every overlap found (got may add touching ones)
        assert all(shapely.distance(fp, polys[i]) < 1e-9 for i in got)
        touched += bool(want)
    assert 10 <= touched <= 55


def test_stopping_time_is_one_step_plus_braking_at_the_emergency_deceleration():
    from hawheel_core.params import MpcParams

    mp = MpcParams()  # tau 0.2 s, guard_decel 1.5 m/s^2, a_max 0.35 m/s^2
    assert collision.stopping_time(0.6, mp) == pytest.approx(0.2 + 0.6 / 1.5)
    assert collision.stopping_time(-0.6, mp) == pytest.approx(0.6)  # reversing too
    assert collision.stopping_time(0.0, mp) == pytest.approx(0.2)
    # without the guard the chair brakes at a_max: a longer stop
    no_guard = MpcParams(guard_decel=0.0)
    assert collision.stopping_time(0.7, no_guard) == pytest.approx(0.2 + 0.7 / 0.35)


def test_fault_of_needs_motion_towards_the_other_and_time_to_have_stopped():
    stop = 0.6
    assert collision.fault_of(0.5, math.inf, stop) is Fault.AT_FAULT  # there from the start
    assert collision.fault_of(0.5, stop, stop) is Fault.AT_FAULT  # exactly the stopping time
    assert collision.fault_of(0.5, stop - 1e-6, stop) is Fault.UNSEEN
    assert collision.fault_of(0.5, 0.05, stop) is Fault.UNSEEN
    # at rest or too slow: struck, whatever the other's history
    assert collision.fault_of(collision.FAULT_SPEED, 0.05, stop) is Fault.STRUCK
    assert collision.fault_of(-0.3, math.inf, stop) is Fault.STRUCK
