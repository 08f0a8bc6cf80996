"""Compiled (numba) Dijkstra searches over the heading-free move relaxation of ``bounds``.

Nodes are (lattice position, speed); a move class (start speed, offset, end speed)
holds the table primitives making that move, grouped by start heading and sorted by
cost. Dijkstra with a binary heap, the moves generated per settled node (no stored
graph), forward or over the reversed moves. ``fixed_dijkstra`` weighs a move by its
class's least primitive cost; ``crowd_dijkstra`` by ``w(p, m)``, a lower bound of
``cost_k + w_p crowd_k(p)`` over the class's members at p, worked out on demand (a
clear bounding box: the least cost; else tile floors of the crowd probability and
branch and bound over heading groups, the cheapest members evaluated exactly) and
rounded down so that the float32 edge caches never cost less than the bound. Every
true edge maps to a move of no greater weight, so the distances are admissible and
consistent bounds.

Details: ``docs/internals.md`` (Compiled bound searches).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hawheel_core.jit import njit
from hawheel_core.rrt.edgekernel import _one


class Moves(NamedTuple):
    """The move classes and their members (lifetime: the table and lattice;
    ``bounds.move_classes``)."""

    S: int
    """Speeds per position (node = p S + v)."""
    n_pos: int
    cls_vs: np.ndarray
    """(M,) start speed of each class."""
    cls_ve: np.ndarray
    """(M,) end speed of each class."""
    cls_dpos: np.ndarray
    """(M,) position offset of each class."""
    cls_cmin: np.ndarray
    """(M,) least member cost of each class."""
    cls_gptr: np.ndarray
    """(M + 1,) first heading group of each class."""
    g_ptr: np.ndarray
    """First member of each group (members cost-sorted)."""
    mem_prim: np.ndarray
    mem_cost: np.ndarray
    ubox: np.ndarray
    """(M, 4) SAT offsets of each class's union bounding box."""


class Tiles(NamedTuple):
    """The map's tile layers and floors (lifetime: the map; ``bounds.tile_layers``)."""

    tpos: np.ndarray
    tw: int
    q: np.ndarray
    """Least probability per tile."""
    tocc: np.ndarray
    """Occupied tiles."""
    g_off: np.ndarray
    g_dw: np.ndarray
    """Tile offsets and dwell floors of each group."""
    t_ab: np.ndarray
    t_dw: np.ndarray
    """Tiles and dwell of each representative."""


class Query(NamedTuple):
    """One crowd-aware search (lifetime: one call of ``crowd_dijkstra``)."""

    sources: np.ndarray
    reverse: bool
    kept: np.ndarray
    by_ptr: np.ndarray
    by_cls: np.ndarray
    """The classes leaving (or, reversed, entering) each speed, CSR."""
    other: np.ndarray
    """The other direction's distances (horizon)."""
    track: int
    kappa: float
    n_exact: int
    n_visit: int
    wval: np.ndarray
    """(n_pos M,) float32 known weights (shared by the searches of a map)."""
    w_p: float


@njit(cache=True, inline="always")
def _push_fixed(hk, hv, size, key, val):
    """Push (key, val) onto the heap of ``size`` entries, which has room for it; the new
    size (allocates nothing: ``_crowd_loop`` uses it without reference counting)."""
    i = size
    while i > 0:
        par = (i - 1) >> 1
        if hk[par] <= key:
            break
        hk[i] = hk[par]
        hv[i] = hv[par]
        i = par
    hk[i] = key
    hv[i] = val
    return size + 1


@njit(cache=True, inline="always")
def _push(hk, hv, size, key, val):
    """``_push_fixed``, doubling the heap first when it is full: (keys, values, size)."""
    if size == hk.shape[0]:
        hk2 = np.empty(2 * size, np.float64)
        hk2[:size] = hk
        hk = hk2
        hv2 = np.empty(2 * size, np.int64)
        hv2[:size] = hv
        hv = hv2
    return hk, hv, _push_fixed(hk, hv, size, key, val)


