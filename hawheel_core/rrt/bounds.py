"""Admissible, consistent lower bounds of cost-to-go and cost-to-come on the lattice.

Straight-line bounds: with ``rate = max_k |d_k| / cost_k`` (ground per unit cost),
``h(x) = dist(x, goal region) / rate`` and ``g_lb(x) = |x - start| / rate``.
Wall- and crowd-aware bounds (``move_bounds``): Dijkstra over a relaxed graph of
(position, speed) nodes whose moves weigh at most the cost of every primitive of their
class (``boundkernel``), from the goal nodes (cost-to-go ``h_w``) and from the start
(cost-to-come ``g_w``); ``max`` of the two kinds stays admissible and consistent.
Crowd-aware weights are only worked out for moves that can lie on a chain cheaper than
a horizon (``HORIZON`` x the start's cost-to-go).

Used by the exact search (A* heuristic) and by RRT* MP (informed sampling and branch
and bound: a state or candidate that cannot beat the best goal cost is skipped).
Proofs and details: ``docs/internals.md`` (Cost bounds).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hawheel_core.fileio import atomic_writer
from hawheel_core.primitives.types import PrimitiveTable
from hawheel_core.rrt.boundkernel import (
    Moves,
    Query,
    Tiles,
    crowd_dijkstra,
    fixed_dijkstra,
    group_tiles,
    rep_tiles,
)
from hawheel_core.rrt.lattice import Lattice

#: Tiles kept per representative primitive (largest dwell first) for the crowd floor.
TILES = 16
#: Common tiles kept per heading group.
GROUP_TILES = 8
#: Primitives evaluated exactly per (position, move class) (those whose bounding box
#: holds an occupied cell: collisions); the others count with their tile floor.
EXACT_PER_MOVE = 8
#: Moves on no chain cheaper than HORIZON x the start's cost-to-go bound keep the least
#: cost of their class (the crowd-aware weights are only worked out below it).
HORIZON = 1.2
#: Members whose floor is worked out per (position, move class) at most; the rest count
#: with their group's floor (never reached with the wheelchair database's 256 heading
#: pairs a class; figures for the thesis database in ``docs/performance.md``).
VISITS_PER_MOVE = 256
_MEMO: dict[str, tuple] = {}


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


@dataclass(frozen=True)
class MoveClasses:
    """The relaxation's move classes: per distinct (start speed, position offset, end
    speed) of the table, its primitives grouped by start heading, cost-sorted."""

    vs: np.ndarray
    """(M,) start speed index."""
    ve: np.ndarray
    """(M,) end speed index."""
    dpos: np.ndarray
    """(M,) lattice position offset (flat, padded grid)."""
    cmin: np.ndarray
    """(M,) least primitive cost of the class."""
    gptr: np.ndarray
    """(M + 1,) the class's groups ``gptr[m]:gptr[m + 1]``."""
    g_ptr: np.ndarray
    """(n_groups + 1,) each group's members ``g_ptr[g]:g_ptr[g + 1]``."""
    prim: np.ndarray
    """(n,) members in group order (ascending cost inside a group)."""
    cost: np.ndarray
    """(n,) their primitive costs."""
    fw: tuple[np.ndarray, np.ndarray]
    """(ptr (S + 1,), classes) leaving each start speed."""
    rv: tuple[np.ndarray, np.ndarray]
    """(ptr (S + 1,), classes) entering each end speed."""


def move_classes(lat: Lattice, table: PrimitiveTable) -> MoveClasses:
    """``MoveClasses`` of the table on this lattice (kept per process for the last one)."""
    key = ("classes", id(table), lat.px, lat.n_speed, lat.n_heading)
    hit = _MEMO.get("classes")
    if hit is not None and hit[0] == key and hit[1] is table:
        return hit[2]
    S = lat.n_speed
    dpos = np.asarray(table.dy, dtype=np.int64) * lat.px + np.asarray(table.dx, dtype=np.int64)
    ckey = (np.asarray(table.start_speed, dtype=np.int64) * S
            + np.asarray(table.end_speed, dtype=np.int64)) * (1 << 40) + dpos + (1 << 39)
    ukey, inv = np.unique(ckey, return_inverse=True)
    inv = inv.ravel()
    M = ukey.size
    cost = np.asarray(table.cost, dtype=float)
    hs = np.asarray(table.start_heading, dtype=np.int64)
    order = np.lexsort((cost, hs, inv))
    gk = inv[order] * max(lat.n_heading, 1) + hs[order]
    new = np.ones(order.size, dtype=bool)
    new[1:] = gk[1:] != gk[:-1]
    g_ptr = np.append(np.flatnonzero(new), order.size)
    gptr = np.searchsorted(inv[order][new], np.arange(M + 1))
    cmin = np.full(M, np.inf)
    np.minimum.at(cmin, inv, cost)
    vs = (ukey >> 40) // S
    ve = (ukey >> 40) % S
    fo = np.argsort(vs, kind="stable")
    ro = np.argsort(ve, kind="stable")
    mc = MoveClasses(vs=vs, ve=ve, dpos=(ukey & ((1 << 40) - 1)) - (1 << 39), cmin=cmin,
                     gptr=gptr, g_ptr=g_ptr, prim=order, cost=cost[order],
                     fw=(np.searchsorted(vs[fo], np.arange(S + 1)), fo),
                     rv=(np.searchsorted(ve[ro], np.arange(S + 1)), ro))
    _MEMO["classes"] = (key, table, mc)
    return mc


