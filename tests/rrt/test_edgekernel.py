"""The compiled edge kernels (``rrt/edgekernel.py``) against the numpy path: the same
collisions and crowd costs (all 8 symmetry elements, a layer full of probability
changes), through the dense and the hash cache, and the same RRT* plan."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.rrt.edges import build_edge_model
from hawheel_core.rrt.lattice import build_lattice
from hawheel_core.rrt.planner import problem_for_world
from hawheel_core.rrt.rrt_star import rrt_star
from tests.rrt.synthetic_db import all_symmetries, box_layers, fill_rect, rect, room_world

BOUNDS = np.array([[0.0, 0.0], [6.0, 4.0]])


def noisy_layers():
    """Walls, a block, and a crowd layer with a different probability in most cells of
    one half (mixed runs everywhere) next to constant patches."""
    lay = box_layers((6.0, 4.0))
    fill_rect(lay.occupancy, 0.1, 2.0, 1.0, 2.3, 2.5, True)
    rng = np.random.default_rng(0)
    half = lay.probability[:, 30:]
    half[:] = np.round(rng.random(half.shape), 1) * (rng.random(half.shape) < 0.7)
    fill_rect(lay.probability, 0.1, 0.5, 2.5, 1.8, 3.8, 0.4)
    return lay


@pytest.mark.parametrize("cache_limit", [1 << 29, 0])
def test_kernel_equals_the_numpy_path(db, swept, cache_limit) -> None:
    table, rep_sw, _ = all_symmetries(db, swept)
    lay = noisy_layers()
    lat = build_lattice(BOUNDS, db.grid)
    em = build_edge_model(lat, lay.occupancy, lay.probability, lay.origin, 0.1, table,
                          rep_sw, w_p=3.0, cache_limit=cache_limit)
    assert em.kern is not None
    rng = np.random.default_rng(5)
    pos = lat.in_bounds_positions()[rng.integers(0, lat.nx * lat.ny, 4000)]
    k = rng.integers(0, table.n, 4000)
    want = em.evaluate_numpy(pos, k)
    got = em.evaluate(pos, k)
    fin = np.isfinite(want)
    assert np.array_equal(fin, np.isfinite(got))
    assert (~fin).any() and (want[fin] == 0).any() and (want[fin] > 0).sum() > 500
    np.testing.assert_allclose(got[fin], want[fin], rtol=1e-12, atol=1e-14)
    one = np.array([em._evaluate_one(int(p), int(q)) for p, q in zip(pos[:300], k[:300],
                                                                     strict=True)])
    np.testing.assert_allclose(one, got[:300], rtol=0, atol=0)
    # through the cache (dense or hash): w_p crowd, the float32-stored values
    cidx = pos * table.n + k
    em.compiled = False
    ref = em.extra(cidx)
    em.clear_cache()
    em.compiled = True
    first = em.extra(cidx)
    again = em.extra(cidx)          # now from the cache
    fr = np.isfinite(ref)
    assert np.array_equal(fr, np.isfinite(first)) and np.array_equal(first, again)
    np.testing.assert_allclose(first[fr], ref[fr], rtol=1e-6, atol=1e-6)
    assert em.extra_one(int(cidx[7])) == pytest.approx(first[7], rel=1e-12)


def test_rrt_plan_is_the_same_with_and_without_the_kernel(db, swept) -> None:
    w = room_world((6.0, 4.0), [rect(2.9, 0.0, 3.1, 2.4)],
                   crowds=[(rect(3.5, 2.0, 5.0, 4.0), 0.5), (rect(1.0, 2.5, 2.0, 3.5), 0.3)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    out = []
    for compiled in (False, True):
        pb.edges.compiled = compiled
        pb.edges.clear_cache()
        out.append(rrt_star(pb, 4000, np.random.default_rng(11)))
    pb.edges.compiled = True
    a, b = out
    assert a.found and b.found
    assert a.cost == b.cost and np.array_equal(a.states, b.states)
    assert np.array_equal(a.prims, b.prims) and np.array_equal(a.tree_edges, b.tree_edges)
    np.testing.assert_array_equal(a.anytime[:, [0, 2]], b.anytime[:, [0, 2]])