@njit(cache=True, inline="always")
def _pop(hk, hv, size):
    size -= 1
    if size > 0:
        kk = hk[size]
        vv = hv[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and hk[c + 1] < hk[c]:
                c += 1
            if hk[c] >= kk:
                break
            hk[i] = hk[c]
            hv[i] = hv[c]
            i = c
        hk[i] = kk
        hv[i] = vv
    return size


@njit(cache=True, inline="always")
def _sym_tile(a, b, s):
    """Tile offset (a, b) of a representative mapped by symmetry element s (mirror
    b -> -b - 1 for s >= 4, then s & 3 quarter turns (a, b) -> (-b - 1, a))."""
    if s >= 4:
        b = -b - 1
    r = s & 3
    if r == 1:
        return -b - 1, a
    if r == 2:
        return -a - 1, -b - 1
    if r == 3:
        return b, -a - 1
    return a, b


@njit(cache=True, inline="always")
def _seed(sources, n):
    """(dist, done, heap keys, heap values, heap size) of a Dijkstra over n nodes with
    ``sources`` at distance 0."""
    dist = np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    hk = np.empty(1024, np.float64)
    hv = np.empty(1024, np.int64)
    size = 0
    for s in sources:
        dist[s] = 0.0
        hk, hv, size = _push(hk, hv, size, 0.0, s)
    return dist, done, hk, hv, size


@njit(cache=True, inline="always")
def _settle(hk, hv, size, dist, done):
    """Pop the heap's least (distance, node): (d, node, new size), node -1 when it was
    settled already or its entry is stale; else the node is marked settled."""
    d = hk[0]
    u = hv[0]
    size = _pop(hk, hv, size)
    if done[u] or d > dist[u]:
        return d, -1, size
    done[u] = True
    return d, u, size


@njit(cache=True, inline="always")
def _target(pu, m, reverse, S, cls_vs, cls_ve, cls_dpos):
    """(position, node) that class m's move reaches from position pu (``reverse``: the
    move's start, whose speed is the class's start speed)."""
    if reverse:
        pt = pu - cls_dpos[m]
        return pt, pt * S + cls_vs[m]
    pt = pu + cls_dpos[m]
    return pt, pt * S + cls_ve[m]


@njit(cache=True)
def fixed_dijkstra(sources, reverse, kept, S, n_pos, cls_vs, cls_ve, cls_dpos, by_ptr,
                   by_cls, cls_w):
    """(n_pos S,) distance from (``reverse``: to) the source nodes, move of class m
    weighing ``cls_w[m]``; ``by_cls[by_ptr[v]:by_ptr[v + 1]]`` are the classes leaving
    (reverse: entering) speed v."""
    dist, done, hk, hv, size = _seed(sources, n_pos * S)
    while size > 0:
        d, u, size = _settle(hk, hv, size, dist, done)
        if u < 0:
            continue
        pu = u // S
        v = u - pu * S
        for i in range(by_ptr[v], by_ptr[v + 1]):
            m = by_cls[i]
            pt, t = _target(pu, m, reverse, S, cls_vs, cls_ve, cls_dpos)
            if pt < 0 or pt >= n_pos or not kept[t] or done[t]:
                continue
            nd = d + cls_w[m]
            if nd < dist[t]:
                dist[t] = nd
                hk, hv, size = _push(hk, hv, size, nd, t)
    return dist


@njit(cache=True, inline="always")
def _member_floor(tp, lim, cost, w_p, ab, dw, s, tw, q, tocc):
    """Tile floor of one member (representative tiles ab/dw, symmetry s) at tile
    position tp: ``(floor, False)``, or ``(0, True)`` on a collision found by a full tile
    or once ``cost + w_p floor`` reaches ``lim``."""
    fl = 0.0
    for t in range(dw.shape[0]):
        d = np.float64(dw[t])
        if d == 0.0:
            break
        a, b = _sym_tile(np.int64(ab[t, 0]), np.int64(ab[t, 1]), s)
        x = tp + b * tw + a
        if d < 0.0:
            if tocc[x]:
                return 0.0, True
            d = -d
        fl += d * q[x]
        if cost + w_p * (fl * (1.0 - 1e-5) - 1e-6) >= lim:
            return 0.0, True
    return fl, False


@njit(cache=True, _nrt=False)   # no reference counting (see _crowd_loop)
def _weight(p, m, thr, M, gkey, order, qy, mv, tl, ek):
    """(w(p, m) if below thr else a lower bound >= thr, edges evaluated exactly)."""
    n_exact, n_visit, wval, w_p = qy.n_exact, qy.n_visit, qy.wval, qy.w_p
    tpos, tw, q, tocc, g_off, g_dw, t_ab, t_dw = tl
    cls_cmin, cls_gptr, g_ptr = mv.cls_cmin, mv.cls_gptr, mv.g_ptr
    mem_prim, mem_cost, ubox = mv.mem_prim, mv.mem_cost, mv.ubox
    i = p * M + m
    known = np.float64(wval[i])
    if known > 0.0:     # (never below the least cost: undo the rounding there)
        return max(known, cls_cmin[m]), 0
    if known < 0.0 and -known >= thr:
        return -known, 0
    b = ek.pos_sat[p]
    sat, sc = ek.sat, ek.sat_crowd
    ob = sat[b + ubox[m, 3]] - sat[b + ubox[m, 1]] - sat[b + ubox[m, 2]] + sat[b + ubox[m, 0]]
    cb = sc[b + ubox[m, 3]] - sc[b + ubox[m, 1]] - sc[b + ubox[m, 2]] + sc[b + ubox[m, 0]]
    if ob == 0 and cb == 0:
        wval[i] = np.float32(cls_cmin[m] * (1.0 - 2e-7))
        return cls_cmin[m], 0
    tp = tpos[p]
    g0 = cls_gptr[m]
    ng = cls_gptr[m + 1] - g0
    for gi in range(ng):       # group floors, insertion-sorted by least cost + w_p F_g
        g = g0 + gi
        fl = 0.0
        for t in range(g_dw.shape[1]):
            d = np.float64(g_dw[g, t])
            if d == 0.0:
                break
            x = tp + g_off[g, t]
            if d < 0.0:
                if tocc[x]:
                    fl = math.inf
                    break
                d = -d
            fl += d * q[x]
        key = mem_cost[g_ptr[g]] + w_p * fl
        gkey[gi] = fl
        j = gi
        while j > 0 and gkey[ng + order[j - 1]] > key:
            order[j] = order[j - 1]
            j -= 1
        order[j] = gi
        gkey[ng + gi] = key
    best = math.inf
    ev = 0
    n_ex = 0
    nv = 0
    capped = False
    for oi in range(ng):
        gi = order[oi]
        g = g0 + gi
        if gkey[gi] == math.inf:
            break
        gf = w_p * max(gkey[gi] * (1.0 - 1e-5) - 1e-6, 0.0)
        lim = min(best, thr)
        if capped:   # members left unvisited: each costs >= its group's least + floor
            best = min(best, mem_cost[g_ptr[g]] + gf)
            continue
        for jj in range(g_ptr[g], g_ptr[g + 1]):
            c0 = mem_cost[jj]
            if c0 + gf >= lim:
                break
            if nv >= n_visit:
                best = min(best, c0 + gf)
                capped = True
                break
            nv += 1
            k = mem_prim[jj]
            r = ek.rep[k]
            fl, stop = _member_floor(tp, lim, c0, w_p, t_ab[r], t_dw[r], ek.sym[k], tw, q, tocc)
            if stop:
                continue
            lb = c0 + max(w_p * max(fl * (1.0 - 1e-5) - 1e-6, 0.0), gf)
            if n_ex < n_exact and ek.sat[b + ek.corners[k, 3]] - ek.sat[b + ek.corners[k, 1]] \
                    - ek.sat[b + ek.corners[k, 2]] + ek.sat[b + ek.corners[k, 0]] > 0:
                n_ex += 1
                ev += 1
                c = _one(p, k, ek)
                if c == math.inf:
                    continue
                lb = c0 + w_p * max(c - 1e-6 * (1.0 + c), 0.0)
            if lb < best:
                best = lb
                lim = min(best, thr)
    if best < thr:
        wval[i] = np.float32(best * (1.0 - 2e-7))
        return best, ev
    wval[i] = -np.float32(thr * (1.0 - 2e-7))
    return thr, ev


#: Heap pops per call of ``_crowd_loop`` (a chunk): ``crowd_dijkstra`` calls its
#: ``beat`` between chunks.
CHUNK_POPS = 1 << 10


def crowd_dijkstra(qy, horizon, mv, tl, ek, beat=None, chunk=None):
    """``fixed_dijkstra`` with the per-(position, class) weights ``w(p, m)`` (module
    docstring; ``qy`` Query, ``mv`` Moves, ``tl`` Tiles, ``ek`` the edge model's
    ``EdgeKern``), except that a move to t
    relaxed at distance d with ``d + cls_cmin[m] + other[t] >= horizon`` keeps
    ``cls_cmin[m]`` (``bounds``' horizon); once node ``track`` is settled at distance
    D, horizon = min(horizon, kappa D). Runs ``_crowd_loop`` ``chunk`` (default
    ``CHUNK_POPS``) heap pops at a time (the same search), calling ``beat()`` after each
    chunk when given. Returns
    (distances, edges evaluated exactly)."""
    chunk = CHUNK_POPS if chunk is None else int(chunk)
    dist, done, hk, hv, gkey, order, deg, st, hz = _crowd_start(qy, horizon, mv)
    while True:
        if hk.shape[0] < st[0] + deg:    # room for one settled node's moves
            n = int(st[0])
            hk2 = np.empty(2 * hk.shape[0] + deg, np.float64)
            hk2[:n] = hk[:n]
            hv2 = np.empty(2 * hk.shape[0] + deg, np.int64)
            hv2[:n] = hv[:n]
            hk, hv = hk2, hv2
        more = _crowd_loop(st, hz, hk, hv, deg, dist, done, gkey, order, qy, mv, tl, ek,
                           chunk)
        if beat is not None:
            beat()
        if not more:
            break
    return dist, int(st[1])


@njit(cache=True)
def _crowd_start(qy, horizon, mv):
    """``crowd_dijkstra``'s start: (dist, done, heap keys, heap values, scratch gkey and
    order, deg = the most moves of a node, st = (heap size, edges evaluated), hz =
    (horizon,))."""
    S, n_pos, cls_vs, cls_gptr, by_ptr = mv.S, mv.n_pos, mv.cls_vs, mv.cls_gptr, qy.by_ptr
    M = cls_vs.shape[0]
    dist, done, hk, hv, size = _seed(qy.sources, n_pos * S)
    ngmax = 1
    for m in range(M):
        ngmax = max(ngmax, cls_gptr[m + 1] - cls_gptr[m])
    gkey = np.empty(2 * ngmax)
    order = np.empty(ngmax, np.int64)
    deg = 1
    for v in range(S):
        deg = max(deg, by_ptr[v + 1] - by_ptr[v])
    st = np.zeros(2, np.int64)     # heap size, edges evaluated exactly
    st[0] = size
    # start tight (the sources and one node's moves), then double: few copies, and every
    # search (a small test map too) takes the growing path
    hk, hv = hk[:size + deg].copy(), hv[:size + deg].copy()
    hz = np.zeros(1)
    hz[0] = horizon
    return dist, done, hk, hv, gkey, order, deg, st, hz


@njit(cache=True, _nrt=False, nogil=True)
def _crowd_loop(st, hz, hk, hv, deg, dist, done, gkey, order, qy, mv, tl, ek, budget):
    """``crowd_dijkstra``'s search loop, compiled without reference counting (numba's
    ``_nrt=False``: it allocates nothing; the heap comes from the caller, with room for
    ``deg`` more entries checked before each settled node). Called with ~50 arrays, an
    NRT function would count a reference of every array at each call of ``_weight``
    (``docs/performance.md``). Returns False when the heap is empty (the search is over), True
    when it needs a larger heap or has popped ``budget`` entries (``st``: heap size and
    edges evaluated, ``hz``: the horizon, carried across calls). Holds no Python object,
    so it runs without the GIL (``nogil``): other threads run meanwhile."""
    reverse, kept, by_ptr, by_cls = qy.reverse, qy.kept, qy.by_ptr, qy.by_cls
    other, track, kappa = qy.other, qy.track, qy.kappa
    S, n_pos, cls_vs, cls_ve, cls_dpos = mv.S, mv.n_pos, mv.cls_vs, mv.cls_ve, mv.cls_dpos
    cls_cmin = mv.cls_cmin
    M = cls_vs.shape[0]
    size = st[0]
    horizon = hz[0]
    evals = st[1]
    while size > 0:
        if size + deg > hk.shape[0] or budget <= 0:
            st[0] = size
            st[1] = evals
            hz[0] = horizon
            return True
        budget -= 1
        d, u, size = _settle(hk, hv, size, dist, done)
        if u < 0:
            continue
        if u == track:
            horizon = min(horizon, kappa * d)
        pu = u // S
        v = u - pu * S
        for i in range(by_ptr[v], by_ptr[v + 1]):
            m = by_cls[i]
            pt, t = _target(pu, m, reverse, S, cls_vs, cls_ve, cls_dpos)
            ps = pt if reverse else pu
            if pt < 0 or pt >= n_pos or not kept[t] or done[t]:
                continue
            thr = dist[t] - d
            if cls_cmin[m] >= thr:
                continue
            if d + cls_cmin[m] + other[t] >= horizon:   # no chain below it: least cost
                dist[t] = d + cls_cmin[m]
                size = _push_fixed(hk, hv, size, dist[t], t)
                continue
            w, e = _weight(ps, m, thr, M, gkey, order, qy, mv, tl, ek)
            evals += e
            nd = d + w
            if nd < dist[t]:
                dist[t] = nd
                size = _push_fixed(hk, hv, size, nd, t)
    st[0] = size
    st[1] = evals
    hz[0] = horizon
    return False


@njit(cache=True)
def rep_tiles(ratio, A, run_ptr, run_base, run_cstart, cell_dwell, scale, t_ab, t_dw):
    """Per representative r: its ``T = t_dw.shape[1]`` tiles of largest dwell (tile
    (a, b) = the cells [a ratio, a ratio + ratio) x [b ratio, b ratio + ratio) from the
    start cell, |a|, |b| <= A; cells beyond are left out), sorted by decreasing dwell:
    ``t_ab[r, t]`` = (a, b), ``t_dw[r, t]`` = the normalised dwell, negative when every
    cell of the tile is swept, 0 past the last tile."""
    W = 2 * A + 1
    acc = np.zeros(W * W)
    cnt = np.zeros(W * W, np.int64)
    touched = np.zeros(W * W, np.int64)
    T = t_dw.shape[1]
    for r in range(run_ptr.shape[0] - 1):
        nt = 0
        for q in range(run_ptr[r], run_ptr[r + 1]):
            x = np.int64(run_base[q, 0])
            y0 = np.int64(run_base[q, 1])
            cs = run_cstart[q]
            a = x // ratio
            if a < -A or a > A:
                continue
            for i in range(np.int64(run_base[q, 2]) - y0 + 1):
                b = (y0 + i) // ratio
                if b < -A or b > A:
                    continue
                j = (b + A) * W + a + A
                if cnt[j] == 0:
                    touched[nt] = j
                    nt += 1
                acc[j] += cell_dwell[cs + i]
                cnt[j] += 1
        for t in range(T):
            bj = -1
            bv = 0.0
            for u in range(nt):
                j = touched[u]
                if acc[j] > bv:
                    bv = acc[j]
                    bj = j
            if bj < 0:
                t_ab[r, t, 0] = 0
                t_ab[r, t, 1] = 0
                t_dw[r, t] = 0.0
            else:
                t_ab[r, t, 0] = bj % W - A
                t_ab[r, t, 1] = bj // W - A
                t_dw[r, t] = -bv * scale if cnt[bj] >= ratio * ratio else bv * scale
                acc[bj] = 0.0
        for u in range(nt):
            acc[touched[u]] = 0.0
            cnt[touched[u]] = 0


@njit(cache=True)
def group_tiles(g_ptr, mem_prim, rep, sym, t_ab, t_dw, A, tw, g_off, g_dw):
    """Per group g (members ``mem_prim[g_ptr[g]:g_ptr[g + 1]]``): the ``G =
    g_dw.shape[1]`` tiles of largest common dwell (the least dwell of the members in a
    tile that each of them has among its own tiles), offsets ``b tw + a``; negative
    when the tile is full in every member, 0 past the last."""
    W = 2 * A + 3
    H = A + 1
    cnt = np.zeros(W * W, np.int64)
    full = np.zeros(W * W, np.int64)
    mn = np.zeros(W * W)
    touched = np.zeros(W * W, np.int64)
    T = t_dw.shape[1]
    G = g_dw.shape[1]
    for g in range(g_ptr.shape[0] - 1):
        nm = g_ptr[g + 1] - g_ptr[g]
        nt = 0
        for jj in range(g_ptr[g], g_ptr[g + 1]):
            k = mem_prim[jj]
            r = rep[k]
            s = sym[k]
            for t in range(T):
                d = np.float64(t_dw[r, t])
                if d == 0.0:
                    break
                a, b = _sym_tile(np.int64(t_ab[r, t, 0]), np.int64(t_ab[r, t, 1]), s)
                j = (b + H) * W + a + H
                if cnt[j] == 0:
                    touched[nt] = j
                    nt += 1
                    mn[j] = abs(d)
                else:
                    mn[j] = min(mn[j], abs(d))
                cnt[j] += 1
                if d < 0.0:
                    full[j] += 1
        for t in range(G):
            bj = -1
            bv = 0.0
            for u in range(nt):
                j = touched[u]
                if cnt[j] == nm and mn[j] > bv:
                    bv = mn[j]
                    bj = j
            if bj < 0:
                g_off[g, t] = 0
                g_dw[g, t] = 0.0
            else:
                g_off[g, t] = (bj // W - H) * tw + (bj % W - H)
                g_dw[g, t] = -bv if full[bj] == nm else bv
                cnt[bj] = 0
        for u in range(nt):
            cnt[touched[u]] = 0
            full[touched[u]] = 0