def _tiles(edges, ratio: int) -> tuple[np.ndarray, np.ndarray, int]:
    """(t_ab (R, TILES, 2) int8, t_dw (R, TILES) float32, A) of ``boundkernel.rep_tiles``
    for the edge model's representatives: kept per process for the last run geometry
    and on disk next to it (``runs-<digest>.tiles<ratio>-<TILES>.npz``, 2.2 MB on the
    wheelchair database), so a warm process need not read the cells' dwell for them."""
    rb = edges.run_base
    hit = _MEMO.get("tiles")
    if hit is not None and hit[0] == (ratio, TILES) and hit[1] is rb:
        return hit[2]
    R = edges.run_ptr.shape[0] - 1
    reach = int(np.abs(rb.astype(np.int64)).max(initial=0)) + 1
    A = min(reach // ratio + 1, 127)
    geo_path = getattr(getattr(edges, "geometry", None), "path", None)
    path = None if geo_path is None else geo_path.with_name(
        f"{geo_path.stem}.tiles{ratio}-{TILES}.npz")
    got = _load_tiles(path, R) if path is not None else None
    if got is None:
        t_ab = np.zeros((R, TILES, 2), dtype=np.int8)
        t_dw = np.zeros((R, TILES), dtype=np.float32)
        rep_tiles(ratio, A, edges.run_ptr, rb, edges.run_cstart, edges.cell_dwell,
                  float(edges.dwell_scale), t_ab, t_dw)
        if path is not None:
            _save_tiles(path, t_ab, t_dw)
    else:
        t_ab, t_dw = got
    _MEMO["tiles"] = ((ratio, TILES), rb, (t_ab, t_dw, A))
    return t_ab, t_dw, A


def _save_tiles(path: Path, t_ab: np.ndarray, t_dw: np.ndarray) -> None:
    """Atomically (a temporary name, then renamed); no error if the folder is read-only."""
    with contextlib.suppress(OSError), atomic_writer(path, durable=False) as f:
        np.savez(f, t_ab=t_ab, t_dw=t_dw)


def _load_tiles(path: Path, R: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The stored tiles, or None (missing, damaged, other shape or type)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            t_ab, t_dw = z["t_ab"], z["t_dw"]
    except Exception:  # missing or damaged: recompute (and overwrite)
        return None
    if t_ab.shape != (R, TILES, 2) or t_ab.dtype != np.int8 or t_dw.shape != (R, TILES) \
            or t_dw.dtype != np.float32:
        return None
    return t_ab, t_dw


def _group_floors(edges, mc: MoveClasses, t_ab, t_dw, A: int, tw: int):
    hit = _MEMO.get("groups")
    key = (tw, GROUP_TILES)
    if hit is not None and hit[0] == key and hit[1] is mc and hit[2] is t_dw:
        return hit[3]
    ng = mc.g_ptr.size - 1
    g_off = np.zeros((ng, GROUP_TILES), dtype=np.int32)
    g_dw = np.zeros((ng, GROUP_TILES), dtype=np.float32)
    group_tiles(mc.g_ptr, mc.prim, edges.rep, edges.sym, t_ab, t_dw, A, tw, g_off, g_dw)
    _MEMO["groups"] = (key, mc, t_dw, (g_off, g_dw))
    return g_off, g_dw


def tile_layers(edges, lat: Lattice, ratio: int, E: int):
    """(tpos (n_pos,), tw, q, tocc): the tile grid (the padded lattice grid grown by E on
    every side, stride tw) and, per tile, the least probability of its map cells and
    whether it holds an occupied cell (tiles off the padded map: 0, False; no kept
    position reaches them)."""
    w1 = edges.w1
    mh = edges.sat.size // w1 - 1
    mw = w1 - 1
    grid = edges.prob[:mh * w1].reshape(mh, w1)[:, :mw]
    sat = edges.sat.reshape(mh + 1, w1)
    cy0, cx0 = divmod(int(edges.pos_base[0, 0]), w1)
    tw, th = lat.px + 2 * E, lat.py + 2 * E
    y0 = cy0 + (np.arange(th) - E) * ratio
    x0 = cx0 + (np.arange(tw) - E) * ratio
    oky = (y0 >= 0) & (y0 + ratio <= mh)
    okx = (x0 >= 0) & (x0 + ratio <= mw)
    yc, xc = np.where(oky, y0, 0), np.where(okx, x0, 0)
    q = np.full((th, tw), np.inf)
    for oy in range(ratio):
        for ox in range(ratio):
            q = np.minimum(q, grid[(yc + oy)[:, None], (xc + ox)[None, :]])
    ya, yb = yc[:, None], (yc + ratio)[:, None]
    xa, xb = xc[None, :], (xc + ratio)[None, :]
    occ = (sat[yb, xb] - sat[ya, xb] - sat[yb, xa] + sat[ya, xa]) > 0
    inside = oky[:, None] & okx[None, :]
    q = np.where(inside, q, 0.0).ravel()
    tocc = (occ & inside).ravel()
    pos = np.arange(lat.n_pos)
    tpos = (pos // lat.px + E) * tw + pos % lat.px + E
    return tpos, tw, q, tocc


def _class_boxes(edges, mc: MoveClasses) -> np.ndarray:
    """(M, 4) summed-area offsets (like ``EdgeModel.corners``) of each class's union of
    its primitives' bounding boxes (kept per process for the last classes and corners)."""
    corners, w1 = edges.corners, edges.w1
    hit = _MEMO.get("boxes")
    if hit is not None and hit[0] == w1 and hit[1] is mc and hit[2] is corners:
        return hit[3]
    starts = mc.g_ptr[mc.gptr[:-1]]      # each class's first member (classes contiguous)
    box = []
    for col in (0, 3):   # corner (y0, x0) and the exclusive (y1 + 1, x1 + 1)
        c = corners[mc.prim, col].astype(np.int64)
        y = np.floor_divide(c + w1 // 2, w1)
        x = c - y * w1
        red = np.minimum if col == 0 else np.maximum
        box += [red.reduceat(y, starts), red.reduceat(x, starts)]
        del c, y, x
    Y0, X0, Y1, X1 = box
    out = np.stack([Y0 * w1 + X0, Y0 * w1 + X1, Y1 * w1 + X0, Y1 * w1 + X1], axis=1)
    _MEMO["boxes"] = (w1, mc, corners, out)
    return out


def _crowd_aware(edges) -> bool:
    return (edges is not None and getattr(edges, "kern", None) is not None
            and edges.mode == "exposure" and edges.run_base is not None
            and edges.cell_dwell is not None)


def _tick(beat) -> None:
    if beat is not None:
        beat()


def prepare(lat: Lattice, table: PrimitiveTable, edges=None, beat=None) -> None:
    """Work out now the map-independent tables ``move_bounds`` uses (move classes, the
    representatives' tiles, the heading groups' floors, the class boxes; kept per
    process for the last table and edge model), so that a timed search does not pay
    for them (``planner.warm_up`` calls it); ``beat()`` after each."""
    mc = move_classes(lat, table)
    _tick(beat)
    if not _crowd_aware(edges):
        return
    ratio = int(edges.pos_base[1, 0] - edges.pos_base[0, 0])
    t_ab, t_dw, A = _tiles(edges, ratio)
    _tick(beat)
    E = max(A + 2 - lat.pad, 1)
    _group_floors(edges, mc, t_ab, t_dw, A, lat.px + 2 * E)
    _tick(beat)
    _class_boxes(edges, mc)
    _tick(beat)


def move_bounds(lat: Lattice, table: PrimitiveTable, free: np.ndarray, goal: np.ndarray,
                start: int | None = None, edges=None,
                beat=None) -> tuple[np.ndarray, np.ndarray | None]:
    """(h_w, g_w), each (n_pos, S) [cost units] of (position, speed index): the cheapest
    chain of table moves to a goal (position, speed), and from the ``start`` state's
    node (None: g_w is None), through positions with a free state, each move weighing
    the least cost of a primitive making it, or with ``edges`` (compiled ``exposure``
    model) the crowd- and collision-aware ``w(p, m)`` of ``boundkernel``; ``inf``
    where none exists; deflated by 1e-6 relative like ``goal_bound``. ``free`` and
    ``goal`` are (n_states,) bool. ``beat()`` is called after each step and each chunk
    of the crowd-aware searches (``boundkernel.crowd_dijkstra``)."""
    H, S = lat.n_heading, lat.n_speed
    kept = np.asarray(free, dtype=bool).reshape(lat.n_pos, H, S).any(axis=1).ravel()
    pgoal = np.asarray(goal, dtype=bool).reshape(lat.n_pos, H, S).any(axis=1).ravel() & kept
    h = np.full((lat.n_pos, S), np.inf)
    g = None if start is None else np.full((lat.n_pos, S), np.inf)
    s0 = -1 if start is None else (start // lat.hs) * S + start % S
    sources = [(np.flatnonzero(pgoal), True, h)] if pgoal.any() else []
    if g is not None and kept[s0]:
        sources.append((np.array([s0], dtype=np.int64), False, g))
    if not sources:
        return h, g
    mc = move_classes(lat, table)
    _tick(beat)
    if not _crowd_aware(edges):
        for src, rev, out in sources:
            ptr, cls = mc.rv if rev else mc.fw
            d = fixed_dijkstra(src, rev, kept, S, lat.n_pos, mc.vs, mc.ve, mc.dpos, ptr,
                               cls, mc.cmin)
            out.ravel()[:] = d * (1.0 - 1e-6)
            _tick(beat)
        return h, g
    ratio = int(edges.pos_base[1, 0] - edges.pos_base[0, 0])
    t_ab, t_dw, A = _tiles(edges, ratio)
    E = max(A + 2 - lat.pad, 1)
    tpos, tw, q, tocc = tile_layers(edges, lat, ratio, E)
    _tick(beat)
    g_off, g_dw = _group_floors(edges, mc, t_ab, t_dw, A, tw)
    ubox = _class_boxes(edges, mc)
    _tick(beat)
    M = mc.vs.size
    wval = np.zeros(lat.n_pos * M, dtype=np.float32)
    # horizon (module docstring): the map-free forward distances first
    other = np.zeros(lat.n_pos * S)
    if g is not None and kept[s0]:
        other = fixed_dijkstra(np.array([s0], dtype=np.int64), False, kept, S, lat.n_pos,
                               mc.vs, mc.ve, mc.dpos, mc.fw[0], mc.fw[1], mc.cmin)
        _tick(beat)
    horizon = np.inf
    moves = Moves(S, lat.n_pos, mc.vs, mc.ve, mc.dpos, mc.cmin, mc.gptr, mc.g_ptr, mc.prim,
                  mc.cost, ubox)
    tiles = Tiles(tpos, tw, q, tocc, g_off, g_dw, t_ab, t_dw)
    for src, rev, out in sources:
        ptr, cls = mc.rv if rev else mc.fw
        qy = Query(src, rev, kept, ptr, cls, other, s0 if rev else -1, HORIZON,
                   EXACT_PER_MOVE, VISITS_PER_MOVE, wval, float(edges.w_p))
        d, _ = crowd_dijkstra(qy, horizon, moves, tiles, edges.kern, beat)
        out.ravel()[:] = d * (1.0 - 1e-6)
        if rev:
            other = d
            horizon = HORIZON * float(d[s0]) if g is not None and kept[s0] else np.inf
    return h, g


def wall_bound(lat: Lattice, table: PrimitiveTable, free: np.ndarray,
               goal: np.ndarray, edges=None) -> np.ndarray:
    """(n_pos, S) h_w of ``move_bounds``: the cost-to-go lower bound alone."""
    return move_bounds(lat, table, free, goal, None, edges)[0]


def near_floor(lat: Lattice, table: PrimitiveTable, per_state: np.ndarray) -> np.ndarray:
    """(n_pos,) per lattice position p: the least ``per_state`` value (a cost bound,
    (n_states,)) over every state at a position a primitive can join to p, i.e. the
    positions within the table's largest |dx|, |dy| of p (inf where none is finite).

    RRT* uses it to cut its sorted candidate lists: a tree node q at such a position
    has cost-to-come >= g_lb(q) >= this floor of g_lb, so a primitive of cost c into s
    with ``floor + c >= bound`` cannot give a parent below the bound; likewise for the
    targets of a rewire with the floor of h."""
    r = int(max(np.abs(table.dx).max(initial=0), np.abs(table.dy).max(initial=0)))
    f = np.asarray(per_state, dtype=float).reshape(lat.n_pos, lat.hs).min(axis=1)
    f = f.reshape(lat.py, lat.px)
    for axis in (0, 1):       # separable (2r + 1) x (2r + 1) minimum, clipped at the edges
        n = f.shape[axis]
        out = f.copy()
        for k in range(1, min(r, n - 1) + 1):
            lo = [slice(None)] * 2
            hi = [slice(None)] * 2
            lo[axis], hi[axis] = slice(0, n - k), slice(k, n)
            np.minimum(out[tuple(lo)], f[tuple(hi)], out=out[tuple(lo)])
            np.minimum(out[tuple(hi)], f[tuple(lo)], out=out[tuple(hi)])
        f = out
    return f.ravel()
