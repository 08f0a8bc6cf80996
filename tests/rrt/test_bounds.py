"""The admissible bounds (``rrt/bounds.py``) and RRT*'s branch-and-bound pruning."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.rrt.bounds import cost_rate, goal_bound, start_bound
from hawheel_core.rrt.exact import exact_search
from hawheel_core.rrt.planner import problem_for_world
from hawheel_core.rrt.rrt_star import rrt_star
from tests.rrt.synthetic_db import rect, room_world


@pytest.fixture(scope="module")
def door_problem(db, swept):
    walls = [rect(3.9, 0.0, 4.1, 2.2), rect(3.9, 3.8, 4.1, 6.0)]
    w = room_world((8.0, 6.0), walls, crowds=[(rect(1.5, 2.5, 3.0, 5.5), 0.6)],
                   start=(1.0, 1.0, 0.0), goal=(6.5, 4.5))
    return problem_for_world(w, w.global_planner, db, swept=swept)


def test_every_primitive_costs_at_least_its_displacement_over_the_rate(db, door_problem):
    pb = door_problem
    rate = cost_rate(pb.lat, pb.table, db.grid.v_max)
    assert 0 < rate <= db.grid.v_max
    disp = np.hypot(pb.table.dx, pb.table.dy) * pb.lat.cell
    assert np.all(pb.table.cost >= disp / rate - 1e-9)
    assert np.any(np.isclose(pb.table.cost, disp / rate))   # the rate is attained


def test_bounds_never_exceed_the_exact_costs(db, door_problem):
    """h(start) <= optimum; g_lb(x) + h(x) <= optimum on the optimal chain's states."""
    pb = door_problem
    rate = cost_rate(pb.lat, pb.table)
    ex = exact_search(pb, v_max=db.grid.v_max)
    assert ex.found
    h = goal_bound(pb.lat, pb.goal_region.center, pb.goal_region.size, rate)
    g = start_bound(pb.lat, pb.start, rate)
    pos = ex.states // pb.lat.hs
    assert h[pos[0]] <= ex.cost
    assert np.all(g[pos] + h[pos] <= ex.cost + 1e-9)
    assert h[pos[-1]] == 0.0


def test_pruned_and_unpruned_rrt_reach_the_optimum(db, door_problem):
    pb = door_problem
    opt = exact_search(pb, v_max=db.grid.v_max).cost
    pruned = rrt_star(pb, 30_000, np.random.default_rng(3))
    full = rrt_star(pb, 30_000, np.random.default_rng(3), prune=False)
    for res in (pruned, full):
        assert res.found and opt - 1e-6 <= res.cost <= 1.01 * opt
    # pruning keeps the tree to the informed part of the map and skips samples
    assert pruned.pruned > 0 and full.pruned == 0
    assert pruned.tree_nodes < full.tree_nodes
    assert pruned.evaluated < full.evaluated


def test_near_floor_is_the_least_bound_a_primitive_can_start_from(door_problem):
    """Brute force: per position, the least state bound over the positions that the
    table's displacements join to it."""
    from hawheel_core.rrt.bounds import near_floor
    from hawheel_core.rrt.rrt_star import state_bounds

    pb = door_problem
    lat, t = pb.lat, pb.table
    _, hcome = state_bounds(pb)
    got = near_floor(lat, t, hcome)
    per_pos = hcome.reshape(lat.n_pos, lat.hs).min(axis=1)
    r = int(max(np.abs(t.dx).max(), np.abs(t.dy).max()))
    iy, ix = np.divmod(np.arange(lat.n_pos), lat.px)
    for p in range(lat.n_pos):
        near = (np.abs(iy - iy[p]) <= r) & (np.abs(ix - ix[p]) <= r)
        assert got[p] == per_pos[near].min()
    # every primitive's start position is within reach: the floor never exceeds the bound
    # of a state that a primitive into p starts from
    dpos = t.dy.astype(np.int64) * lat.px + t.dx.astype(np.int64)
    inner = np.flatnonzero(np.isfinite(per_pos))
    src = inner[:, None] - dpos[None, :]
    ok = (src >= 0) & (src < lat.n_pos)
    assert np.all(got[inner][:, None].repeat(dpos.size, 1)[ok] <= per_pos[src[ok]])


def test_the_near_floor_cut_changes_no_tree(door_problem, monkeypatch):
    """RRT* with the floors cut its sorted candidate lists; with zero floors (the cost
    >= 0 cut only) it must grow the same tree and plan, compiled and in Python."""
    import hawheel_core.rrt.rrt_star as rs

    pb = door_problem
    runs = {}
    for floors in ("near", "zero"):
        if floors == "zero":
            monkeypatch.setattr(rs, "near_floor", lambda lat, table, v: np.zeros(lat.n_pos))
        for compiled in (True, False):
            pb.edges.clear_cache()
            runs[floors, compiled] = rs.rrt_star(pb, 4000 if compiled else 1500,
                                                np.random.default_rng(3), compiled=compiled)
    for compiled in (True, False):
        a, b = runs["near", compiled], runs["zero", compiled]
        assert a.found and a.cost == b.cost and np.array_equal(a.states, b.states)
        assert np.array_equal(a.tree_edges, b.tree_edges) and a.evaluated == b.evaluated
