"""The exact optimum over the lattice: A* over the same states, edges and costs as RRT* MP.

States are the free lattice states, edges the database primitives placed at each
state's position (``edges.EdgeModel``, cost ``cost_k + w_p crowd``). Every edge
costs at least its duration (the cost integrand is ``1 + r_a a^2 + r_w w^2 >= 1``)
and the crowd term is non-negative, so ``h(s) = dist(s, goal rectangle) / v_max``
(Euclidean, ``v_max`` the database's speed bound) never overestimates the cost to
go: A* with it returns the true optimum (``heuristic=False`` gives Dijkstra).

The open list is a dense array of f values over the states (inf = not open) with
per-block minima (blocks of ``BLOCK`` states): an expansion relaxes all outgoing
primitives of the popped state at once with numpy and writes the improved f values
in one scatter (decrease-key for free), and a pop is an argmin over the block
minima then over one block, so there is no per-edge Python work.
"""

from __future__ import annotations

import math
import time

import numpy as np

from hawheel_core.rrt.problem import Problem, SearchResult

#: States per block of the open list's two-level argmin.
BLOCK = 512


def goal_distance_heuristic(pb: Problem, v_max: float) -> np.ndarray:
    """(n_pos,) lower bound [cost units] of the cost to go from each lattice position."""
    xy = pb.lat.pos_xy(np.arange(pb.lat.n_pos))
    cx, cy = pb.goal_region.center
    w, h = pb.goal_region.size
    dx = np.maximum(np.abs(xy[:, 0] - cx) - w / 2, 0.0)
    dy = np.maximum(np.abs(xy[:, 1] - cy) - h / 2, 0.0)
    return np.hypot(dx, dy) / v_max


def exact_search(pb: Problem, *, v_max: float, heuristic: bool = True,
                 time_limit: float | None = None) -> SearchResult:
    """A* (or Dijkstra) from ``pb.start`` to the nearest goal state in cost."""
    t0 = time.perf_counter()
    lat = pb.lat
    HS = lat.hs
    n = pb.edges.n
    out_sdelta, out_prim = pb.index.out_sdelta, pb.index.out_prim
    free = pb.free
    goal = pb.goal
    edge_cost = pb.edges.cost
    prim_cost = pb.edges.prim_cost
    hpos = goal_distance_heuristic(pb, v_max) if heuristic else np.zeros(lat.n_pos)
    # A tiny relative deflation keeps h admissible under float32 edge-cost rounding.
    hpos = hpos * (1.0 - 1e-6)
    g = np.full(lat.n_states, np.inf)
    closed = np.zeros(lat.n_states, dtype=bool)
    par = np.full(lat.n_states, -1, dtype=np.int64)
    pprim = np.full(lat.n_states, -1, dtype=np.int64)
    g[pb.start] = 0.0
    n_states = lat.n_states
    n_blocks = -(-n_states // BLOCK)
    fopen = np.full(n_blocks * BLOCK, np.inf)
    fblock = fopen.reshape(n_blocks, BLOCK)
    bmin = np.full(n_blocks, np.inf)
    fopen[pb.start] = float(hpos[pb.start // HS])
    bmin[pb.start // BLOCK] = fopen[pb.start]
    expanded = 0
    found = -1
    while True:
        b = int(bmin.argmin())
        if bmin[b] == np.inf:
            break
        row = fblock[b]
        j = int(row.argmin())
        s = b * BLOCK + j
        row[j] = np.inf
        bmin[b] = row.min()
        closed[s] = True
        expanded += 1
        if goal[s]:
            found = s
            break
        if time_limit is not None and expanded % 512 == 0 \
                and time.perf_counter() - t0 > time_limit:
            break
        gi = s % HS
        tgt = s + out_sdelta[gi]
        ok = (free[tgt] & ~closed[tgt]).nonzero()[0]
        if ok.size == 0:
            continue
        tgt = tgt[ok]
        ks = out_prim[gi][ok]
        gs = g[s]
        # primitive cost alone is a lower bound: skip edges that cannot improve
        lb = (gs + prim_cost[ks] < g[tgt]).nonzero()[0]
        if lb.size == 0:
            continue
        tgt = tgt[lb]
        ks = ks[lb]
        nc = gs + edge_cost((s // HS) * n + ks)
        better = (nc < g[tgt]).nonzero()[0]
        if better.size == 0:
            continue
        tb = tgt[better]
        cb = nc[better]
        kb = ks[better]
        if tb.size > 1:
            # several primitives may reach the same state: keep the cheapest of each
            o = np.lexsort((cb, tb))
            tb, cb, kb = tb[o], cb[o], kb[o]
            first = np.ones(tb.size, dtype=bool)
            first[1:] = tb[1:] != tb[:-1]
            tb, cb, kb = tb[first], cb[first], kb[first]
        g[tb] = cb
        par[tb] = s
        pprim[tb] = kb
        fb = cb + hpos[tb // HS]
        fopen[tb] = fb
        np.minimum.at(bmin, tb // BLOCK, fb)
    seconds = time.perf_counter() - t0
    empty = np.zeros((0, 2), dtype=np.int64)
    if found < 0:
        return SearchResult(False, np.zeros(0, np.int64), np.zeros(0, np.int64), math.inf,
                            np.zeros((0, 3)), expanded, expanded, seconds, empty)
    chain = [found]
    prims = []
    while par[chain[-1]] != -1:
        prims.append(int(pprim[chain[-1]]))
        chain.append(int(par[chain[-1]]))
    cost = float(g[found])
    return SearchResult(True, np.array(chain[::-1], dtype=np.int64),
                        np.array(prims[::-1], dtype=np.int64), cost,
                        np.array([[expanded, seconds, cost]]), expanded, expanded, seconds,
                        empty)
