"""Compiled (numba) RRT* MP iterations: ``rrt_star``'s loop body over a chunk of samples.

The same steps as the Python reference in ``rrt_star`` (thesis 5.4: Sample,
FindBestParent with the lazy minimum, UpdateNew / UpdateExisting, Rewire, BestTraj),
with the same cuts of the cost-sorted primitive lists and the same float32 edge caches
(``edgekernel._one``), so trees and plans are identical. ``run_chunk`` takes its arrays
grouped by lifetime in named tuples (``Tree``, ``Pool``, ``Lists``, ``Space``,
``EdgeCache``, ``Scratch``, the edge model's ``EdgeKern``); the tree is arrays (parent,
first child, siblings, cost, change stamps). Change stamps are tested coarse to fine
(per position, per candidate, one bit per state) before any tree array is read. The
kernel reads no clock (an ``objmode`` block defeats numba's cache): the caller dates
improvements by the clock around each chunk.

Details: ``docs/internals.md`` (Compiled RRT* iterations).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hawheel_core.jit import njit
from hawheel_core.rrt.edgekernel import _one, crowd_dense, crowd_hashed

EPS = 1e-9
inf_ = math.inf
#: Slots of ``Tree.ist`` (int64 counters) and ``Tree.fst`` (float64).
N_NODES, TICK, N_GOAL, N_PRUNED, D_N, EVALS, N_ANY = range(7)
BEST, DRAD = range(2)


class Tree(NamedTuple):
    """The search tree (lifetime: one search; node arrays of ``nodes_max``)."""

    node_of: np.ndarray
    """(n_states,) node of each lattice state, -1 if none."""
    state: np.ndarray
    """Lattice state of each node."""
    cost: np.ndarray
    """Cost-to-come of each node."""
    hnode: np.ndarray
    """Cost-to-go bound h of each node's state."""
    stamp: np.ndarray
    """Change stamp of each node (set for a whole subtree when its cost drops)."""
    seen: np.ndarray
    """Stamp of each node's last FindBestParent look."""
    parent: np.ndarray
    eprim: np.ndarray
    """Primitive of the edge parent -> node."""
    first_child: np.ndarray
    next_sib: np.ndarray
    prev_sib: np.ndarray
    rewired_at: np.ndarray
    """Cost of each node at its last Rewire."""
    goal_nodes: np.ndarray
    """Nodes in the goal region (first ``ist[N_GOAL]``)."""
    inbits: np.ndarray
    """One bit per lattice state: is it a tree node."""
    pstamp: np.ndarray
    """(n_pos,) newest change stamp of a node at each position."""
    nstamp: np.ndarray
    """(n_pos,) newest change stamp within a primitive's reach of each position."""
    ist: np.ndarray
    """int64 counters, slots ``N_NODES, TICK, N_GOAL, N_PRUNED, D_N, EVALS, N_ANY``."""
    fst: np.ndarray
    """float64 values, slots ``BEST`` (best goal cost), ``DRAD`` (cost radius d(n))."""


class Pool(NamedTuple):
    """Per state of the sample pool (the informed order of the free states; lifetime:
    one search), so that a sample reads contiguous arrays."""

    state: np.ndarray
    key: np.ndarray
    """Bound g_lb + h (informed order)."""
    hgo: np.ndarray
    """Cost-to-go bound h."""
    node: np.ndarray
    """Tree node, -1 if none."""
    sseen: np.ndarray
    """Stamp of the last failed look of a state that is not a node."""


class Lists(NamedTuple):
    """The primitive lists per (heading, speed) as CSR arrays sorted by cost (lifetime:
    the database and lattice; ``rrt_star.flat_index``)."""

    in_ptr: np.ndarray
    in_cost: np.ndarray
    in_sdelta: np.ndarray
    """State offset back to the start of each incoming primitive."""
    in_cdelta: np.ndarray
    """Edge-cache offset of each incoming primitive."""
    in_prim: np.ndarray
    out_ptr: np.ndarray
    out_cost: np.ndarray
    out_sdelta: np.ndarray
    out_prim: np.ndarray
    in_dpos: np.ndarray
    """int32 position offset of each incoming primitive."""
    prim_cost: np.ndarray
    """(n,) cost of each primitive."""


class Space(NamedTuple):
    """The problem's lattice, bounds and limits (lifetime: one problem)."""

    HS: int
    """Headings x speeds per position."""
    px: int
    """Positions per lattice row."""
    reach: int
    """Largest primitive offset [cells]."""
    prune: bool
    nodes_max: int
    gnear: np.ndarray
    """(n_pos,) least cost-to-come bound within a primitive's reach."""
    hnear: np.ndarray
    """(n_pos,) least cost-to-go bound within a primitive's reach."""
    goal_mask: np.ndarray
    dtab: np.ndarray
    """Cost radius d(n) for n = 0..nodes_max."""


