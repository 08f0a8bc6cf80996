"""Spatial index of wall pieces / edges, and the lidar's use of it, against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core import lidar, wall_index
from hawheel_core.geometry import distance_point_segment
from hawheel_core.params import LidarParams, VehicleParams


@pytest.mark.parametrize("seed", [0, 1])
def test_query_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-10, 30, (500, 2))
    hi = lo + rng.exponential(1.5, (500, 2))
    idx = wall_index.build_index(lo, hi, cell=1.3)
    for _ in range(200):
        q0 = rng.uniform(-15, 35, 2)
        q1 = q0 + rng.exponential(3.0, 2)
        want = np.flatnonzero(np.all(hi >= q0, axis=1) & np.all(lo <= q1, axis=1))
        np.testing.assert_array_equal(idx.query(q0, q1), want)


def test_index_kept_per_array() -> None:
    segs = np.random.default_rng(0).uniform(0, 10, (50, 2, 2))
    assert wall_index.index_for(segs) is wall_index.index_for(segs)
    assert wall_index.index_for(segs.copy()) is not wall_index.index_for(segs)


def test_shared_edges_are_dropped() -> None:
    sq = [np.array([[0, 0], [1, 0], [1, 1]], float), np.array([[0, 0], [0, 1], [1, 1]], float)]
    segs = lidar.walls_to_segments(sq)  # two triangles of a square, second clockwise
    assert len(segs) == 4
    assert not any(np.allclose(s, [[0, 0], [1, 1]]) or np.allclose(s, [[1, 1], [0, 0]])
                   for s in segs)
    # two squares on top of each other (same side of the shared edge): all kept
    assert len(lidar.walls_to_segments([sq[0], sq[0]])) == 6
    # an open wall along an edge is kept
    assert len(lidar.walls_to_segments([sq[0], np.array([[1, 1], [0, 0]], float)])) == 4


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scan_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.uniform(-8, 8, (400, 2))
    segs = np.stack([a, a + rng.normal(0, 1.0, (400, 2))], axis=1)
    segs[:5, 0] = [0.0, 0.0]  # through the chair's centre region
    vp, lp = VehicleParams(), LidarParams()
    pose = np.array([0.2, -0.1, rng.uniform(-math.pi, math.pi)])
    sc = lidar.scan(pose, vp, lp, segs, np.zeros((0, 2)), np.zeros(0))
    for u in range(2):
        dirs = np.stack([np.cos(sc.angles[u]), np.sin(sc.angles[u])], axis=1)
        o = sc.origin[u]
        keep = distance_point_segment(o, segs[:, 0], segs[:, 1]) <= lp.range_max
        want = lidar.cast_rays(o[None], dirs, segs[keep], np.zeros((0, 2)), np.zeros(0),
                               lp.range_max)
        np.testing.assert_allclose(sc.ranges[u], want, rtol=1e-12, atol=1e-12)
        assert np.isfinite(want).sum() > 100
