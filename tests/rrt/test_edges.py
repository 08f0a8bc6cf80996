"""Edge collision and crowd cost against a naive per-cell loop; exposure additivity; index."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core.rrt.edges import build_edge_model, build_index
from hawheel_core.rrt.lattice import build_lattice
from tests.rrt.synthetic_db import all_symmetries, box_layers, fill_rect

BOUNDS = np.array([[0.0, 0.0], [6.0, 4.0]])


def layers():
    lay = box_layers((6.0, 4.0))
    fill_rect(lay.occupancy, 0.1, 2.0, 1.0, 2.3, 2.5, True)
    fill_rect(lay.probability, 0.1, 3.5, 0.0, 5.0, 4.0, 0.4)
    fill_rect(lay.probability, 0.1, 4.0, 1.0, 4.5, 1.5, 0.9)
    return lay


def naive(lay, lat, db, swept, pos, k):
    i = pos % lat.px - lat.pad
    j = pos // lat.px - lat.pad
    mx, my = int(round(i * 0.5 / 0.1)), int(round(j * 0.5 / 0.1))
    a, b = swept.indptr[k], swept.indptr[k + 1]
    ny, nx = lay.occupancy.shape
    crowd = 0.0
    m = swept.dwell.sum() / db.table.duration.sum()
    for (cx, cy), dw in zip(swept.cells[a:b], swept.dwell[a:b], strict=True):
        x, y = mx + cx, my + cy
        if not (0 <= x < nx and 0 <= y < ny) or lay.occupancy[y, x]:
            return math.inf
        crowd += dw * lay.probability[y, x] / m
    return crowd


@pytest.mark.parametrize("cache", ["dense", "hash", "none"])
def test_evaluate_matches_a_naive_loop(db, swept, cache) -> None:
    lay = layers()
    lat = build_lattice(BOUNDS, db.grid)
    em = build_edge_model(lat, lay.occupancy, lay.probability, lay.origin, 0.1, db.table, swept,
                          w_p=10.0, cache_limit={"dense": 1 << 30, "hash": 1, "none": 0}[cache])
    assert (em.cache is not None) == (cache == "dense")
    assert (em.hkeys is not None) == (cache == "hash")
    rng = np.random.default_rng(0)
    pos = lat.in_bounds_positions()[rng.integers(0, lat.nx * lat.ny, 400)]
    k = rng.integers(0, db.table.n, 400)
    want = np.array([naive(lay, lat, db, swept, p, q) for p, q in zip(pos, k, strict=True)])
    assert np.isinf(want).any() and (want[np.isfinite(want)] > 0).any()
    assert (want == 0).any()
    got = em.evaluate(pos, k)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9)  # dwell is float32
    cidx = pos * db.table.n + k
    for _ in range(2):  # second pass from the cache
        np.testing.assert_allclose(em.crowd(cidx), want, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(em.cost(cidx), db.table.cost[k] + 10.0 * want, rtol=1e-6)
    # the scalar path (first candidate of lazy_min), cold and from the cache
    em.clear_cache()
    for _ in range(2):
        one = np.array([em.extra_one(int(c)) for c in cidx])
        np.testing.assert_allclose(one, 10.0 * want, rtol=1e-6, atol=1e-6)


def straight(db, h, cells):
    t = db.table
    sel = (t.start_heading == h) & (t.end_heading == h) & (np.abs(t.dx) + np.abs(t.dy) == cells)
    return int(np.flatnonzero(sel)[0])


def test_exposure_is_additive_and_thesis_count_is_not(db, swept) -> None:
    lay = box_layers((6.0, 4.0))
    fill_rect(lay.probability, 0.1, 0.0, 0.0, 6.0, 4.0, 0.3)
    lat = build_lattice(BOUNDS, db.grid)
    k1, k2 = straight(db, 0, 1), straight(db, 0, 2)
    p0 = int(lat.pos_index(3, 4))
    p1 = int(lat.pos_index(4, 4))
    ex = build_edge_model(lat, lay.occupancy, lay.probability, lay.origin, 0.1, db.table, swept,
                          w_p=1.0)
    whole = ex.evaluate(np.array([p0]), np.array([k2]))[0]
    parts = ex.evaluate(np.array([p0, p1]), np.array([k1, k1])).sum()
    assert whole > 0
    assert whole == pytest.approx(parts, rel=1e-9)
    th = build_edge_model(lat, lay.occupancy, lay.probability, lay.origin, 0.1, db.table, swept,
                          w_p=1.0, mode="thesis", n_sigma=10, states=db.states)
    w_t = th.evaluate(np.array([p0]), np.array([k2]))[0]
    p_t = th.evaluate(np.array([p0, p1]), np.array([k1, k1])).sum()
    assert w_t == pytest.approx(10 * 0.3) and p_t == pytest.approx(2 * w_t)


def test_index_groups(db2) -> None:
    lat = build_lattice(BOUNDS, db2.grid)
    idx = build_index(lat, db2.table)
    t = db2.table
    s = int(lat.state_index(5, 4, 1, 1))
    g = s % lat.hs
    h, v = divmod(g, lat.n_speed)
    assert set(idx.in_prim[g].tolist()) == set(
        np.flatnonzero((t.end_heading == h) & (t.end_speed == v)).tolist())
    assert np.all(np.diff(idx.in_cost[g]) >= 0)
    for k, sd in zip(idx.in_prim[g], idx.in_sdelta[g], strict=True):
        i, j, hs, vs = lat.decode(s - sd)
        assert (i, j, hs, vs) == (5 - t.dx[k], 4 - t.dy[k], t.start_heading[k], t.start_speed[k])
    for k, sd in zip(idx.out_prim[g], idx.out_sdelta[g], strict=True):
        i, j, he, ve = lat.decode(s + sd)
        assert (t.start_heading[k], t.start_speed[k]) == (h, v)
        assert (i, j, he, ve) == (5 + t.dx[k], 4 + t.dy[k], t.end_heading[k], t.end_speed[k])


def test_single_edge_path_matches_the_batch_path(db, swept) -> None:
    lay = layers()
    lat = build_lattice(BOUNDS, db.grid)
    em = build_edge_model(lat, lay.occupancy, lay.probability, lay.origin, 0.1, db.table, swept,
                          w_p=10.0, cache_limit=0)
    rng = np.random.default_rng(4)
    pos = lat.in_bounds_positions()[rng.integers(0, lat.nx * lat.ny, 300)]
    k = rng.integers(0, db.table.n, 300)
    batch = em.evaluate(pos, k)
    one = np.array([em.evaluate(pos[i:i + 1], k[i:i + 1])[0] for i in range(300)])
    assert np.isinf(batch).any() and (batch[np.isfinite(batch)] > 0).any()
    np.testing.assert_allclose(one, batch, rtol=1e-9, atol=1e-12)


def test_symmetry_runs_match_explicitly_transformed_cells(db, swept) -> None:
    """Edges of primitives stored as (representative, sym) give the same answers as the
    same primitives with their cells transformed explicitly (all 8 symmetry elements)."""
    table, rep_sw, full_sw = all_symmetries(db, swept)
    lay = layers()
    lat = build_lattice(BOUNDS, db.grid)
    args = (lat, lay.occupancy, lay.probability, lay.origin, 0.1, table)
    em_rep = build_edge_model(*args, rep_sw, w_p=1.0, cache_limit=0)
    em_full = build_edge_model(*args, full_sw, w_p=1.0, cache_limit=0)
    rng = np.random.default_rng(7)
    pos = lat.in_bounds_positions()[rng.integers(0, lat.nx * lat.ny, 2000)]
    k = rng.integers(0, table.n, 2000)
    want = em_full.evaluate(pos, k)
    assert np.isinf(want).any() and (want[np.isfinite(want)] > 0).any() and (want == 0).any()
    np.testing.assert_allclose(em_rep.evaluate(pos, k), want, rtol=1e-6, atol=1e-9)
    one = np.array([em_rep.evaluate(pos[i:i + 1], k[i:i + 1])[0] for i in range(300)])
    np.testing.assert_allclose(one, want[:300], rtol=1e-6, atol=1e-9)


def test_run_geometry_is_persisted_and_a_damaged_file_is_rebuilt(db, swept, tmp_path) -> None:
    from hawheel_core.rrt import edges

    def fresh():
        edges._GEOMETRY.clear()
        return edges.run_geometry(db.table, swept, cache_dir=tmp_path)

    built = fresh()
    files = list(tmp_path.glob("runs-*.npz"))
    assert len(files) == 1
    loaded = fresh()
    for name in ("trep", "tsym", "run_ptr", "run_dwell", "run_cstart", "run_len", "run_sym",
                 "bbox", "cell_dwell"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(built, name))
    assert loaded.reach == built.reach and loaded.dwell_scale == built.dwell_scale
    files[0].write_bytes(b"not a zip file")
    again = fresh()
    np.testing.assert_array_equal(again.run_dwell, built.run_dwell)
    assert files[0].stat().st_size > 100   # rewritten
    edges._GEOMETRY.clear()

