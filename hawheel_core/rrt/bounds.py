"""Admissible, consistent lower bounds of cost-to-go and cost-to-come on the lattice.

Every primitive k moves the chair by the lattice displacement ``d_k`` (metres) and
costs ``cost_k + w_p crowd >= cost_k`` (crowd >= 0, w_p >= 0). Let

    rate = max_k |d_k| / cost_k            [m per cost unit]

(the most ground a primitive covers per unit of cost; ``rate <= v_max`` because the
cost integrand ``1 + r_a a^2 + r_w w^2 >= 1`` makes ``cost_k >= duration_k``). A chain
of edges from x to a goal state y costs at least ``sum |d_k| / rate >= |y - x| / rate``
(triangle inequality), so

    h(x) = dist(x, goal rectangle) / rate,     g_lb(x) = |x - start| / rate

never overestimate the cost-to-go and the cost-to-come. Both are consistent: for an
edge x -> x' by k, ``h(x) <= cost_k + h(x')`` since a distance to a set is 1-Lipschitz.

Uses: the exact search's A* heuristic, and RRT*'s branch-and-bound pruning (a state
with ``g_lb(x) + h(x) >= c_best`` or a candidate with ``cost-to-come + edge + h >= c_best``
cannot improve the best goal cost ``c_best``, so it is not evaluated).

Wall-aware bound (``wall_bound``, exact search only): relax the state graph to
(position, speed) nodes, dropping the heading. A node is kept when at least one of its
states (any heading) is free; every (displacement d, start speed v, end speed v') of the
table becomes a move ``(p, v) -> (p + d, v')`` between kept nodes of cost
``c_min(d, v, v') = min {cost_k : primitive k makes that move}``. Every edge of the state
graph maps to such a move of no greater cost (crowd >= 0; the swept cells are not
checked, only the end node), so the shortest path to a goal node (Dijkstra from the goal
nodes over the reversed moves), ``h_w(p, v)``, never exceeds the true cost-to-go, and it
is consistent (a shortest path distance: ``h_w(p, v) <= c_min + h_w(p', v') <= cost_k +
h_w(p', v')``). Nodes with no path get ``inf`` (no state there reaches the goal). It
runs around walls where the straight-line bound goes through them, and counts speeding
up and slowing down; ``max(h, h_w)`` is admissible and consistent too.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from hawheel_core.primitives.types import PrimitiveTable
from hawheel_core.rrt.lattice import Lattice


def cost_rate(lat: Lattice, table: PrimitiveTable, v_max: float | None = None) -> float:
    """``max_k |d_k| / cost_k`` [m per cost unit], capped by ``v_max`` when given."""
    disp = np.hypot(table.dx.astype(float), table.dy.astype(float)) * lat.cell
    cost = np.asarray(table.cost, dtype=float)
    ok = cost > 0
    rate = float(np.max(disp[ok] / cost[ok])) if ok.any() else np.inf
    if v_max is not None and v_max > 0:
        rate = min(rate, float(v_max))
    if not np.isfinite(rate) or rate <= 0:
        return np.inf
    return rate


def goal_bound(lat: Lattice, center, size, rate: float) -> np.ndarray:
    """(n_pos,) h: distance [m] from each lattice position to the goal rectangle / rate,
    deflated by 1e-6 (relative) so float32 rounding of edge costs keeps it admissible."""
    xy = lat.pos_xy(np.arange(lat.n_pos))
    cx, cy = center
    w, h = size
    dx = np.maximum(np.abs(xy[:, 0] - cx) - w / 2, 0.0)
    dy = np.maximum(np.abs(xy[:, 1] - cy) - h / 2, 0.0)
    return np.hypot(dx, dy) / rate * (1.0 - 1e-6)


def start_bound(lat: Lattice, start_state: int, rate: float) -> np.ndarray:
    """(n_pos,) g_lb: distance [m] from the start position / rate (deflated like h)."""
    xy = lat.pos_xy(np.arange(lat.n_pos))
    s = lat.pos_xy(start_state // lat.hs)[0]
    return np.hypot(xy[:, 0] - s[0], xy[:, 1] - s[1]) / rate * (1.0 - 1e-6)


def wall_bound(lat: Lattice, table: PrimitiveTable, free: np.ndarray,
               goal: np.ndarray) -> np.ndarray:
    """(n_pos, S) h_w [cost units] of (position, speed index): the cheapest chain of table
    moves (displacement, start speed -> end speed, each at the least cost of a primitive
    making it) to a goal (position, speed) through positions with a free state; ``inf``
    where none exists (deflated by 1e-6 relative like ``goal_bound``). ``free`` and
    ``goal`` are (n_states,) bool."""
    H, S = lat.n_heading, lat.n_speed
    pfree = np.asarray(free, dtype=bool).reshape(lat.n_pos, H, S).any(axis=1)
    pgoal = np.asarray(goal, dtype=bool).reshape(lat.n_pos, H, S).any(axis=1) & pfree
    out = np.full((lat.n_pos, S), np.inf)
    if not pgoal.any():
        return out
    node = np.flatnonzero(pfree.ravel())          # free (position, speed) nodes: pos S + v
    comp = np.full(lat.n_pos * S, -1, dtype=np.int64)
    comp[node] = np.arange(node.size)
    # node offset of each move: displacement and speed change
    delta = (np.asarray(table.dy, dtype=np.int64) * lat.px
             + np.asarray(table.dx, dtype=np.int64)) * S \
        + np.asarray(table.end_speed, dtype=np.int64)
    key = np.asarray(table.start_speed, dtype=np.int64) * (1 << 40) + (delta + (1 << 39))
    ukey, inv = np.unique(key, return_inverse=True)
    cmin = np.full(ukey.size, np.inf)
    np.minimum.at(cmin, inv, np.asarray(table.cost, dtype=float))
    vs = ukey >> 40
    dn = (ukey & ((1 << 40) - 1)) - (1 << 39)     # end node - start position's node base
    rows, cols, wts = [], [], []
    for v in range(S):
        sel = vs == v
        src = node[node % S == v]
        tgt = (src - v)[:, None] + dn[sel][None, :]
        ok = (tgt >= 0) & (tgt < comp.size)
        ok[ok] = comp[tgt[ok]] >= 0
        ii, kk = ok.nonzero()
        # reversed move: end node -> start node (one per (start node, move key): no
        # duplicate entries, which the sparse constructor would add up)
        rows.append(comp[tgt[ii, kk]])
        cols.append(comp[src[ii]])
        wts.append(np.maximum(cmin[sel][kk], 1e-12))
    m = node.size
    graph = sp.csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(m, m))
    dist = dijkstra(graph, directed=True, indices=comp[np.flatnonzero(pgoal.ravel())],
                    min_only=True)
    out.ravel()[node] = dist * (1.0 - 1e-6)
    return out
