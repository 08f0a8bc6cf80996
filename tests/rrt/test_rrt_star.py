"""RRT* MP against the exact optimum, its invariants, and a dense re-check of its edges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core.rrt.exact import exact_search
from hawheel_core.rrt.planner import plan, problem_for_world
from hawheel_core.rrt.rrt_star import (
    cost_radius,
    default_gamma,
    informed_pool,
    informed_size,
    rrt_star,
    sample_block,
    sampling_limit,
    state_bounds,
)
from tests.rrt.synthetic_db import footprint_collides, rect, room_world


def door_world(**gp):
    """8 x 6 m: a wall at x = 4 with a 1.6 m door, a crowd in the left room."""
    walls = [rect(3.9, 0.0, 4.1, 2.2), rect(3.9, 3.8, 4.1, 6.0)]
    return room_world((8.0, 6.0), walls, crowds=[(rect(1.5, 2.5, 3.0, 5.5), 0.6)],
                      start=(1.0, 1.0, 0.0), goal=(6.5, 4.5), **gp)


def three_room_world(**gp):
    """12 x 8 m, three rooms in a row joined by doors, two crowds."""
    walls = [rect(3.9, 0.0, 4.1, 2.2), rect(3.9, 3.8, 4.1, 8.0), rect(7.9, 0.0, 8.1, 5.0),
             rect(7.9, 6.6, 8.1, 8.0)]
    return room_world((12.0, 8.0), walls,
                      crowds=[(rect(1.5, 2.5, 3.0, 5.5), 0.6), (rect(5.0, 1.0, 7.0, 4.0), 0.3)],
                      start=(1.0, 1.0, 0.0), goal=(10.5, 1.5), **gp)


@pytest.fixture(scope="module")
def three_rooms(db, swept):
    w = three_room_world()
    return w, problem_for_world(w, w.global_planner, db, swept=swept)


@pytest.fixture(scope="module")
def door_problem(db, swept):
    w = door_world()
    return w, problem_for_world(w, w.global_planner, db, swept=swept)


def test_reaches_the_lattice_optimum(door_problem, db) -> None:
    _, pb = door_problem
    opt = exact_search(pb, v_max=db.grid.v_max).cost
    res = rrt_star(pb, 40_000, np.random.default_rng(3))
    assert res.found
    assert opt <= res.cost + 1e-6
    assert res.cost <= 1.01 * opt


def test_best_cost_never_rises(three_rooms) -> None:
    _, pb = three_rooms
    res = rrt_star(pb, 12_000, np.random.default_rng(0))
    a = res.anytime
    assert a.shape[0] >= 2
    assert np.all(np.diff(a[:, 0]) > 0) and np.all(np.diff(a[:, 1]) >= 0)
    assert np.all(np.diff(a[:, 2]) < 0)
    assert a[-1, 2] == pytest.approx(res.cost)


def test_costs_follow_parents_after_every_iteration(door_problem) -> None:
    """cost(u) = cost(parent) + c(edge) for every node after every iteration, and the run
    did re-parent nodes (UpdateExisting / Rewire), so subtree propagation was exercised."""
    _, pb = door_problem
    lat, n = pb.lat, pb.edges.n
    seen: dict[int, int] = {}
    reparented = 0
    bad = []

    def check(tree: dict) -> None:
        nonlocal reparented
        cost, par, ep, st = tree["cost"], tree["parent"], tree["eprim"], tree["state"]
        u = np.arange(1, cost.size)
        cidx = (st[par[u]] // lat.hs) * n + ep[u]
        want = cost[par[u]] + pb.edges.cost(cidx)
        err = np.abs(cost[u] - want).max(initial=0.0)
        if err > 1e-6:
            bad.append(err)
        for v, p in enumerate(par.tolist()):
            if seen.get(v, p) != p:
                reparented += 1
            seen[v] = p

    rrt_star(pb, 2500, np.random.default_rng(11), on_iteration=check)
    assert not bad
    assert reparented > 0


def test_returned_edges_are_collision_free_by_dense_recheck(db, swept, vehicle) -> None:
    w = door_world()
    for seed in (0, 1):
        p = plan(w, w.global_planner, db, np.random.default_rng(seed), swept=swept,
                 iterations=8000)
        assert p.found
        hit = footprint_collides(p.samples, w.map.walls, w.map.bounds, vehicle)
        assert not hit.any()
        # the chain is continuous and runs from the start to the goal region
        np.testing.assert_allclose(p.path[0, :2], w.robot.pose[:2])
        gx, gy = w.global_planner.goal_region.center
        assert abs(p.path[-1, 0] - gx) <= 0.5 + 1e-9 and abs(p.path[-1, 1] - gy) <= 0.5 + 1e-9
        np.testing.assert_allclose(p.samples[-1, 1:3], p.path[-1, :2], atol=1e-9)
        steps = np.hypot(*np.diff(p.samples[:, 1:3], axis=0).T)
        assert steps.max() < 0.05
        assert p.duration_s == pytest.approx(p.samples[-1, 0])
        assert p.tree_segments.shape[1:] == (2, 2) and p.tree_nodes == p.tree_segments.shape[0] + 1


def test_a_wall_the_footprint_cannot_pass_blocks_the_plan(db, swept) -> None:
    # door of 0.6 m: narrower than the 0.66 m chair
    w = room_world((8.0, 6.0), [rect(3.9, 0.0, 4.1, 2.7), rect(3.9, 3.3, 4.1, 6.0)],
                   start=(1.0, 1.0, 0.0), goal=(6.5, 4.5))
    p = plan(w, w.global_planner, db, np.random.default_rng(0), swept=swept, iterations=5000)
    assert not p.found and p.path.shape == (0, 4)


def test_cost_radius_keeps_every_primitive_up_to_the_largest_tree(door_problem) -> None:
    _, pb = door_problem
    gam = default_gamma(pb)
    cmax = pb.table.cost.max()
    n_max = pb.free_states.size + 1
    assert cost_radius(2, gam) > cost_radius(n_max // 2, gam) >= cost_radius(n_max, gam)
    assert cost_radius(n_max, gam) >= cmax
    assert cost_radius(100 * n_max, gam) < cmax


def test_informed_samples_lie_inside_the_informed_set_and_cover_it(door_problem, db) -> None:
    """The pool is sorted by g_lb + h; a block drawn with the prefix below the optimum
    holds only states that could lie on a cheaper chain, and reaches all of them."""
    _, pb = door_problem
    opt = exact_search(pb, v_max=db.grid.v_max).cost
    hgo, hcome = state_bounds(pb)
    pool, keys = informed_pool(pb, hgo, hcome)
    assert np.all(keys[1:] >= keys[:-1])   # (inf keys: states that reach no goal)
    assert np.array_equal(np.sort(pool), pb.free_states)
    k = informed_size(keys, opt)
    inside = hcome[pb.free_states] + hgo[pb.free_states] < opt
    assert 0 < k == int(inside.sum()) < pool.size
    s = sample_block(pb, np.random.default_rng(0), 40 * k, 0.0, pool, k)
    assert np.all(hcome[s] + hgo[s] < opt)
    assert np.unique(s).size == k          # 40 draws per state: all of them drawn
    assert informed_size(keys, math.inf) == int(np.isfinite(keys).sum())


def test_informed_sampling_spends_its_iterations_inside_the_informed_set(door_problem,
                                                                          db) -> None:
    """With pruning, almost no drawn sample is rejected (only those whose bound reached
    the best cost within their block); without it none is, and both reach the optimum."""
    _, pb = door_problem
    opt = exact_search(pb, v_max=db.grid.v_max).cost
    res = rrt_star(pb, 40_000, np.random.default_rng(3))
    assert res.cost <= 1.01 * opt
    assert res.pruned < 0.02 * res.iterations
    hgo, hcome = state_bounds(pb)
    outside = np.mean(hcome[pb.free_states] + hgo[pb.free_states] >= res.cost)
    assert outside > 0.3    # rejection sampling would have wasted these draws


def test_sampling_before_the_first_solution_starts_near_the_least_bound(door_problem) -> None:
    """Until a solution exists, block k samples below a threshold 5 % above the least
    bound whose margin doubles every two blocks (so every state is reached in the end);
    after it, below the best cost."""
    _, pb = door_problem
    hgo, hcome = state_bounds(pb)
    pool, keys = informed_pool(pb, hgo, hcome)
    lo = float(keys[0])
    assert lo == pytest.approx(float(hgo[pb.start]))     # the start's own bound is least
    lims = [sampling_limit(keys, math.inf, k) for k in range(40)]
    assert lims[0] == pytest.approx(lo + 0.05 * max(lo, 1.0))
    assert lims[2] == pytest.approx(lo + 0.10 * max(lo, 1.0))
    assert all(b > a for a, b in zip(lims, lims[1:], strict=False))
    finite = keys[np.isfinite(keys)]
    assert lims[-1] > finite[-1]                          # in the end: every state
    n0 = informed_size(keys, lims[0])
    assert 0 < n0 < finite.size
    s = sample_block(pb, np.random.default_rng(1), 2000, 0.0, pool, n0)
    assert np.all(hcome[s] + hgo[s] < lims[0])
    assert sampling_limit(keys, 12.5, 0) == 12.5 and sampling_limit(keys, 12.5, 30) == 12.5
