"""The compiled RRT* loop (``rrt/treekernel.py``) takes the same steps as the Python loop
of ``rrt_star``: the same tree, plan, anytime curve and pruning counts for the same seed
(one and two speeds, pruned and whole-map, goal bias, a capped tree)."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.rrt.planner import problem_for_world
from hawheel_core.rrt.rrt_star import rrt_star
from tests.rrt.synthetic_db import rect, room_world


@pytest.mark.parametrize("two_speeds", [False, True])
def test_compiled_loop_equals_the_python_loop(request, two_speeds) -> None:
    db = request.getfixturevalue("db2" if two_speeds else "db")
    swept = request.getfixturevalue("swept2" if two_speeds else "swept")
    w = room_world((6.0, 4.0), [rect(2.9, 0.0, 3.1, 2.4)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5), (rect(1.0, 2.5, 2.0, 3.5), 0.3)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    cases = [dict(n_iter=5000), dict(n_iter=5000, prune=False),
             dict(n_iter=3000, goal_bias=0.2), dict(n_iter=3000, gamma=2.0),
             dict(n_iter=40)]   # 40 iterations: at most 81 nodes, fewer than the samples
    for kw in cases:
        n_iter = kw.pop("n_iter")
        out = []
        for compiled in (False, True):
            pb.edges.clear_cache()
            out.append(rrt_star(pb, n_iter, np.random.default_rng(5), compiled=compiled, **kw))
        a, b = out
        assert a.found == b.found and a.cost == b.cost
        assert np.array_equal(a.states, b.states) and np.array_equal(a.prims, b.prims)
        assert np.array_equal(a.tree_edges, b.tree_edges)
        assert a.iterations == b.iterations and a.tree_nodes == b.tree_nodes
        assert a.pruned == b.pruned
        np.testing.assert_array_equal(a.anytime[:, [0, 2]], b.anytime[:, [0, 2]])
        assert np.all(np.diff(b.anytime[:, 1]) >= 0)      # clock read in order
    assert b.found or n_iter == 40


def test_compiled_loop_prunes_on_a_map_with_a_solution(db, swept) -> None:
    """On a larger room pruning skips samples; still identical, and the best cost never
    rises."""
    w = room_world((8.0, 6.0), [rect(3.9, 0.0, 4.1, 2.2), rect(3.9, 3.8, 4.1, 6.0)],
                   crowds=[(rect(1.5, 2.5, 3.0, 5.5), 0.6)], start=(1.0, 1.0, 0.0),
                   goal=(6.5, 4.5))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    out = []
    for compiled in (False, True):
        pb.edges.clear_cache()
        out.append(rrt_star(pb, 15_000, np.random.default_rng(2), compiled=compiled))
    a, b = out
    assert b.found and b.pruned > 0 and a.pruned == b.pruned
    assert a.cost == b.cost and np.array_equal(a.tree_edges, b.tree_edges)
    assert np.all(np.diff(b.anytime[:, 2]) < 0)


def test_the_search_compiles_nothing_after_the_problem_is_built(db, swept) -> None:
    """build_problem warms the compiled loop for the index's own dtypes (int32 lists
    where they fit): the first search adds no signature, so it is not timed compiling."""
    from hawheel_core.rrt import treekernel as tk

    w = room_world((6.0, 4.0), [rect(2.9, 0.0, 3.1, 2.4)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5)], start=(1.0, 1.0, 0.0),
                   goal=(5.0, 1.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    assert pb.index.flat is not None
    n0 = len(tk.run_chunk.signatures)
    assert n0 >= 1
    res = rrt_star(pb, 500, np.random.default_rng(0))
    assert res.iterations > 0
    assert len(tk.run_chunk.signatures) == n0