class EdgeCache(NamedTuple):
    """Where edge costs are cached (``edges.EdgeModel``; lifetime: the edge model)."""

    kind: int
    """0 dense, 1 hash, 2 none."""
    n: int
    """Primitives per position (edge c = position n + primitive)."""
    w_p: float
    cache: np.ndarray
    hkeys: np.ndarray
    hvals: np.ndarray
    shift: int
    """64 - the hash cache's bits."""


class Scratch(NamedTuple):
    """Work arrays of one chunk (candidates, rewire targets, subtree stack, anytime)."""

    cand: np.ndarray
    cnode: np.ndarray
    clb: np.ndarray
    rt: np.ndarray
    rk: np.ndarray
    rlb: np.ndarray
    rec: np.ndarray
    stack: np.ndarray
    any_it: np.ndarray
    any_c: np.ndarray


@njit(cache=True)
def _extra1(c, ist, ec, ek):
    """w_p crowd of edge c (inf on collision), through the cache ``ec`` (EdgeCache, as
    EdgeModel.extra)."""
    n, cache, hkeys, hvals, shift, w_p = ec.n, ec.cache, ec.hkeys, ec.hvals, ec.shift, ec.w_p
    if ec.kind == 0:
        crowd, m = crowd_dense(c, n, cache, ek)
    elif ec.kind == 1:
        crowd, m = crowd_hashed(c, n, hkeys, hvals, shift, ek)
    else:
        crowd = _one(c // n, c % n, ek)
        m = 1
    ist[EVALS] += m
    if crowd == math.inf:
        return math.inf
    return crowd * w_p


@njit(cache=True)
def _prefix(costs, lo, hi, d):
    """Number of costs[lo:hi] (sorted ascending) that are <= d."""
    if hi == lo or d >= costs[hi - 1]:
        return hi - lo
    a, b = lo, hi
    while a < b:
        mid = (a + b) // 2
        if costs[mid] <= d:
            a = mid + 1
        else:
            b = mid
    return a - lo


@njit(cache=True)
def _below(costs, lo, hi, x):
    """Number of costs[lo:hi] (sorted ascending) that are < x."""
    a, b = lo, hi
    while a < b:
        mid = (a + b) // 2
        if costs[mid] < x:
            a = mid + 1
        else:
            b = mid
    return a - lo


@njit(cache=True)
def _cut(bound, floor):
    """The primitive-cost cut ``bound - floor`` plus a margin (1e-9 relative) for the
    rounding of the sums it stands for: ``c_k >=`` it implies ``floor + c_k >= bound``."""
    x = bound - floor
    if math.isinf(x) or math.isnan(x):
        return x if x > 0 else -inf_      # inf - inf (no parent can be there): none
    return x + 1e-9 * max(1.0, abs(bound), abs(floor))


@njit(cache=True)
def _stamp_at(p, t, pstamp, nstamp, reach, px):
    """A node at position p got the change stamp t (the newest): ``pstamp[p]`` (the
    newest stamp at each position) and ``nstamp`` over the positions within ``reach``
    lattice cells of p (the newest stamp within a primitive's reach of each position)."""
    if pstamp[p] == t:
        return
    pstamp[p] = t
    for dy in range(-reach, reach + 1):
        row = p + dy * px
        for dx in range(-reach, reach + 1):
            nstamp[row + dx] = t


@njit(cache=True)
def _link(u, p, parent, first_child, next_sib, prev_sib):
    nx = first_child[p]
    next_sib[u] = nx
    prev_sib[u] = -1
    if nx != -1:
        prev_sib[nx] = u
    first_child[p] = u
    parent[u] = p


@njit(cache=True)
def _unlink(u, parent, first_child, next_sib, prev_sib):
    p, pr, nx = parent[u], prev_sib[u], next_sib[u]
    if pr != -1:
        next_sib[pr] = nx
    else:
        first_child[p] = nx
    if nx != -1:
        prev_sib[nx] = pr


@njit(cache=True)
def _lower(u, delta, t, tree, stack, reach, px, HS):
    """cost -= delta and stamp = t over u's subtree (and at its nodes' positions)."""
    cost, stamp, first_child, next_sib = tree.cost, tree.stamp, tree.first_child, tree.next_sib
    state, pstamp, nstamp = tree.state, tree.pstamp, tree.nstamp
    top = 0
    stack[0] = u
    top = 1
    while top > 0:
        top -= 1
        x = stack[top]
        cost[x] -= delta
        stamp[x] = t
        _stamp_at(state[x] // HS, t, pstamp, nstamp, reach, px)
        c = first_child[x]
        while c != -1:
            stack[top] = c
            top += 1
            c = next_sib[c]


@njit(cache=True)
def run_chunk(it_base, b0, b1, samples, tree, pool, lists, space, ec, scratch, ek):
    """Iterations it_base + b for b in [b0, b1) on the pool states ``pool.state[samples[b]]``;
    updates ``tree`` in place and appends improvements of the best goal cost to
    ``scratch.any_*`` (``tree.ist[N_ANY]`` of them). Arguments by lifetime: Tree, Pool,
    Lists, Space, EdgeCache, Scratch, edgekernel.EdgeKern."""
    (node_of, state, cost, hnode, stamp, seen, parent, eprim, first_child, next_sib,
     prev_sib, rewired_at, goal_nodes, inbits, pstamp, nstamp, ist, fst) = tree
    pool, pkey, phgo, pnode, psseen = pool
    (in_ptr, in_cost, in_sdelta, in_cdelta, in_prim, out_ptr, out_cost, out_sdelta, out_prim,
     in_dpos, prim_cost) = lists
    HS, px, reach, prune, nodes_max, gnear, hnear, goal_mask, dtab = space
    n = ec.n
    cand, cnode, clb, rt, rk, rlb, rec, stack, any_it, any_c = scratch
    inf = math.inf
    for b in range(b0, b1):
        si = samples[b]
        s = pool[si]
        best = fst[BEST]
        limit = best if prune else inf
        hs_ = phgo[si]
        if prune and pkey[si] >= limit:
            ist[N_PRUNED] += 1
            continue
        n_nodes = ist[N_NODES]
        if ist[D_N] != n_nodes:
            fst[DRAD] = dtab[n_nodes]
            ist[D_N] = n_nodes
        d = fst[DRAD]
        g = s % HS
        changed = False
        i0 = in_ptr[g]
        m = _prefix(in_cost, i0, in_ptr[g + 1], d)
        u = pnode[si]
        do_rewire = False
        if m > 0:
            cnt = 0
            last = seen[u] if u >= 0 else psseen[si]
            bound = cost[u] - EPS if u >= 0 else inf
            if limit < inf:
                bound = min(bound, limit - hs_)
            ps = s // HS
            mc = 0
            if nstamp[ps] > last:   # else no node within reach changed since the last look
                # lb = cost + c_k >= gnear + c_k: primitives with c_k >= bound - gnear
                # (the least g_lb where a parent can be) cannot be below it
                mc = m if bound == inf else min(m, _below(in_cost, i0, i0 + m,
                                                          _cut(bound, gnear[ps])))
            for q in range(mc):
                if pstamp[ps - in_dpos[i0 + q]] <= last:    # nothing new at that position
                    continue
                x = s - in_sdelta[i0 + q]
                if (inbits[x >> 6] >> (x & 63)) & 1 == 0:    # not a tree node
                    continue
                nd = node_of[x]
                if stamp[nd] > last:
                    lb = cost[nd] + in_cost[i0 + q]
                    if lb < bound:      # else never below the bound (crowd >= 0)
                        cand[cnt] = q
                        cnode[cnt] = nd
                        clb[cnt] = lb
                        cnt += 1
            if u >= 0:
                seen[u] = ist[TICK]
            else:
                psseen[si] = ist[TICK]
            if cnt > 0:
                base = (s // HS) * n
                # ---- lazy minimum (see the module docstring): evaluate the candidates in
                # ascending (lb, index) order, each picked by a scan, while one can still
                # beat (or, at a smaller index, tie) the best full cost found
                c_new, bi = bound, -1
                while True:
                    j = -1
                    for i in range(cnt):
                        li = clb[i]
                        if (li < c_new or (bi >= 0 and li == c_new and i < bi)) \
                                and (j < 0 or li < clb[j]):
                            j = i
                    if j < 0:
                        break
                    f = clb[j] + _extra1(base + in_cdelta[i0 + cand[j]], ist, ec, ek)
                    clb[j] = inf     # evaluated
                    if f < c_new or (bi >= 0 and f == c_new and j < bi):
                        c_new, bi = f, j
                j = bi
                # ---- UpdateNew / UpdateExisting
                if j >= 0:
                    p = cnode[j]
                    k = in_prim[i0 + cand[j]]
                    if u < 0:
                        if n_nodes < nodes_max:
                            u = n_nodes
                            ist[N_NODES] = n_nodes + 1
                            node_of[s] = u
                            pnode[si] = u
                            inbits[s >> 6] |= np.int64(1) << (s & 63)
                            state[u] = s
                            cost[u] = c_new
                            hnode[u] = hs_
                            ist[TICK] += 1
                            stamp[u] = ist[TICK]
                            _stamp_at(s // HS, ist[TICK], pstamp, nstamp, reach, px)
                            seen[u] = ist[TICK]
                            eprim[u] = k
                            _link(u, p, parent, first_child, next_sib, prev_sib)
                            if goal_mask[s]:
                                goal_nodes[ist[N_GOAL]] = u
                                ist[N_GOAL] += 1
                            changed = True
                            do_rewire = True
                    else:
                        _unlink(u, parent, first_child, next_sib, prev_sib)
                        _link(u, p, parent, first_child, next_sib, prev_sib)
                        eprim[u] = k
                        ist[TICK] += 1
                        _lower(u, cost[u] - c_new, ist[TICK], tree, stack, reach, px, HS)
                        changed = True
                        do_rewire = True
                elif u >= 0 and cost[u] < rewired_at[u] - EPS:
                    do_rewire = True
            elif u >= 0 and cost[u] < rewired_at[u] - EPS:
                do_rewire = True
        elif u >= 0 and cost[u] < rewired_at[u] - EPS:
            do_rewire = True
        if do_rewire:
            # ---- Rewire from u (NearNodesToGo(u))
            su = state[u]
            gu = su % HS
            cu = cost[u]
            rewired_at[u] = cu
            o0 = out_ptr[gu]
            mo = _prefix(out_cost, o0, out_ptr[gu + 1], d)
            pu = su // HS
            if limit < inf:
                # lb = cu + c_k must stay below gap <= limit - h(target), h(target) >=
                # hnear (the least h where a target can be)
                mo = min(mo, _below(out_cost, o0, o0 + mo, _cut(limit - cu, hnear[pu])))
            nr = 0
            for q in range(mo):
                x = su + out_sdelta[o0 + q]
                if (inbits[x >> 6] >> (x & 63)) & 1 == 0:
                    continue
                tn = node_of[x]
                kq = out_prim[o0 + q]
                lb = cu + prim_cost[kq]
                gap = cost[tn] - EPS
                if limit < inf:
                    gap = min(gap, limit - hnode[tn])
                if lb < gap:
                    rt[nr] = tn
                    rk[nr] = kq
                    rlb[nr] = lb
                    nr += 1
            if nr > 0:
                base = (su // HS) * n
                for q in range(nr):
                    full = rlb[q] + _extra1(base + rk[q], ist, ec, ek)
                    rlb[q] = full
                    rec[q] = full < cost[rt[q]] - EPS
                rchanged = False
                for q in range(nr):
                    if rec[q]:
                        v = rt[q]
                        nc = rlb[q]
                        if nc < cost[v] - EPS:
                            _unlink(v, parent, first_child, next_sib, prev_sib)
                            _link(v, u, parent, first_child, next_sib, prev_sib)
                            eprim[v] = rk[q]
                            ist[TICK] += 1
                            _lower(v, cost[v] - nc, ist[TICK], tree, stack, reach, px, HS)
                            rchanged = True
                if not changed:
                    changed = rchanged
        # ---- BestTraj
        ng = ist[N_GOAL]
        if changed and ng > 0:
            c_best = inf
            for q in range(ng):
                cq = cost[goal_nodes[q]]
                if cq < c_best:
                    c_best = cq
            if c_best < best:
                fst[BEST] = c_best
                a = ist[N_ANY]
                any_it[a] = it_base + b + 1
                any_c[a] = c_best
                ist[N_ANY] = a + 1


def warm(kern: tuple, hkeys_dtype=np.int32, flat: tuple | None = None,
         prim_cost: np.ndarray | None = None) -> None:
    """Compile (or load from numba's cache) ``run_chunk`` for these edge arrays' types
    with an empty range of samples: nothing is read or written. ``flat`` (the index's
    arrays as ``rrt_star.flat_index`` gives them) and ``prim_cost`` give their own dtypes
    (the index's lists are int32 when they fit), else int64 / float64 stand-ins."""
    i1, f1 = np.zeros(1, dtype=np.int64), np.zeros(1)
    b1, c1 = np.zeros(1, dtype=np.bool_), np.zeros(1, dtype=np.float32)
    if flat is None:
        flat = (i1, f1, i1, i1, i1, i1, f1, i1, i1)
    tree = Tree(i1, i1, f1, f1, i1, i1, i1, i1, i1, i1, i1, f1, i1, i1, i1, i1,
                np.zeros(8, dtype=np.int64), np.zeros(2))
    lists = Lists(*flat, np.zeros(1, dtype=np.int32), f1 if prim_cost is None else prim_cost)
    run_chunk(0, 0, 0, i1, tree, Pool(i1, f1, f1, i1, i1), lists,
              Space(1, 1, 0, True, 1, f1, f1, b1, f1),
              EdgeCache(0, 1, 1.0, c1, np.zeros(1, dtype=hkeys_dtype), c1, 41),
              Scratch(i1, i1, f1, i1, i1, f1, b1, i1, i1, f1), kern)
