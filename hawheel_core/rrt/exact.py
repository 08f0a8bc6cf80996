"""The exact optimum over the lattice: A* over the same states, edges and costs as RRT* MP.

States are the free lattice states, edges the database primitives placed at each
state's position (``edges.EdgeModel``, cost ``cost_k + w_p crowd``). The heuristic is
``bounds.goal_bound``: the distance to the goal rectangle over the most ground a
primitive covers per unit of cost (never more than ``v_max``: every cost integrand is
>= 1), admissible and consistent, so A* returns the true optimum (``heuristic=False``
gives Dijkstra).

Lazy, deferred edges: the primitive cost alone is a lower bound of an edge's cost
(crowd >= 0), so an edge s -> t has ``f_lb = g(s) + cost_k + h(t) <= f`` of t through
it. It can only matter once the search reaches that f: edges with ``f_lb`` above the
current ``f(s) + BUCKET`` are not evaluated at expansion but kept (source state, slot
in its out list and bucket ``floor(f_lb / BUCKET)``, 24 bytes an edge), one piece per
expansion filed under its least bucket; before the open list pops a state with value F,
every bucket starting at or below F is taken: its edges up to ``F + BUCKET`` are
rebuilt, evaluated in one vectorised batch and relaxed, the others filed under their
own buckets (one sort per bucket taken, none per expansion).
Edges whose ``f_lb`` exceeds the optimum are thus never evaluated, and the result is
the same as eager A*'s (a popped state's g is final: no unevaluated edge could lower
it, as every such edge has ``f_lb`` > F).

The open list is a dense array of f values over the states (inf = not open) with
per-block minima (blocks of ``BLOCK`` states): relaxations write the improved f values
in one scatter (decrease-key for free), and a pop is an argmin over the block minima
then over one block, so there is no per-edge Python work.
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np

from hawheel_core.rrt.bounds import cost_rate, goal_bound
from hawheel_core.rrt.problem import Problem, SearchResult

#: States per block of the open list's two-level argmin.
BLOCK = 512
#: Width [cost units] of the f buckets of deferred edges.
BUCKET = 0.25
KEY_CAP = np.iinfo(np.int16).max


def goal_distance_heuristic(pb: Problem, v_max: float) -> np.ndarray:
    """(n_pos,) lower bound [cost units] of the cost to go from each lattice position."""
    rate = cost_rate(pb.lat, pb.table, v_max)
    return goal_bound(pb.lat, pb.goal_region.center, pb.goal_region.size, rate)


def exact_search(pb: Problem, *, v_max: float, heuristic: bool = True,
                 time_limit: float | None = None) -> SearchResult:
    """A* (or Dijkstra) from ``pb.start`` to the nearest goal state in cost."""
    t0 = time.perf_counter()
    ev0 = pb.edges.n_evaluated
    lat = pb.lat
    HS = lat.hs
    n = pb.edges.n
    out_sdelta, out_prim = pb.index.out_sdelta, pb.index.out_prim
    free = pb.free
    goal = pb.goal
    extra = pb.edges.extra
    prim_cost = pb.edges.prim_cost
    hpos = goal_distance_heuristic(pb, v_max) if heuristic else np.zeros(lat.n_pos)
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
    # deferred edges by bucket floor(f_lb / BUCKET): lists of (source states, flat index
    # into the concatenated out lists), rebuilt into edges when the bucket is reached
    out_len = np.array([a.size for a in out_prim], dtype=np.int64)
    out_ptr = np.concatenate([[0], np.cumsum(out_len)])
    flat_sdelta = np.concatenate(out_sdelta) if out_len.sum() else np.zeros(0, np.int64)
    flat_prim = np.concatenate(out_prim) if out_len.sum() else np.zeros(0, np.int64)
    deferred: dict[int, list[tuple[np.ndarray, ...]]] = {}
    dheap: list[int] = []

    def add(q: int, part: tuple[np.ndarray, ...]) -> None:
        if q in deferred:
            deferred[q].append(part)
        else:
            deferred[q] = [part]
            heapq.heappush(dheap, q)

    def relax(src: np.ndarray, tgt: np.ndarray, ks: np.ndarray, lb: np.ndarray,
              cidx: np.ndarray) -> None:
        keep = (~closed[tgt] & (lb < g[tgt])).nonzero()[0]
        if keep.size == 0:
            return
        src, tgt, ks, lb, cidx = src[keep], tgt[keep], ks[keep], lb[keep], cidx[keep]
        nc = lb + extra(cidx)
        better = (nc < g[tgt]).nonzero()[0]
        if better.size == 0:
            return
        tb, cb, kb, sb = tgt[better], nc[better], ks[better], src[better]
        if tb.size > 1:
            # several primitives may reach the same state: keep the cheapest of each
            o = np.lexsort((cb, tb))
            tb, cb, kb, sb = tb[o], cb[o], kb[o], sb[o]
            first = np.ones(tb.size, dtype=bool)
            first[1:] = tb[1:] != tb[:-1]
            tb, cb, kb, sb = tb[first], cb[first], kb[first], sb[first]
        g[tb] = cb
        par[tb] = sb
        pprim[tb] = kb
        fb = cb + hpos[tb // HS]
        fopen[tb] = fb
        np.minimum.at(bmin, tb // BLOCK, fb)

    expanded = 0
    found = -1
    while True:
        b = int(bmin.argmin())
        f_top = float(bmin[b])
        if dheap and dheap[0] * BUCKET <= f_top:
            parts = deferred.pop(heapq.heappop(dheap))
            src = np.concatenate([p[0] for p in parts])
            fi = np.concatenate([p[1] for p in parts])
            key = np.concatenate([p[2] for p in parts])
            now = key.astype(np.float64) * BUCKET <= f_top + BUCKET
            if not now.all():
                rest = (~now).nonzero()[0]
                kr = key[rest]
                o = rest[np.argsort(kr, kind="stable")]
                ko = key[o]
                cut = [0, *(np.flatnonzero(np.diff(ko)) + 1).tolist(), o.size]
                for q0, q1 in zip(cut[:-1], cut[1:], strict=True):
                    sel = o[q0:q1]
                    add(int(ko[q0]), (src[sel], fi[sel], ko[q0:q1]))
                keep = now.nonzero()[0]
                src, fi = src[keep], fi[keep]
            tgt = src + flat_sdelta[fi]
            ks = flat_prim[fi]
            relax(src, tgt, ks, g[src] + prim_cost[ks], (src // HS) * n + ks)
            continue
        if f_top == np.inf:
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
        lb = gs + prim_cost[ks]
        imp = (lb < g[tgt]).nonzero()[0]
        if imp.size == 0:
            continue
        tgt, ks, lb = tgt[imp], ks[imp], lb[imp]
        cidx = (s // HS) * n + ks
        src = np.full(tgt.size, s, dtype=np.int64)
        # int16 buckets (capped: a capped edge is only evaluated early, which is safe) so
        # that numpy's stable sort is a radix sort
        key = np.minimum(np.floor((lb + hpos[tgt // HS]) / BUCKET), KEY_CAP).astype(np.int16)
        now = key.astype(np.float64) * BUCKET <= f_top + BUCKET
        if now.all():
            relax(src, tgt, ks, lb, cidx)
            continue
        nw = now.nonzero()[0]
        if nw.size:
            relax(src[nw], tgt[nw], ks[nw], lb[nw], cidx[nw])
        later = (~now).nonzero()[0]
        kl = key[later]
        # one piece per expansion, filed under its least bucket; split when reached
        add(int(kl.min()), (src[:later.size], ok[imp[later]] + out_ptr[gi], kl))
    seconds = time.perf_counter() - t0
    empty = np.zeros((0, 2), dtype=np.int64)
    if found < 0:
        return SearchResult(False, np.zeros(0, np.int64), np.zeros(0, np.int64), math.inf,
                            np.zeros((0, 3)), expanded, expanded, seconds, empty,
                            evaluated=pb.edges.n_evaluated - ev0)
    chain = [found]
    prims = []
    while par[chain[-1]] != -1:
        prims.append(int(pprim[chain[-1]]))
        chain.append(int(par[chain[-1]]))
    cost = float(g[found])
    return SearchResult(True, np.array(chain[::-1], dtype=np.int64),
                        np.array(prims[::-1], dtype=np.int64), cost,
                        np.array([[expanded, seconds, cost]]), expanded, expanded, seconds,
                        empty, evaluated=pb.edges.n_evaluated - ev0)
