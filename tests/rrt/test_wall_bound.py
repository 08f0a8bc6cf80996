"""The wall-aware heuristic (``bounds.wall_bound``): admissible against the true
cost-to-go of every state, and the exact optimum is unchanged with fewer expansions.
RRT*'s per-state bounds (``rrt_star.state_bounds``: cost-to-go and cost-to-come)
against the true costs of every state, with one and with two speeds."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from hawheel_core.rrt.bounds import cost_rate, goal_bound, move_bounds, start_bound
from hawheel_core.rrt.exact import exact_search, goal_distance_heuristic
from hawheel_core.rrt.planner import problem_for_world
from hawheel_core.rrt.rrt_star import state_bounds
from tests.rrt.synthetic_db import all_edges, rect, room_world


@pytest.fixture(scope="module")
def wall_problem(db, swept):
    # a thick wall across most of the room between start and goal: the straight line is
    # blocked (moves may jump a thin wall in the relaxation: swept cells are not checked)
    w = room_world((6.0, 4.0), [rect(2.4, 0.0, 3.6, 2.4)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    return problem_for_world(w, w.global_planner, db, swept=swept)


def cost_to_go(pb, *, come: bool = False) -> np.ndarray:
    """(n_states,) true optimal cost to a goal state: Dijkstra over the reversed edges
    between free states (collision-checked, crowd cost included); with ``come`` the
    cost from the start state instead (over the edges forward)."""
    lat = pb.lat
    src, dst, c = all_edges(pb)
    ok = np.isfinite(c)
    # several primitives may join the same pair: keep the cheapest (the constructor sums)
    o = np.lexsort((c[ok], src[ok], dst[ok]))
    a, b, w = dst[ok][o], src[ok][o], c[ok][o]
    first = np.ones(a.size, dtype=bool)
    first[1:] = (a[1:] != a[:-1]) | (b[1:] != b[:-1])
    if come:
        a, b = b, a
    g = sp.csr_matrix((w[first], (a[first], b[first])), shape=(lat.n_states, lat.n_states))
    return dijkstra(g, directed=True, indices=[pb.start] if come else pb.goal_states,
                    min_only=True)


def test_wall_heuristic_is_admissible_for_every_state(db, wall_problem):
    pb = wall_problem
    truth = cost_to_go(pb)
    h = goal_distance_heuristic(pb, db.grid.v_max)
    h0 = goal_distance_heuristic(pb, db.grid.v_max, walls=False)
    fs = pb.free_states
    assert np.isfinite(truth[pb.start])
    assert np.all(h[fs] <= truth[fs] * (1 + 1e-9) + 1e-9)
    assert np.all(h >= h0)
    # it is tighter than the straight line where the wall is in the way
    assert h[pb.start] > h0[pb.start] + 0.5
    # inf only where the goal is unreachable
    assert np.all(~np.isfinite(truth[fs][~np.isfinite(h[fs])]))


def test_wall_heuristic_keeps_the_optimum_with_fewer_expansions(db, swept):
    w = room_world((6.0, 4.0), [rect(2.9, 0.0, 3.1, 2.4)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    truth = cost_to_go(pb)
    new = exact_search(pb, v_max=db.grid.v_max)
    old = exact_search(pb, v_max=db.grid.v_max, heuristic="distance")
    dijk = exact_search(pb, v_max=db.grid.v_max, heuristic=False)
    assert new.found and old.found and dijk.found
    assert new.cost == pytest.approx(truth[pb.start], rel=1e-6)
    assert old.cost == pytest.approx(new.cost, rel=1e-9)
    assert dijk.cost == pytest.approx(new.cost, rel=1e-9)
    assert new.iterations < old.iterations <= dijk.iterations


@pytest.mark.parametrize("two_speeds", [False, True])
def test_rrt_state_bounds_are_admissible_for_every_state(request, two_speeds):
    db = request.getfixturevalue("db2" if two_speeds else "db")
    swept = request.getfixturevalue("swept2" if two_speeds else "swept")
    w = room_world((6.0, 4.0), [rect(2.4, 0.0, 3.6, 2.4)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    go, come = cost_to_go(pb), cost_to_go(pb, come=True)
    h, g = state_bounds(pb)
    fs = pb.free_states
    assert np.isfinite(go[pb.start]) and g[pb.start] == 0.0
    assert np.all(h[fs] <= go[fs] * (1 + 1e-9) + 1e-9)
    assert np.all(g[fs] <= come[fs] * (1 + 1e-9) + 1e-9)
    # inf only where the goal cannot be reached / the state cannot be reached
    assert np.all(~np.isfinite(go[fs][~np.isfinite(h[fs])]))
    assert np.all(~np.isfinite(come[fs][~np.isfinite(g[fs])]))
    # tighter than the straight line (the wall is in the way of many states)
    opt = go[pb.start]
    rate = cost_rate(pb.lat, pb.table)
    pos = fs // pb.lat.hs
    line = start_bound(pb.lat, pb.start, rate)[pos] + goal_bound(
        pb.lat, pb.goal_region.center, pb.goal_region.size, rate)[pos]
    assert np.all(g[fs] + h[fs] >= line)
    assert np.mean(g[fs] + h[fs] > line + 1.0) > 0.3
    on_chain = np.isclose(come[fs] + go[fs], opt)
    assert np.all(g[fs][on_chain] + h[fs][on_chain] <= opt * (1 + 1e-9))


@pytest.fixture(scope="module")
def crowd_problem(db, swept):
    w = room_world((6.0, 4.0), [rect(2.9, 0.0, 3.1, 2.4)],
                   crowds=[(rect(1.5, 1.5, 5.0, 4.0), 0.6), (rect(3.2, 0.2, 4.0, 1.6), 0.2)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 3.0))
    return problem_for_world(w, w.global_planner, db, swept=swept)


def test_crowd_aware_bounds_are_admissible_and_tighter(crowd_problem):
    """The edge model's move weights (crowd along the swept area, walls along the swept
    cells): never above the true cost-to-go / cost-to-come of any state, never below
    the bounds without the map, and well above them for many states."""
    pb = crowd_problem
    go, come = cost_to_go(pb), cost_to_go(pb, come=True)
    hc, gc = move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start, pb.edges)
    h0, g0 = move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start)
    fs = pb.free_states
    p, v = fs // pb.lat.hs, fs % pb.lat.n_speed
    assert np.isfinite(go[pb.start])
    assert np.all(hc[p, v] <= go[fs] * (1 + 1e-9) + 1e-9)
    assert np.all(gc[p, v] <= come[fs] * (1 + 1e-9) + 1e-9)
    assert np.all(hc >= h0) and np.all(gc >= g0)
    assert np.mean(hc[p, v] > h0[p, v] + 0.5) > 0.3 and np.mean(gc[p, v] > g0[p, v] + 0.5) > 0.3
    # at the start: most of the gap between the map-free bound and the optimum closed
    i0 = np.flatnonzero(fs == pb.start)[0]
    assert hc[p[i0], v[i0]] - h0[p[i0], v[i0]] >= 0.6 * (go[pb.start] - h0[p[i0], v[i0]])
    # inf only where the goal cannot be reached / the state cannot be reached
    assert np.all(~np.isfinite(go[fs][~np.isfinite(hc[p, v])]))
    assert np.all(~np.isfinite(come[fs][~np.isfinite(gc[p, v])]))


def test_bounds_are_consistent_on_every_edge(crowd_problem):
    """h(x) <= c(x, x') + h(x') and g(x') <= g(x) + c(x, x') on every collision-free edge
    between free states (the exact search's A* needs a consistent heuristic), for the
    RRT* state bounds and the exact search's heuristic."""
    pb = crowd_problem
    src, dst, c = all_edges(pb)
    ok = np.isfinite(c)
    src, dst, c = src[ok], dst[ok], c[ok]
    assert (c > pb.table.cost.max()).any()      # some edges pay a real crowd cost
    h, g = state_bounds(pb)
    ha = goal_distance_heuristic(pb, 0.5)
    for hh in (h, ha):
        fin = np.isfinite(hh[dst])
        assert np.all(hh[src][fin] <= c[fin] + hh[dst][fin] + 1e-9 * (1 + hh[src][fin]))
        assert np.all(~np.isfinite(hh[src][~fin]) | ~np.isfinite(hh[dst][~fin]))
    fin = np.isfinite(g[src])
    assert np.all(g[dst][fin] <= g[src][fin] + c[fin] + 1e-9 * (1 + g[dst][fin]))


def test_square_dwell_matches_the_transformed_cells(db, swept):
    """The per-primitive dwell near the start and end points (compiled, from the runs of
    the representatives under all 8 symmetry elements) equals a direct sum over the
    explicitly transformed cells."""
    from hawheel_core.rrt.edgekernel import square_dwell
    from hawheel_core.rrt.edges import build_edge_model
    from hawheel_core.rrt.lattice import build_lattice
    from tests.rrt.synthetic_db import all_symmetries, box_layers

    table, rep_sw, full_sw = all_symmetries(db, swept)
    lay = box_layers((6.0, 4.0))
    lat = build_lattice(np.array([[0.0, 0.0], [6.0, 4.0]]), db.grid)
    em = build_edge_model(lat, lay.occupancy, lay.probability, lay.origin, 0.1, table,
                          rep_sw, w_p=1.0)
    r, ratio = 3, 5
    ex, ey = table.dx.astype(np.int64) * ratio, table.dy.astype(np.int64) * ratio
    a, b = np.zeros(table.n), np.zeros(table.n)
    k = em.kern
    square_dwell(em.rep, em.sym, ex, ey, r, em.run_ptr, em.run_base, em.run_cstart,
                 k.cell_dwell, float(k.scale), a, b)
    scale = float(k.scale)
    for i in range(table.n):
        c = full_sw.cells[full_sw.indptr[i]:full_sw.indptr[i + 1]]
        d = full_sw.dwell[full_sw.indptr[i]:full_sw.indptr[i + 1]]
        in_e = (np.abs(c[:, 0] - ex[i] + 0.5) < r) & (np.abs(c[:, 1] - ey[i] + 0.5) < r)
        in_s = (np.abs(c[:, 0] + 0.5) < r) & (np.abs(c[:, 1] + 0.5) < r) & ~in_e
        assert a[i] == pytest.approx(float(d[in_s].sum()) * scale, rel=1e-5, abs=1e-9)
        assert b[i] == pytest.approx(float(d[in_e].sum()) * scale, rel=1e-5, abs=1e-9)
    # (the tiled table keeps the representatives' end offsets, so under a symmetry the
    # end square may miss the transformed cells: B is 0 there, still a correct sum)
    assert (a > 0).all() and (b > 0).sum() > table.n // 8


def test_horizon_only_lowers_far_bounds(crowd_problem, monkeypatch):
    """With the horizon the crowd-aware weights are skipped on moves of no chain below
    HORIZON x h(start): the move bounds never rise, h(start) is unchanged, and RRT*'s
    informed sets below the horizon are the same."""
    from hawheel_core.rrt import bounds

    pb = crowd_problem
    hz, gz = move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start, pb.edges)
    sz = state_bounds(pb)
    monkeypatch.setattr(bounds, "HORIZON", np.inf)
    hf, gf = move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start, pb.edges)
    sf = state_bounds(pb)
    # (beyond it a move keeps its least cost even where all its primitives collide)
    assert np.all(hz <= hf) and np.all(gz <= gf)
    p0, v0 = pb.start // pb.lat.hs, pb.start % pb.lat.n_speed
    assert hz[p0, v0] == hf[p0, v0]
    fs = pb.free_states
    kz, kf = sz[0][fs] + sz[1][fs], sf[0][fs] + sf[1][fs]
    c0 = sf[0][pb.start]
    for f in (1.0, 1.05, 1.1, 1.15):
        assert np.array_equal(kz < f * c0, kf < f * c0)
    assert np.mean(kf < 1.15 * c0) > 0.2


