"""The exact optimum over the lattice: A* over the same states, edges and costs as RRT* MP.

States are the free lattice states, edges the database primitives placed at each
state's position (``edges.EdgeModel``, cost ``cost_k + w_p crowd``). The heuristic is
the larger of ``bounds.goal_bound`` (the distance to the goal rectangle over the most
ground a primitive covers per unit of cost, never more than ``v_max``: every cost
integrand is >= 1) and ``bounds.wall_bound`` (the cheapest chain of heading-free moves
to the goal through positions with a free state, each move weighing no more than any
of its primitives' edge costs there: it goes around walls and counts the crowd along
the swept area), both admissible and consistent, so A* returns the true optimum
(``heuristic=False`` gives Dijkstra; ``heuristic="distance"`` the straight-line bound
alone). States whose position has no move chain to the goal (``wall_bound`` = inf)
cannot reach it and are never opened. On 6.2a (wheelchair database) the crowd-aware
heuristic leaves 115 expansions and 1,402 edge evaluations (11,054 and 413,899 with the
end-node-only bound of before).

Lazy, deferred edges: the primitive cost alone is a lower bound of an edge's cost
(crowd >= 0), so an edge s -> t has ``f_lb = g(s) + cost_k + h(t) <= f`` of t through
it. It can only matter once the search reaches that f: edges with ``f_lb`` above the
current ``f(s) + BUCKET`` are not evaluated at expansion but kept (source state, slot
in its out list and bucket ``floor(f_lb / BUCKET)``: 4 bytes an edge, the source once
per piece; 6 bytes once re-filed, the bucket once per piece), one piece per expansion
filed under its least bucket; before the open list pops a state with value F,
every bucket starting at or below F is taken: its edges up to ``F + BUCKET`` are
rebuilt, evaluated in one vectorised batch and relaxed, the others filed under their
own buckets (one sort per bucket taken, none per expansion). Edges beyond
``f(s) + HORIZON`` are not stored at all: a marker under the bucket just past the horizon
makes the search re-expand s (g(s) is final) for them when it gets there, so memory stays
bounded (the edges of one expansion within the horizon).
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

from hawheel_core.rrt.bounds import cost_rate, goal_bound, wall_bound
from hawheel_core.rrt.problem import Problem, SearchResult

#: States per block of the open list's two-level argmin.
BLOCK = 512
#: Width [cost units] of the f buckets of deferred edges.
BUCKET = 0.25
KEY_CAP = np.iinfo(np.int16).max
#: Deferred edges are rebuilt and relaxed in chunks of this many.
RELAX_CHUNK = 1 << 16
#: Edges beyond f + HORIZON [cost units] are not stored: a marker brings the search back
#: to the state when it gets there (bounded memory; on 6.2a no state needs it twice).
HORIZON = 4.0


def goal_distance_heuristic(pb: Problem, v_max: float, *, walls: bool = True,
                            crowd: bool = True) -> np.ndarray:
    """(n_states,) lower bound [cost units] of the cost to go from each lattice state:
    the straight-line bound, and with ``walls`` the larger of it and ``wall_bound``
    (which depends on the state's speed; with ``crowd`` its moves weigh the edge model's
    crowd- and collision-aware ``w(p, m)``, else the least primitive cost)."""
    lat = pb.lat
    rate = cost_rate(lat, pb.table, v_max)
    h = goal_bound(lat, pb.goal_region.center, pb.goal_region.size, rate)
    hs = np.broadcast_to(h[:, None, None], (lat.n_pos, lat.n_heading, lat.n_speed))
    if walls:
        hw = wall_bound(lat, pb.table, pb.free, pb.goal, pb.edges if crowd else None)
        hs = np.maximum(hs, hw[:, None, :])
    return np.ascontiguousarray(hs).ravel()


def exact_search(pb: Problem, *, v_max: float, heuristic: bool | str = True,
                 time_limit: float | None = None) -> SearchResult:
    """A* (or Dijkstra) from ``pb.start`` to the nearest goal state in cost;
    ``heuristic``: True (wall-aware), "distance" (straight line only) or False."""
    t0 = time.perf_counter()
    ev0 = pb.edges.n_evaluated
    if heuristic:
        hst = goal_distance_heuristic(pb, v_max, walls=heuristic != "distance")
        # states that cannot reach the goal (h = inf) are treated as blocked
        free = pb.free & np.isfinite(hst)
    else:
        hst = np.zeros(pb.lat.n_states)
        free = pb.free
    a = _AStar(pb, hst, free)
    expanded = 0
    found = -1
    while True:
        b = int(a.bmin.argmin())
        f_top = float(a.bmin[b])
        if a.marker_due(f_top):
            a.revisit_markers(f_top)
            continue
        if a.dheap and a.dheap[0] * BUCKET <= f_top:
            a.relax_deferred(f_top)
            continue
        if f_top == np.inf:
            break
        s = a.pop(b)
        expanded += 1
        if pb.goal[s]:
            found = s
            break
        if time_limit is not None and expanded % 512 == 0 \
                and time.perf_counter() - t0 > time_limit:
            break
        a.expand(s, f_top, -1)
    return a.result(found, expanded, time.perf_counter() - t0, pb.edges.n_evaluated - ev0)


class _AStar:
    """The state of one ``exact_search``: g, parents, the open list (dense f values with
    per-block minima), the deferred edges by bucket and the horizon markers (module
    docstring); its steps are the methods."""

    def __init__(self, pb: Problem, hst: np.ndarray, free: np.ndarray) -> None:
        lat = pb.lat
        self.HS, self.n = lat.hs, pb.edges.n
        self.out_sdelta, self.out_prim = pb.index.out_sdelta, pb.index.out_prim
        self.extra, self.prim_cost = pb.edges.extra, pb.edges.prim_cost
        self.hst, self.free = hst, free
        self.g = np.full(lat.n_states, np.inf)
        self.closed = np.zeros(lat.n_states, dtype=bool)
        self.par = np.full(lat.n_states, -1, dtype=np.int64)
        self.pprim = np.full(lat.n_states, -1, dtype=np.int64)
        self.g[pb.start] = 0.0
        n_blocks = -(-lat.n_states // BLOCK)
        self.fopen = np.full(n_blocks * BLOCK, np.inf)
        self.fblock = self.fopen.reshape(n_blocks, BLOCK)
        self.bmin = np.full(n_blocks, np.inf)
        self.fopen[pb.start] = float(hst[pb.start])
        self.bmin[pb.start // BLOCK] = self.fopen[pb.start]
        # deferred edges by bucket floor(f_lb / BUCKET): lists of (source states, flat
        # index into the concatenated out lists), rebuilt into edges when the bucket is
        # reached
        out_len = np.array([a.size for a in self.out_prim], dtype=np.int64)
        self.out_ptr = np.concatenate([[0], np.cumsum(out_len)])
        self.flat_sdelta = np.concatenate(self.out_sdelta) if out_len.sum() \
            else np.zeros(0, np.int64)
        self.flat_prim = np.concatenate(self.out_prim) if out_len.sum() \
            else np.zeros(0, np.int64)
        self.state_type = np.int32 if lat.n_states < (1 << 31) else np.int64
        self.slot_type = np.int16 if out_len.max(initial=0) <= np.iinfo(np.int16).max \
            else np.int32
        self.deferred: dict[int, list[tuple[np.ndarray, ...]]] = {}
        self.dheap: list[int] = []
        self.markers: dict[int, list[tuple[int, int]]] = {}
        self.mheap: list[int] = []

    def add(self, q: int, part: tuple[np.ndarray, ...]) -> None:
        """File a piece of deferred edges under bucket q."""
        if q in self.deferred:
            self.deferred[q].append(part)
        else:
            self.deferred[q] = [part]
            heapq.heappush(self.dheap, q)

    def relax(self, src: np.ndarray, tgt: np.ndarray, ks: np.ndarray, lb: np.ndarray,
              cidx: np.ndarray) -> None:
        """Evaluate the edges src -k-> tgt that can improve g(tgt) (lower bound ``lb``)
        and open their targets with the cheapest of each."""
        g, closed = self.g, self.closed
        keep = (~closed[tgt] & (lb < g[tgt])).nonzero()[0]
        if keep.size == 0:
            return
        src, tgt, ks, lb, cidx = src[keep], tgt[keep], ks[keep], lb[keep], cidx[keep]
        nc = lb + self.extra(cidx)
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
        self.par[tb] = sb
        self.pprim[tb] = kb
        fb = cb + self.hst[tb]
        self.fopen[tb] = fb
        np.minimum.at(self.bmin, tb // BLOCK, fb)

    @staticmethod
    def bucket_of(f: float) -> int:
        return KEY_CAP + 1 if f >= (KEY_CAP + 1) * BUCKET else int(math.floor(f / BUCKET))

    def expand(self, s: int, f_top: float, lo_key: int) -> None:
        """Relax s's out-edges with bucket <= F's + 1, defer those up to F + HORIZON and
        leave a marker to come back for the rest; ``lo_key`` >= 0 (coming back): only the
        edges beyond that bucket, the others were handled before."""
        HS, n, g = self.HS, self.n, self.g
        gi = s % HS
        tgt = s + self.out_sdelta[gi]
        ok = (self.free[tgt] & ~self.closed[tgt]).nonzero()[0]
        if ok.size == 0:
            return
        tgt = tgt[ok]
        ks = self.out_prim[gi][ok]
        # primitive cost alone is a lower bound: skip edges that cannot improve
        lb = g[s] + self.prim_cost[ks]
        imp = (lb < g[tgt]).nonzero()[0]
        if imp.size == 0:
            return
        slot = ok[imp]
        tgt, ks, lb = tgt[imp], ks[imp], lb[imp]
        # int16 buckets (capped: a capped edge is only evaluated early, which is safe) so
        # that numpy's stable sort is a radix sort
        key = np.minimum(np.floor((lb + self.hst[tgt]) / BUCKET), KEY_CAP).astype(np.int16)
        if lo_key >= 0:
            sel = (key > lo_key).nonzero()[0]
            slot, tgt, ks, lb, key = slot[sel], tgt[sel], ks[sel], lb[sel], key[sel]
        now_key = self.bucket_of(f_top) + 1
        now = key <= now_key
        if now.all():
            self.relax(np.full(tgt.size, s, dtype=np.int64), tgt, ks, lb, (s // HS) * n + ks)
            return
        nw = now.nonzero()[0]
        if nw.size:
            self.relax(np.full(nw.size, s, dtype=np.int64), tgt[nw], ks[nw], lb[nw],
                       (s // HS) * n + ks[nw])
        h_key = self.bucket_of(f_top + HORIZON)
        mid = (~now & (key <= h_key)).nonzero()[0]
        if mid.size:
            # one piece per expansion, filed under its least bucket; split when reached
            km = key[mid]
            self.add(int(km.min()), (s, slot[mid].astype(self.slot_type), km))  # one source
        if (key > h_key).any():
            q = h_key + 1
            if q in self.markers:
                self.markers[q].append((s, h_key))
            else:
                self.markers[q] = [(s, h_key)]
                heapq.heappush(self.mheap, q)

    def marker_due(self, f_top: float) -> bool:
        """Is a horizon marker due before the open list's next pop (and the deferred)?"""
        m, d = self.mheap, self.dheap
        return bool(m) and m[0] * BUCKET <= f_top and (not d or m[0] <= d[0])

    def revisit_markers(self, f_top: float) -> None:
        """Re-expand the states of the next marker for their edges beyond the horizon."""
        for s_m, k_m in self.markers.pop(heapq.heappop(self.mheap)):
            self.expand(s_m, f_top, k_m)

    def relax_deferred(self, f_top: float) -> None:
        """Take the next bucket of deferred edges: relax those up to F + BUCKET, file the
        others under their own buckets."""
        HS, n = self.HS, self.n
        parts = self.deferred.pop(heapq.heappop(self.dheap))
        # a piece's source or bucket may be one number (see ``expand`` and below)
        src = np.concatenate([p[0] if isinstance(p[0], np.ndarray)
                              else np.full(p[1].size, p[0], dtype=self.state_type)
                              for p in parts])
        slot = np.concatenate([p[1] for p in parts])
        key = np.concatenate([p[2] if isinstance(p[2], np.ndarray)
                              else np.full(p[1].size, p[2], dtype=np.int16)
                              for p in parts])
        del parts   # the concatenations hold the edges now (bounded memory)
        now = key <= self.bucket_of(f_top) + 1
        if not now.all():
            # the others go under their own buckets (at most ~HORIZON / BUCKET of
            # them), ascending, each in the edges' order: what a stable sort by
            # bucket gives, without its int64 permutation
            for q in np.unique(key[~now]).tolist():
                sel = (key == q).nonzero()[0]
                self.add(int(q), (src[sel], slot[sel], int(q)))   # one bucket
            keep = now.nonzero()[0]
            src, slot = src[keep], slot[keep]
        for i in range(0, src.size, RELAX_CHUNK):   # bounded temporaries
            sc = src[i:i + RELAX_CHUNK].astype(np.int64)
            fi = self.out_ptr[sc % HS] + slot[i:i + RELAX_CHUNK]
            ks = self.flat_prim[fi]
            self.relax(sc, sc + self.flat_sdelta[fi], ks, self.g[sc] + self.prim_cost[ks],
                       (sc // HS) * n + ks)

    def pop(self, b: int) -> int:
        """Close the open state of least f (in block b, that of the least block minimum)."""
        row = self.fblock[b]
        j = int(row.argmin())
        s = b * BLOCK + j
        row[j] = np.inf
        self.bmin[b] = row.min()
        self.closed[s] = True
        return s

    def result(self, found: int, expanded: int, seconds: float,
               evaluated: int) -> SearchResult:
        """The chain of states and primitives to ``found`` (-1: none)."""
        empty = np.zeros((0, 2), dtype=np.int64)
        if found < 0:
            return SearchResult(False, np.zeros(0, np.int64), np.zeros(0, np.int64),
                                math.inf, np.zeros((0, 3)), expanded, expanded, seconds,
                                empty, evaluated=evaluated)
        chain = [found]
        prims = []
        while self.par[chain[-1]] != -1:
            prims.append(int(self.pprim[chain[-1]]))
            chain.append(int(self.par[chain[-1]]))
        cost = float(self.g[found])
        return SearchResult(True, np.array(chain[::-1], dtype=np.int64),
                            np.array(prims[::-1], dtype=np.int64), cost,
                            np.array([[expanded, seconds, cost]]), expanded, expanded,
                            seconds, empty, evaluated=evaluated)
