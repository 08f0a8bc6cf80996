"""The exact lattice search against brute-force relaxation of every edge."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.rrt.exact import exact_search
from hawheel_core.rrt.planner import problem_for_world
from tests.rrt.synthetic_db import all_edges, rect, room_world


def brute_force(pb) -> float:
    """Bellman-Ford over all edges between free states (direct evaluation, no cache)."""
    lat = pb.lat
    src, dst, c = all_edges(pb)
    dist = np.full(lat.n_states, np.inf)
    dist[pb.start] = 0.0
    for _ in range(pb.free_states.size):
        new = dist.copy()
        np.minimum.at(new, dst, dist[src] + c)
        if np.array_equal(new, dist):
            break
        dist = new
    return float(dist[pb.goal].min())


@pytest.mark.parametrize("two", [False, True])
def test_exact_equals_brute_force(two, db, swept, db2, swept2) -> None:
    d, sw = (db2, swept2) if two else (db, swept)
    w = room_world((6.0, 4.0), [rect(3.0, 0.0, 3.2, 2.0)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0),
                   start_speed=0.0 if two else 0.5)
    pb = problem_for_world(w, w.global_planner, d, swept=sw)
    want = brute_force(pb)
    assert np.isfinite(want)
    astar = exact_search(pb, v_max=d.grid.v_max)
    dijk = exact_search(pb, v_max=d.grid.v_max, heuristic=False)
    assert astar.found and dijk.found
    assert astar.cost == pytest.approx(want, rel=1e-6)
    assert dijk.cost == pytest.approx(want, rel=1e-6)
    assert astar.iterations <= dijk.iterations
    # the returned chain really costs what it says
    lat = pb.lat
    pos = astar.states[:-1] // lat.hs
    chain = pb.table.cost[astar.prims] + pb.edges.w_p * pb.edges.evaluate(pos, astar.prims)
    assert chain.sum() == pytest.approx(astar.cost, rel=1e-6)
    assert pb.goal[astar.states[-1]]


def test_unreachable_goal_is_reported(db, swept) -> None:
    w = room_world((5.0, 4.0), [rect(2.4, 0.0, 2.6, 4.0)], start=(1.0, 1.0, 0.0), goal=(4.0, 1.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    res = exact_search(pb, v_max=db.grid.v_max)
    assert not res.found and res.cost == np.inf


@pytest.mark.parametrize("horizon", [0.3, 1.0])
def test_deferred_edges_and_revisits_keep_the_optimum(horizon, db, swept, monkeypatch) -> None:
    """A short horizon makes the search come back to expanded states (markers) many
    times; the optimum is the eager Dijkstra's."""
    from hawheel_core.rrt import exact

    w = room_world((6.0, 4.0), [rect(3.0, 0.0, 3.2, 2.0)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    want = exact_search(pb, v_max=db.grid.v_max, heuristic=False).cost
    monkeypatch.setattr(exact, "HORIZON", horizon)
    got = exact_search(pb, v_max=db.grid.v_max)
    assert got.found and got.cost == pytest.approx(want, rel=1e-9)
    assert got.cost == pytest.approx(brute_force(pb), rel=1e-6)