@pytest.mark.parametrize("visits", [1, 2])
def test_capped_member_visits_stay_admissible_and_consistent(crowd_problem, monkeypatch,
                                                             visits):
    """Past the cap a group's unvisited members count with the group's floor: still
    never above the true costs, never below the map-free bounds, and consistent on
    every true edge (the synthetic classes have 1-4 members: a cap of 1 or 2 binds)."""
    from hawheel_core.rrt import bounds

    pb = crowd_problem
    monkeypatch.setattr(bounds, "VISITS_PER_MOVE", visits)
    monkeypatch.setattr(bounds, "HORIZON", np.inf)
    hc, gc = move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start, pb.edges)
    h0, g0 = move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start)
    go, come = cost_to_go(pb), cost_to_go(pb, come=True)
    fs = pb.free_states
    p, v = fs // pb.lat.hs, fs % pb.lat.n_speed
    assert np.all(hc[p, v] <= go[fs] * (1 + 1e-9) + 1e-9)
    assert np.all(gc[p, v] <= come[fs] * (1 + 1e-9) + 1e-9)
    assert np.all(hc >= h0) and np.all(gc >= g0)
    src, dst, c = all_edges(pb)
    ok = np.isfinite(c) & np.isfinite(hc.ravel()[(dst // pb.lat.hs) * pb.lat.n_speed
                                               + dst % pb.lat.n_speed])
    hs_ = hc.ravel()[(src[ok] // pb.lat.hs) * pb.lat.n_speed + src[ok] % pb.lat.n_speed]
    hd_ = hc.ravel()[(dst[ok] // pb.lat.hs) * pb.lat.n_speed + dst[ok] % pb.lat.n_speed]
    assert np.all(hs_ <= c[ok] + hd_ + 1e-9 * (1 + hs_))


def test_the_problem_build_prepares_the_map_independent_bound_tables(db, swept):
    """build_problem works out the move classes, tiles, group floors and class boxes
    (``bounds.prepare``), so the timed search reuses them (the same objects) and gets
    the same bounds as a cold computation."""
    from hawheel_core.rrt import bounds

    w = room_world((6.0, 4.0), [rect(2.4, 0.0, 3.6, 2.4)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    bounds._MEMO.clear()
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    held = {k: id(v) for k, v in bounds._MEMO.items()}
    assert set(held) == {"classes", "tiles", "groups", "boxes"}
    warm = state_bounds(pb)
    assert {k: id(v) for k, v in bounds._MEMO.items()} == held     # nothing recomputed
    bounds._MEMO.clear()
    for a, b in zip(warm, state_bounds(pb), strict=True):
        np.testing.assert_array_equal(a, b)
