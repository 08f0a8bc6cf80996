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

Wall-aware bounds (``move_bounds``: cost-to-go ``h_w`` for the exact search and RRT*,
cost-to-come ``g_w`` for RRT*): relax the state graph to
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
up and slowing down; ``max(h, h_w)`` is admissible and consistent too. The same
moves searched forward from the start state's node (Dijkstra over the moves, not
reversed) give ``g_w(p, v)``, by the same argument a lower bound of the cost-to-come of
every state at (p, v) (``inf``: not reachable), and ``max(g_lb, g_w)`` likewise.

With the edge model, each move's weight also gets a crowd floor, ``w_p (A Q(p) +
B Q(p'))`` (``crowd_floor``): the exposure over the cells near the move's start and end
points, where the chair is at any heading, is at least their dwell times the least
probability there, so every edge still maps to a move of no greater cost. (A floor from
the union of the move's bounding boxes was tried first: those boxes are ~3.3 m across on
6.2a, wider than its 3 m dense cluster, so it was 0 everywhere.)
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from hawheel_core.primitives.types import PrimitiveTable
from hawheel_core.rrt.lattice import Lattice

#: Half-width [map cells] of the squares around a move's start and end points whose
#: least probability the crowd floor uses.
CROWD_SQUARE = 3
_DWELL: list[tuple] = []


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


def _moves(lat: Lattice, table: PrimitiveTable):
    """The relaxation's moves: per distinct (start speed, displacement, end speed) key,
    its start speed, node offset and the primitives making it (``inv``: move of each)."""
    S = lat.n_speed
    delta = (np.asarray(table.dy, dtype=np.int64) * lat.px
             + np.asarray(table.dx, dtype=np.int64)) * S \
        + np.asarray(table.end_speed, dtype=np.int64)
    key = np.asarray(table.start_speed, dtype=np.int64) * (1 << 40) + (delta + (1 << 39))
    ukey, inv = np.unique(key, return_inverse=True)
    vs = ukey >> 40
    dn = (ukey & ((1 << 40) - 1)) - (1 << 39)     # end node - start position's node base
    return vs, dn, inv


def _move_graph(lat: Lattice, table: PrimitiveTable, free: np.ndarray, edges=None,
                half: int = CROWD_SQUARE):
    """Edges (start node, end node, weight) of the relaxation between kept (position,
    speed) nodes, the kept nodes' flat indices (pos S + v) and the node of each flat
    index (-1 = not kept). The weight is the least primitive cost of the move, plus
    with ``edges`` (an ``EdgeModel`` of this table whose map has a crowd) its crowd floor
    (``crowd_floor``)."""
    H, S = lat.n_heading, lat.n_speed
    pfree = np.asarray(free, dtype=bool).reshape(lat.n_pos, H, S).any(axis=1)
    node = np.flatnonzero(pfree.ravel())          # free (position, speed) nodes: pos S + v
    comp = np.full(lat.n_pos * S, -1, dtype=np.int64)
    comp[node] = np.arange(node.size)
    vs, dn, inv = _moves(lat, table)
    cmin = np.full(vs.size, np.inf)
    np.minimum.at(cmin, inv, np.asarray(table.cost, dtype=float))
    floor = crowd_floor(edges, table, inv, vs.size, half) if edges is not None else None
    rows, cols, wts = [], [], []
    for v in range(S):
        sel = (vs == v).nonzero()[0]
        src = node[node % S == v]
        tgt = (src - v)[:, None] + dn[sel][None, :]
        ok = (tgt >= 0) & (tgt < comp.size)
        ok[ok] = comp[tgt[ok]] >= 0
        ii, kk = ok.nonzero()
        w = cmin[sel][kk]
        if floor is not None:
            a, b, q = floor
            cr = a[sel][kk] * q[src[ii] // S] + b[sel][kk] * q[tgt[ii, kk] // S]
            w = w + edges.w_p * np.maximum(cr * (1.0 - 1e-5) - 1e-6, 0.0)
        rows.append(comp[src[ii]].astype(np.int32))
        cols.append(comp[tgt[ii, kk]].astype(np.int32))
        wts.append(np.maximum(w, 1e-12))
        del tgt, ok, ii, kk, w
    return (np.concatenate(rows), np.concatenate(cols), np.concatenate(wts), node, comp)


def crowd_floor(edges, table: PrimitiveTable, inv: np.ndarray, n_moves: int,
                half: int = CROWD_SQUARE):
    """(A, B, Q) of the crowd floor, or None (no crowd, w_p = 0, thesis mode): a move
    started at position p and ending at p' has crowd cost >= ``A Q(p) + B Q(p')``.

    For a primitive k the exposure crowd is ``sum_c dwell_c p_c`` (normalised dwell) over
    its swept cells. Take the square E of (2 half)^2 map cells centred on its end point
    and the square S centred on its start point: the sum over the cells of S not in E
    and over those of E is part of it (p >= 0), and is >= ``A_k min_S p + B_k min_E p``
    with A_k / B_k k's dwell in S minus E / in E. Per move (the relaxation drops the
    heading) A, B are the least A_k, B_k of its primitives; Q(x) is the least
    probability over the square at lattice position x."""
    if edges is None or edges.w_p <= 0 or edges.kern is None or edges.run_base is None \
            or not bool(edges.sat_crowd[-1] > 0):
        return None
    from hawheel_core.rrt.edgekernel import square_dwell

    ratio = int(edges.pos_base[1, 0] - edges.pos_base[0, 0])
    key = (id(edges.run_base), id(table), ratio, half)
    if _DWELL and _DWELL[0][0] == key and _DWELL[0][1] is edges.run_base:
        d_start, d_end = _DWELL[0][2]
    else:
        k = edges.kern
        d_start, d_end = np.zeros(table.n), np.zeros(table.n)
        square_dwell(edges.rep, edges.sym, np.asarray(table.dx, np.int64) * ratio,
                     np.asarray(table.dy, np.int64) * ratio, half, edges.run_ptr,
                     edges.run_base, edges.run_cstart, k[15], float(k[16]), d_start,
                     d_end)
        _DWELL.clear()
        _DWELL.append((key, edges.run_base, (d_start, d_end)))
    a = np.full(n_moves, np.inf)
    b = np.full(n_moves, np.inf)
    np.minimum.at(a, inv, d_start)
    np.minimum.at(b, inv, d_end)
    w1 = edges.w1
    mh = edges.sat.size // w1 - 1
    grid = edges.prob[:mh * w1].reshape(mh, w1)     # row space: the padded layer
    cy, cx = np.divmod(edges.pos_base[:, 0], w1)
    q = np.full(cy.shape, np.inf)
    for oy in range(-half, half):
        for ox in range(-half, half):
            q = np.minimum(q, grid[cy + oy, cx + ox])
    return a, b, q


def _graph(rows: np.ndarray, cols: np.ndarray, wts: np.ndarray, m: int) -> sp.csr_matrix:
    """The moves as a sparse matrix (start node, end node). One entry per (start node,
    move): distinct moves from one start speed have distinct end nodes, so no pair
    repeats (the sparse constructor would add repeats up)."""
    return sp.csr_matrix((wts, (rows, cols)), shape=(m, m))


def move_bounds(lat: Lattice, table: PrimitiveTable, free: np.ndarray, goal: np.ndarray,
                start: int | None = None, edges=None,
                half: int = CROWD_SQUARE) -> tuple[np.ndarray, np.ndarray | None]:
    """(h_w, g_w), each (n_pos, S) [cost units] of (position, speed index): the cheapest
    chain of table moves (displacement, start speed -> end speed, each at the least
    cost of a primitive making it, plus with ``edges`` its crowd floor) to a goal
    (position, speed), and from the ``start`` state's node (None: g_w is None), through
    positions with a free state; ``inf`` where none exists; deflated by 1e-6 relative
    like ``goal_bound``. ``free`` and ``goal`` are (n_states,) bool."""
    H, S = lat.n_heading, lat.n_speed
    pfree = np.asarray(free, dtype=bool).reshape(lat.n_pos, H, S).any(axis=1)
    pgoal = np.asarray(goal, dtype=bool).reshape(lat.n_pos, H, S).any(axis=1) & pfree
    h = np.full((lat.n_pos, S), np.inf)
    g = None if start is None else np.full((lat.n_pos, S), np.inf)
    if not pgoal.any() and start is None:
        return h, g
    rows, cols, wts, node, comp = _move_graph(lat, table, free, edges, half)
    graph = _graph(rows, cols, wts, node.size)
    del rows, cols, wts
    if g is not None:
        s0 = comp[(start // lat.hs) * S + start % S]
        if s0 >= 0:
            dist = dijkstra(graph, directed=True, indices=np.array([s0]), min_only=True)
            g.ravel()[node] = dist.ravel() * (1.0 - 1e-6)
    if pgoal.any():   # over the reversed moves, to the goal nodes
        dist = dijkstra(graph.T.tocsr(), directed=True,
                        indices=comp[np.flatnonzero(pgoal.ravel())], min_only=True)
        h.ravel()[node] = dist * (1.0 - 1e-6)
    return h, g


def wall_bound(lat: Lattice, table: PrimitiveTable, free: np.ndarray,
               goal: np.ndarray, edges=None) -> np.ndarray:
    """(n_pos, S) h_w of ``move_bounds``: the cost-to-go lower bound alone."""
    return move_bounds(lat, table, free, goal, None, edges)[0]
