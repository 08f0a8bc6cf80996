"""The compiled move-relaxation searches (``rrt/boundkernel.py``) against references:
the plain Dijkstra against scipy's on the explicit move graph, the tiles against the
dwell of the explicitly transformed cells, the tile floors and tile collisions against
the exact edge costs of every edge."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from hawheel_core.rrt import bounds
from hawheel_core.rrt.boundkernel import fixed_dijkstra
from hawheel_core.rrt.planner import problem_for_world
from tests.rrt.synthetic_db import all_symmetries, rect, room_world


def scipy_move_bounds(lat, table, free, goal, start):
    """(h, g) (n_pos, S) of the move relaxation with the least-cost weights, built as an
    explicit sparse graph (every (kept node, move) pair) and searched by scipy."""
    H, S = lat.n_heading, lat.n_speed
    kept = free.reshape(lat.n_pos, H, S).any(axis=1).ravel()
    pgoal = goal.reshape(lat.n_pos, H, S).any(axis=1).ravel() & kept
    dpos = table.dy.astype(np.int64) * lat.px + table.dx.astype(np.int64)
    key = np.stack([table.start_speed, dpos, table.end_speed], axis=1).astype(np.int64)
    ukey, inv = np.unique(key, axis=0, return_inverse=True)
    cmin = np.full(ukey.shape[0], np.inf)
    np.minimum.at(cmin, inv.ravel(), table.cost)
    rows, cols, w = [], [], []
    for node in np.flatnonzero(kept):
        p, v = divmod(int(node), S)
        for m in np.flatnonzero(ukey[:, 0] == v):
            t = (p + ukey[m, 1]) * S + ukey[m, 2]
            if 0 <= t < kept.size and kept[t]:
                rows.append(node)
                cols.append(t)
                w.append(cmin[m])
    n = lat.n_pos * S
    graph = sp.csr_matrix((w, (rows, cols)), shape=(n, n))
    h = dijkstra(graph.T.tocsr(), directed=True, indices=np.flatnonzero(pgoal), min_only=True)
    s0 = (start // lat.hs) * S + start % S
    g = dijkstra(graph, directed=True, indices=[s0], min_only=True).ravel()
    return h.reshape(lat.n_pos, S), g.reshape(lat.n_pos, S)


@pytest.fixture(scope="module")
def crowd_problem(db, swept):
    w = room_world((6.0, 4.0), [rect(2.9, 0.0, 3.1, 2.4), rect(1.6, 2.9, 1.8, 4.0)],
                   crowds=[(rect(1.5, 0.5, 2.5, 2.5), 0.6), (rect(3.5, 2.0, 5.0, 4.0), 0.3)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 1.0))
    return problem_for_world(w, w.global_planner, db, swept=swept)


@pytest.mark.parametrize("two_speeds", [False, True])
def test_fixed_dijkstra_equals_scipy_on_the_explicit_graph(request, two_speeds):
    db = request.getfixturevalue("db2" if two_speeds else "db")
    swept = request.getfixturevalue("swept2" if two_speeds else "swept")
    w = room_world((6.0, 4.0), [rect(2.4, 0.0, 3.6, 2.4)], start=(1.0, 1.0, 0.0),
                   goal=(5.0, 1.0), start_speed=0.0 if two_speeds else 0.5)
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    want_h, want_g = scipy_move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start)
    h, g = bounds.move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start)
    assert np.isfinite(want_h).sum() > 30 and np.isfinite(want_g).sum() > 30
    assert np.array_equal(np.isfinite(h), np.isfinite(want_h))
    assert np.array_equal(np.isfinite(g), np.isfinite(want_g))
    fin = np.isfinite(want_h)
    np.testing.assert_allclose(h[fin], want_h[fin] * (1 - 1e-6), rtol=1e-12, atol=1e-12)
    fin = np.isfinite(want_g)
    np.testing.assert_allclose(g[fin], want_g[fin] * (1 - 1e-6), rtol=1e-12, atol=1e-12)
    # the kernel alone, reverse search from one node (not the goal set)
    mc = bounds.move_classes(pb.lat, pb.table)
    kept = pb.free.reshape(pb.lat.n_pos, -1, pb.lat.n_speed).any(axis=1).ravel()
    node = int(np.flatnonzero(kept)[kept.sum() // 2])
    d = fixed_dijkstra(np.array([node]), True, kept, pb.lat.n_speed, pb.lat.n_pos, mc.vs,
                       mc.ve, mc.dpos, mc.rv[0], mc.rv[1], mc.cmin)
    goal = np.zeros(pb.lat.n_states, dtype=bool)
    goal[(node // pb.lat.n_speed) * pb.lat.hs + node % pb.lat.n_speed] = True
    ref, _ = scipy_move_bounds(pb.lat, pb.table, pb.free, goal, pb.start)
    assert np.array_equal(np.isfinite(d), np.isfinite(ref.ravel()))
    np.testing.assert_allclose(d[np.isfinite(d)], ref.ravel()[np.isfinite(d)], rtol=1e-12)


def member_tiles(t_ab, t_dw, rep, sym):
    """(a, b, dwell) (n, T) of every primitive: its representative's tiles mapped by its
    symmetry element (mirror b -> -b - 1, then quarter turns (a, b) -> (-b - 1, a))."""
    a = t_ab[rep, :, 0].astype(np.int64)
    b = t_ab[rep, :, 1].astype(np.int64)
    s = np.asarray(sym, dtype=np.int64)[:, None]
    b = np.where(s >= 4, -b - 1, b)
    for turn in range(1, 4):
        on = (s & 3) >= turn
        a, b = np.where(on, -b - 1, a), np.where(on, a, b)
    return a, b, t_dw[rep]


def test_tiles_hold_the_dwell_of_the_transformed_cells(db, swept):
    """Each primitive's tiles (of its representative, mapped by its symmetry element,
    all 8 elements) hold its dwell in those tiles of the explicitly transformed cells,
    the largest first, negative exactly when the tile is entirely swept."""
    from hawheel_core.rrt.edges import build_edge_model
    from hawheel_core.rrt.lattice import build_lattice
    from tests.rrt.synthetic_db import box_layers

    table, rep_sw, full_sw = all_symmetries(db, swept)
    lay = box_layers((6.0, 4.0))
    lat = build_lattice(np.array([[0.0, 0.0], [6.0, 4.0]]), db.grid)
    em = build_edge_model(lat, lay.occupancy, lay.probability, lay.origin, 0.1, table,
                          rep_sw, w_p=1.0)
    ratio = 5
    t_ab, t_dw, _ = bounds._tiles(em, ratio)
    a, b, d = member_tiles(t_ab, t_dw, em.rep, em.sym)
    scale = float(em.dwell_scale)
    n_full = 0
    for i in range(table.n):
        c = full_sw.cells[full_sw.indptr[i]:full_sw.indptr[i + 1]].astype(np.int64)
        dw = full_sw.dwell[full_sw.indptr[i]:full_sw.indptr[i + 1]].astype(np.float64)
        ta, tb = c[:, 0] // ratio, c[:, 1] // ratio
        tiles, where = np.unique(np.stack([ta, tb], axis=1), axis=0, return_inverse=True)
        where = where.ravel()
        sums = np.bincount(where, weights=dw) * scale
        counts = np.bincount(where)
        top = np.sort(sums)[::-1][:bounds.TILES]
        got = np.abs(d[i][d[i] != 0])
        np.testing.assert_allclose(got, top[:got.size], rtol=1e-5)
        assert got.size == min(bounds.TILES, tiles.shape[0])
        for t in range(got.size):
            j = np.flatnonzero((tiles[:, 0] == a[i, t]) & (tiles[:, 1] == b[i, t]))
            assert j.size == 1
            assert abs(d[i, t]) == pytest.approx(sums[j[0]], rel=1e-5)
            assert (d[i, t] < 0) == (counts[j[0]] == ratio * ratio)
            n_full += d[i, t] < 0
    assert n_full > 0


def test_tile_floors_and_collisions_bound_every_edge(crowd_problem):
    """For every edge (free position, primitive): the tile floor never exceeds the exact
    crowd cost and a full occupied tile only where the edge really collides; the group
    floors never exceed their members' floors."""
    pb = crowd_problem
    em, lat = pb.edges, pb.lat
    ratio = int(em.pos_base[1, 0] - em.pos_base[0, 0])
    t_ab, t_dw, A = bounds._tiles(em, ratio)
    E = max(A + 2 - lat.pad, 1)
    tpos, tw, q, tocc = bounds.tile_layers(em, lat, ratio, E)
    a, b, d = member_tiles(t_ab, t_dw, em.rep, em.sym)
    off = b * tw + a
    pos = np.unique(pb.free_states // lat.hs)
    P = np.repeat(pos, pb.table.n)
    K = np.tile(np.arange(pb.table.n), pos.size)
    exact = em.evaluate(P, K)
    x = tpos[P][:, None] + off[K]
    dw = d[K]
    floor = (np.abs(dw) * q[x]).sum(axis=1)
    hit = ((dw < 0) & tocc[x]).any(axis=1)
    ok = np.isfinite(exact)
    assert ok.any() and (~ok).any() and (exact[ok] > 0).mean() > 0.2
    assert np.all(floor[ok] <= exact[ok] * (1 + 1e-6) + 1e-9)
    assert not hit[ok].any()
    assert hit[~ok].mean() > 0.2        # many collisions are seen without the cells
    assert np.mean(floor[ok][exact[ok] > 0] >= 0.5 * exact[ok][exact[ok] > 0]) > 0.5
    # group floors: the common part of their members' tiles
    mc = bounds.move_classes(lat, pb.table)
    g_off, g_dw = bounds._group_floors(em, mc, t_ab, t_dw, A, tw)
    for p in pos[::7]:
        gfl = (np.abs(g_dw) * q[tpos[p] + g_off]).sum(axis=1)
        gfull = ((g_dw < 0) & tocc[tpos[p] + g_off]).any(axis=1)
        mfl = (np.abs(d) * q[tpos[p] + off]).sum(axis=1)
        mhit = ((d < 0) & tocc[tpos[p] + off]).any(axis=1)
        for g in range(mc.g_ptr.size - 1):
            ks = mc.prim[mc.g_ptr[g]:mc.g_ptr[g + 1]]
            assert np.all(gfl[g] <= mfl[ks] * (1 + 1e-6) + 1e-12)
            if gfull[g]:
                assert mhit[ks].all()


def test_tiles_are_kept_on_disk_next_to_the_run_geometry(crowd_problem, tmp_path,
                                                        monkeypatch):
    """Written once, read back equal without the kernel (so without the cells' dwell); a
    damaged file is recomputed and rewritten."""
    import copy
    import dataclasses

    em = copy.copy(crowd_problem.edges)
    assert em.geometry is not None
    em.geometry = dataclasses.replace(em.geometry, path=tmp_path / "runs-test.npz")
    monkeypatch.setattr(bounds, "_MEMO", {})
    t_ab, t_dw, A = bounds._tiles(em, 5)
    files = list(tmp_path.glob("runs-test.tiles5-*.npz"))
    assert len(files) == 1
    monkeypatch.setattr(bounds, "_MEMO", {})
    with monkeypatch.context() as m:
        m.setattr(bounds, "rep_tiles", None)   # a kernel call would fail now
        t_ab2, t_dw2, A2 = bounds._tiles(em, 5)
    assert np.array_equal(t_ab2, t_ab) and np.array_equal(t_dw2, t_dw) and A2 == A
    files[0].write_bytes(b"not a zip file")
    monkeypatch.setattr(bounds, "_MEMO", {})
    t_ab3, t_dw3, _ = bounds._tiles(em, 5)
    assert np.array_equal(t_ab3, t_ab) and np.array_equal(t_dw3, t_dw)
    assert bounds._load_tiles(files[0], t_dw.shape[0]) is not None


def test_crowd_search_grows_its_heap_and_equals_the_map_free_search_on_an_open_room(
        db2, swept2):
    """In an open room (no crowd, no wall but the border) every crowd-aware move weight
    away from the border is the least cost of its class, so where both searches reach a
    node they give the same distance. The crowd-aware search starts from a heap sized
    for one node's moves and grows it between settled nodes (every search does): an
    entry lost on growing shows as a larger distance (measured: up to 2.3 s)."""
    w = room_world((28.0, 20.0), [], crowds=[], start=(1.0, 18.5, 0.0), goal=(26.5, 2.5))
    pb = problem_for_world(w, w.global_planner, db2, swept=swept2)
    hc, gc = bounds.move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start, pb.edges)
    h0, g0 = bounds.move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start)
    for crowd, free_only in ((hc, h0), (gc, g0)):
        both = np.isfinite(crowd) & np.isfinite(free_only)
        assert both.sum() > 3000
        # the border's walls only remove nodes (swept area checked), never add any
        assert not np.any(np.isfinite(crowd) & ~np.isfinite(free_only))
        np.testing.assert_array_equal(crowd[both], free_only[both])


