"""Lattice indexing, free states and the goal region."""

from __future__ import annotations

import math

import numpy as np

from hawheel_core.params import GoalRegion, VehicleParams
from hawheel_core.primitives.types import GridSpec
from hawheel_core.rrt.lattice import build_lattice, free_state_mask, goal_state_mask
from tests.rrt.synthetic_db import box_layers, fill_rect


def grid(h: int = 8, s: int = 3) -> GridSpec:
    return GridSpec(cell=0.5, extent=2, headings=np.arange(h) * 2 * math.pi / h,
                    speeds=np.linspace(0, 0.7, s), a_max=0.35, w_max=1, v_max=0.7,
                    r_a=0.1, r_w=0.1)


def test_state_index_round_trip() -> None:
    lat = build_lattice(np.array([[0.0, 0.0], [4.0, 3.0]]), grid())
    assert (lat.nx, lat.ny) == (9, 7)
    rng = np.random.default_rng(1)
    i, j = rng.integers(0, 9, 50), rng.integers(0, 7, 50)
    h, v = rng.integers(0, 8, 50), rng.integers(0, 3, 50)
    s = lat.state_index(i, j, h, v)
    for a, b in zip(lat.decode(s), (i, j, h, v), strict=True):
        np.testing.assert_array_equal(a, b)
    vals = lat.state_values(s)
    np.testing.assert_allclose(vals[:, 0], i * 0.5)
    np.testing.assert_allclose(vals[:, 3], lat.speeds[v])
    # a primitive's move is a constant state delta
    d = lat.state_index(i + 1, j - 2, 3, 2) - lat.state_index(i, j, 0, 1)
    assert np.all(d == d[0])


def test_lattice_points_are_multiples_of_the_cell() -> None:
    lat = build_lattice(np.array([[0.2, -0.3], [2.2, 1.0]]), grid())
    assert lat.x0 == 0.5 and lat.y0 == 0.0 and lat.nx == 4 and lat.ny == 3


def test_free_mask_keeps_the_footprint_off_walls() -> None:
    veh = VehicleParams()
    lay = box_layers((6.0, 4.0))
    fill_rect(lay.occupancy, 0.1, 3.0, 0.0, 3.2, 4.0, True)
    lat = build_lattice(np.array([[0, 0], [6, 4]]), grid())
    free = free_state_mask(lat, lay.occupancy, lay.origin, 0.1, veh)
    ok = lat.state_index(3, 4, 0, 0)          # (1.5, 2), heading 0: 0.9 m of clearance
    near = lat.state_index(5, 4, 0, 0)        # (2.5, 2) heading east: the nose hits x = 3
    near_n = lat.state_index(5, 4, 2, 0)      # same point facing north: half width 0.33
    wall = lat.state_index(6, 4, 2, 0)        # on the wall
    edge = lat.state_index(0, 4, 2, 0)        # on the outer boundary
    assert free[ok] and not free[near] and free[near_n] and not free[wall] and not free[edge]
    # speeds share the mask
    assert free[lat.state_index(3, 4, 0, 2)]


def test_goal_mask_rectangle_heading_and_speed() -> None:
    lat = build_lattice(np.array([[0, 0], [6, 4]]), grid())
    free = np.ones(lat.n_states, dtype=bool)
    g = goal_state_mask(lat, GoalRegion(center=(3.0, 2.0), size=(1.0, 1.0)), free)
    i, j, h, v = lat.decode(np.flatnonzero(g))
    cells = {(a, b) for a in (5, 6, 7) for b in (3, 4, 5)}
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == cells
    assert np.all(v == 0) and len(set(h.tolist())) == 8
    g2 = goal_state_mask(lat, GoalRegion(center=(3.0, 2.0), size=(1.0, 1.0), heading=math.pi / 2,
                                         heading_tolerance=0.1, speed=0.7), free)
    _, _, h2, v2 = lat.decode(np.flatnonzero(g2))
    assert np.all(h2 == 2) and np.all(v2 == 2) and h2.size == 9