def test_crowd_search_runs_in_chunks_with_a_beat_after_each(db, swept, monkeypatch):
    """The crowd-aware searches pause every ``CHUNK_POPS`` heap pops to call ``beat``
    (progress while planning): with 2 pops a chunk, the same distances as in one go,
    and a beat after every chunk."""
    from hawheel_core.rrt import boundkernel

    w = room_world((6.0, 4.0), [rect(2.9, 0.0, 3.1, 2.4)],
                   crowds=[(rect(1.5, 1.5, 5.0, 4.0), 0.6), (rect(3.2, 0.2, 4.0, 1.6), 0.2)],
                   start=(1.0, 1.0, 0.0), goal=(5.0, 3.0))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    monkeypatch.setattr(boundkernel, "CHUNK_POPS", 1 << 40)
    whole = bounds.move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start, pb.edges)
    seen: list[str] = []
    loop = boundkernel._crowd_loop
    monkeypatch.setattr(boundkernel, "_crowd_loop",
                        lambda *a: (seen.append("chunk"), loop(*a))[1])
    monkeypatch.setattr(boundkernel, "CHUNK_POPS", 2)
    chunked = bounds.move_bounds(pb.lat, pb.table, pb.free, pb.goal, pb.start, pb.edges,
                                 beat=lambda: seen.append("beat"))
    for a, b in zip(whole, chunked, strict=True):
        np.testing.assert_array_equal(a, b)
    # a pop per settled node at least: the cost-to-go search alone takes that many chunks
    assert seen.count("chunk") >= int(np.isfinite(whole[0]).sum()) // 2 > 10
    assert all(seen[i + 1] == "beat" for i, s in enumerate(seen) if s == "chunk")
