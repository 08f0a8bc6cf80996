"""Edges of the lattice: primitives placed at lattice positions, their collision and crowd cost.

An edge is primitive k started at lattice position p. Its cost is
``c(p, k) = cost_k + w_p * crowd(p, k)`` (infinite when it collides).

Collision: any of the primitive's swept map cells (``SweptCells``, offsets from the
map cell whose lower-left corner is p) is occupied in the binary layer; cells off
the map count as occupied.

Crowd cost, ``exposure`` mode (default): the exposure time [s]
``crowd = integral pbar(t) dt``, pbar(t) the mean probability under the footprint at
time t, computed as ``crowd = sum_c dwell_c p_c / m`` over the swept cells (dwell_c =
time cell c spends under the footprint) with ``m = sum dwell / sum duration`` over the
whole database, the mean number of cells under the footprint (one constant, so a
primitive wholly inside a crowd of probability p costs p times its duration). It is
additive in time: splitting a primitive into two pieces at an intermediate state
leaves the total unchanged (the thesis count below grows with the number of pieces).
``thesis`` mode: ``crowd = sum_{j=1..n_sigma} p(x_j)``, the probability at n_sigma
positions equally spaced in time along the primitive's centre line (thesis 5.5).

Speed: a summed-area table of "anything there" (occupied or p > 0) answers in four
look-ups whether the primitive's bounding box of swept cells is empty; only edges
whose box touches something are expanded cell by cell (vectorised over edges).
Results are kept in a dense lazily filled cache over (position, primitive), float32,
storing ``crowd + 1`` (0 = not computed yet, inf = collision); ``np.zeros`` memory is
only committed for the pages actually touched. When that table would exceed
``cache_limit`` (big databases), a direct-mapped hash cache of 2^22 entries (key
int64 + value float32, 48 MB; a colliding entry overwrites) takes its place.

Index: for each (end heading, end speed) group the primitives ending there (for
NearNodesToCome: a sample's candidate predecessors are those primitives shifted
back from its position), and for each (start heading, start speed) the primitives
starting there (NearNodesToGo, expansion of the exact search); each group is
sorted by primitive cost so that a cost radius is a prefix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hawheel_core.primitives.types import PrimitiveTable
from hawheel_core.rrt.lattice import Lattice, map_ratio

#: Default ceiling [bytes] of the lazily committed dense edge cache.
CACHE_LIMIT_BYTES = 1 << 29
#: Batches of at most this many edges are evaluated one by one with scalar look-ups.
SCALAR_EDGES = 4
#: log2 of the entries of the hash cache used when the dense one is too big.
HASH_BITS = 22
_MULT = np.uint64(0x9E3779B97F4A7C15)
#: Summed-area table corners (x0 y0, x1 y0, x0 y1, x1 y1) -> box sum.
_SAT_SIGN = np.array([1, -1, -1, 1], dtype=np.int64)


class SweptLike(Protocol):
    indptr: np.ndarray
    cells: np.ndarray
    dwell: np.ndarray


@dataclass(frozen=True)
class PrimitiveIndex:
    """Per (heading, speed) group g = h S + v, primitives sorted by cost (lists of arrays)."""

    in_prim: list[np.ndarray]
    """Primitives ending in group g."""
    in_cost: list[np.ndarray]
    """Their primitive costs (sorted ascending)."""
    in_sdelta: list[np.ndarray]
    """State index end - start (start = sample state - delta)."""
    in_cdelta: list[np.ndarray]
    """Cache index of the edge minus end_position * n."""
    out_prim: list[np.ndarray]
    """Primitives starting in group g."""
    out_cost: list[np.ndarray]
    out_sdelta: list[np.ndarray]
    """State index end - start."""


def build_index(lat: Lattice, table: PrimitiveTable) -> PrimitiveIndex:
    """Group the primitives by end and by start (heading, speed), sorted by cost."""
    S, HS, n = lat.n_speed, lat.hs, table.n
    k = np.arange(n, dtype=np.int64)
    dpos = table.dy.astype(np.int64) * lat.px + table.dx.astype(np.int64)
    gs = table.start_heading.astype(np.int64) * S + table.start_speed.astype(np.int64)
    ge = table.end_heading.astype(np.int64) * S + table.end_speed.astype(np.int64)
    sdelta = dpos * HS + ge - gs
    cdelta = k - dpos * n
    cost = np.asarray(table.cost, dtype=float)
    in_order = np.lexsort((cost, ge))
    out_order = np.lexsort((cost, gs))
    in_ptr = np.searchsorted(ge[in_order], np.arange(HS + 1))
    out_ptr = np.searchsorted(gs[out_order], np.arange(HS + 1))
    def split(order, ptr, arr):
        return [np.ascontiguousarray(arr[order[ptr[g]:ptr[g + 1]]]) for g in range(HS)]
    return PrimitiveIndex(
        in_prim=split(in_order, in_ptr, k), in_cost=split(in_order, in_ptr, cost),
        in_sdelta=split(in_order, in_ptr, sdelta), in_cdelta=split(in_order, in_ptr, cdelta),
        out_prim=split(out_order, out_ptr, k), out_cost=split(out_order, out_ptr, cost),
        out_sdelta=split(out_order, out_ptr, sdelta))


@dataclass
class EdgeModel:
    """Workspace answering collision and crowd cost of edges (position, primitive)."""

    n: int
    prim_cost: np.ndarray
    """(n,) primitive costs."""
    w_p: float
    mode: str
    mw: int
    """Padded map width [cells]."""
    prob: np.ndarray
    """Padded probability layer, flat with row stride mw + 1 (float64)."""
    sat: np.ndarray
    """Summed-area table of occupied-or-crowded cells, flat ((mh + 1) (mw + 1),)."""
    pos_base: np.ndarray
    """(n_pos,) flat index (stride mw + 1) of each lattice position's start cell."""
    corners: np.ndarray
    """(n, 4) flat offsets of each primitive's bounding-box corners in the SAT."""
    indptr: np.ndarray
    cell_flat: np.ndarray
    """(K,) swept-cell offsets as flat offsets (stride mw + 1), in run order."""
    dwell: np.ndarray
    sigma_flat: np.ndarray | None
    """(n, n_sigma) flat offsets of the thesis-mode samples."""
    cache: np.ndarray | None
    """(n_pos n,) float32 lazily filled crowd + 1 (0 unknown, inf collision), or None."""
    run_ptr: np.ndarray | None = None
    """(n + 1,) CSR of the swept cells' row runs per primitive."""
    run_a: np.ndarray | None = None
    """(R,) flat offset of each run's first cell."""
    run_b: np.ndarray | None = None
    """(R,) flat offset one past each run's last cell."""
    run_cstart: np.ndarray | None = None
    """(R,) index of each run's first cell in ``cell_flat`` / ``dwell`` (run order)."""
    run_len: np.ndarray | None = None
    """(R,) cells of each run."""
    run_dwell: np.ndarray | None = None
    """(R,) total dwell of each run [s]."""
    row_change: np.ndarray | None = None
    """Row prefix counts of probability changes (p[x] != p[x-1]), flat (mh (mw + 1),)."""
    row_occ: np.ndarray | None = None
    """Row prefix sums of the padded binary layer, flat (mh (mw + 1),)."""
    row_crowd: np.ndarray | None = None
    """Row prefix sums of (probability > 0), flat (mh (mw + 1),)."""
    hkeys: np.ndarray | None = None
    """(2^HASH_BITS,) int64 keys of the hash cache (-1 = empty), when ``cache`` is None."""
    hvals: np.ndarray | None = None
    """(2^HASH_BITS,) float32 crowd costs of the hash cache."""

    def evaluate(self, pos: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """Crowd cost (m,) of edges (position, primitive), inf where they collide.

        All padded layers are flat with one row stride ``mw + 1``, so a map cell offset
        is one integer added to the position's base index."""
        pos = np.asarray(pos, dtype=np.int64)
        prim = np.asarray(prim, dtype=np.int64)
        if pos.size <= SCALAR_EDGES and self.mode == "exposure":
            return np.array([self._evaluate_one(p, k)
                             for p, k in zip(pos.tolist(), prim.tolist(), strict=True)])
        out = np.zeros(pos.shape[0])
        if pos.size == 0:
            return out
        base = self.pos_base[pos]
        box = self.sat[base[:, None] + self.corners[prim]] @ _SAT_SIGN
        need = (box > 0).nonzero()[0]
        if need.size == 0:
            return out
        # exact counts over the swept cells, one row run at a time
        kd = prim[need]
        rs = self.run_ptr[kd]
        rl = self.run_ptr[kd + 1] - rs
        grp = np.repeat(np.arange(need.size), rl)
        idx = np.arange(int(rl.sum())) + np.repeat(rs - (np.cumsum(rl) - rl), rl)
        bg = base[need][grp]
        a = bg + self.run_a[idx]
        b = bg + self.run_b[idx]
        n_occ = np.bincount(grp, weights=self.row_occ[b] - self.row_occ[a], minlength=need.size)
        hit = n_occ > 0
        out[need[hit]] = np.inf
        if self.mode == "thesis":
            assert self.sigma_flat is not None
            ok = (~hit).nonzero()[0]
            bo = base[need[ok]]
            out[need[ok]] = self.prob[bo[:, None] + self.sigma_flat[kd[ok]]].sum(axis=1)
            return out
        n_crowd = np.bincount(grp, weights=self.row_crowd[b] - self.row_crowd[a],
                              minlength=need.size)
        touch = ~hit & (n_crowd > 0)
        if not touch.any():
            return out
        # dwell-weighted probability: a run inside one constant-probability stretch of its
        # row adds p * (its total dwell); only runs crossing a change go cell by cell
        rsel = touch[grp].nonzero()[0]
        g_c, i_c, a_c = grp[rsel], idx[rsel], a[rsel]
        ch = self.row_change[b[rsel]] - self.row_change[a_c + 1]
        val = self.prob[a_c] * self.run_dwell[i_c]
        mixed = (ch > 0).nonzero()[0]
        if mixed.size:
            im = i_c[mixed]
            lens = self.run_len[im]
            g2 = np.repeat(np.arange(mixed.size), lens)
            i2 = np.arange(int(lens.sum())) + np.repeat(self.run_cstart[im] - (np.cumsum(lens)
                                                                                - lens), lens)
            bm = base[need][g_c[mixed]][g2]
            pc = self.prob[bm + self.cell_flat[i2]]
            val[mixed] = np.bincount(g2, weights=self.dwell[i2] * pc, minlength=mixed.size)
        crowd = np.bincount(g_c, weights=val, minlength=need.size)
        sel = touch.nonzero()[0]
        out[need[sel]] = crowd[sel]
        return out

    def _evaluate_one(self, pos: int, k: int) -> float:
        """``evaluate`` of one edge with scalar look-ups (no per-call array overhead)."""
        b = self.pos_base.item(pos)
        sat = self.sat
        c = self.corners[k]
        if sat.item(b + c.item(3)) - sat.item(b + c.item(1)) - sat.item(b + c.item(2)) \
                + sat.item(b + c.item(0)) == 0:
            return 0.0
        r0, r1 = self.run_ptr.item(k), self.run_ptr.item(k + 1)
        ra = self.run_a[r0:r1] + b
        rb = self.run_b[r0:r1] + b
        if (self.row_occ[rb] - self.row_occ[ra]).any():
            return math.inf
        touch = (self.row_crowd[rb] - self.row_crowd[ra]).nonzero()[0]
        if touch.size == 0:
            return 0.0
        ra, rb = ra[touch], rb[touch]
        runs = touch + r0
        mixed = (self.row_change[rb] - self.row_change[ra + 1]) > 0
        total = float((self.prob[ra[~mixed]] * self.run_dwell[runs[~mixed]]).sum())
        for r in runs[mixed].tolist():
            c0 = self.run_cstart.item(r)
            c1 = c0 + self.run_len.item(r)
            total += float((self.dwell[c0:c1] * self.prob[self.cell_flat[c0:c1] + b]).sum())
        return total

    def crowd(self, cidx: np.ndarray) -> np.ndarray:
        """Crowd cost (m,) of edges given by cache index ``pos * n + prim`` (inf = collision)."""
        if self.cache is None:
            if self.hkeys is None or self.hvals is None:
                return self.evaluate(cidx // self.n, cidx % self.n)
            h = ((cidx.astype(np.uint64) * _MULT) >> np.uint64(64 - HASH_BITS)).astype(np.int64)
            hit = self.hkeys[h] == cidx
            out = self.hvals[h].astype(np.float64)
            miss = (~hit).nonzero()[0]
            if miss.size:
                ci = cidx[miss]
                c = self.evaluate(ci // self.n, ci % self.n)
                self.hkeys[h[miss]] = ci
                self.hvals[h[miss]] = c
                out[miss] = c.astype(np.float32)
            return out
        vals = self.cache[cidx]
        unk = (vals == 0).nonzero()[0]
        if unk.size:
            ci = cidx[unk]
            c = self.evaluate(ci // self.n, ci % self.n) + 1.0
            self.cache[ci] = c
            vals[unk] = c
        return vals.astype(np.float64) - 1.0

    def extra(self, cidx: np.ndarray) -> np.ndarray:
        """w_p crowd (m,) of edges, inf where they collide (also when w_p = 0)."""
        c = self.crowd(cidx)
        if self.w_p != 1.0:
            ok = np.isfinite(c)
            c[ok] *= self.w_p
        return c

    def cost(self, cidx: np.ndarray) -> np.ndarray:
        """Edge cost (m,) = primitive cost + w_p crowd (inf = collision)."""
        return self.prim_cost[cidx % self.n] + self.extra(cidx)


def build_edge_model(lat: Lattice, occupancy: np.ndarray, probability: np.ndarray,
                     origin: np.ndarray, resolution: float, table: PrimitiveTable,
                     swept: SweptLike, *, w_p: float, mode: str = "exposure",
                     n_sigma: int = 10, states=None,
                     cache_limit: int = CACHE_LIMIT_BYTES) -> EdgeModel:
    """Pad the layers, flatten the swept cells and prepare the look-ups.

    ``states(k) -> (m, 5)`` (the database's sampled states) is needed in ``thesis`` mode.
    """
    if mode not in ("exposure", "thesis"):
        raise ValueError(f"unknown crowd cost mode {mode!r} (exposure or thesis)")
    ratio, mx0, my0 = map_ratio(lat, origin, resolution)
    occ0 = np.asarray(occupancy, dtype=bool)
    prob0 = np.asarray(probability, dtype=float)
    if occ0.shape != prob0.shape:
        raise ValueError("occupancy and probability layers differ in shape")
    n = table.n
    indptr = np.asarray(swept.indptr, dtype=np.int64)
    cells = np.asarray(swept.cells, dtype=np.int64).reshape(-1, 2)
    dwell = np.asarray(swept.dwell, dtype=float)
    total_dwell = float(dwell.sum())
    if total_dwell > 0:
        dwell = dwell * (float(np.sum(table.duration)) / total_dwell)
    if indptr.shape[0] != n + 1:
        raise ValueError(f"swept cells cover {indptr.shape[0] - 1} primitives, table has {n}")
    grp = np.repeat(np.arange(n), np.diff(indptr))
    bx0 = np.full(n, 0, dtype=np.int64)
    by0 = np.full(n, 0, dtype=np.int64)
    bx1 = np.full(n, 0, dtype=np.int64)
    by1 = np.full(n, 0, dtype=np.int64)
    if cells.shape[0]:
        np.minimum.at(bx0, grp, cells[:, 0])
        np.minimum.at(by0, grp, cells[:, 1])
        np.maximum.at(bx1, grp, cells[:, 0])
        np.maximum.at(by1, grp, cells[:, 1])
    sig = None
    if mode == "thesis":
        if states is None:
            raise ValueError("thesis crowd cost needs the database's sampled states")
        sig = np.zeros((n, n_sigma, 2), dtype=np.int64)
        for k in range(n):
            st = np.asarray(states(k))
            t = st[:, 0]
            tj = t[-1] * np.arange(1, n_sigma + 1) / n_sigma
            x = np.interp(tj, t, st[:, 1])
            y = np.interp(tj, t, st[:, 2])
            sig[k, :, 0] = np.floor(x / resolution + 1e-9)
            sig[k, :, 1] = np.floor(y / resolution + 1e-9)
        bx0 = np.minimum(bx0, sig[:, :, 0].min(axis=1))
        by0 = np.minimum(by0, sig[:, :, 1].min(axis=1))
        bx1 = np.maximum(bx1, sig[:, :, 0].max(axis=1))
        by1 = np.maximum(by1, sig[:, :, 1].max(axis=1))
    reach = int(max(np.abs(bx0).max(initial=0), np.abs(bx1).max(initial=0),
                    np.abs(by0).max(initial=0), np.abs(by1).max(initial=0)))
    # Lattice positions (padding included) must map inside the padded map, and so must
    # every swept cell of an edge started at an in-bounds position.
    span_x = max(mx0 + (lat.nx - 1) * ratio - occ0.shape[1], 0)
    span_y = max(my0 + (lat.ny - 1) * ratio - occ0.shape[0], 0)
    pad = reach + lat.pad * ratio + max(abs(min(mx0, 0)), abs(min(my0, 0)), span_x, span_y) + 2
    occ = np.pad(occ0, pad, constant_values=True)
    prob = np.pad(np.clip(prob0, 0.0, 1.0), pad, constant_values=0.0)
    mh, mw = occ.shape
    w1 = mw + 1
    some = (occ | (prob > 0)).astype(np.int64)
    sat = np.zeros((mh + 1, w1), dtype=np.int64)
    sat[1:, 1:] = some.cumsum(axis=0).cumsum(axis=1)
    row_occ = np.zeros((mh, w1), dtype=np.int32)
    row_occ[:, 1:] = occ.cumsum(axis=1)
    row_crowd = np.zeros((mh, w1), dtype=np.int32)
    row_crowd[:, 1:] = (prob > 0).cumsum(axis=1)
    change = np.zeros((mh, mw), dtype=bool)
    change[:, 1:] = prob[:, 1:] != prob[:, :-1]
    row_change = np.zeros((mh, w1), dtype=np.int32)
    row_change[:, 1:] = change.cumsum(axis=1)
    prob_w = np.zeros((mh, w1))
    prob_w[:, :mw] = prob
    run_ptr, run_y, run_x0, run_x1, order, run_cstart = row_runs(indptr, cells)
    cells, dwell = cells[order], dwell[order]
    run_len = np.diff(np.append(run_cstart, cells.shape[0]))
    run_dwell = np.add.reduceat(dwell, run_cstart) if run_cstart.size else np.zeros(0)
    pos = np.arange(lat.n_pos)
    pi = pos % lat.px - lat.pad
    pj = pos // lat.px - lat.pad
    pos_base = ((pad + my0 + pj * ratio) * w1 + pad + mx0 + pi * ratio).astype(np.int64)
    corners = np.stack([by0 * w1 + bx0, by0 * w1 + bx1 + 1, (by1 + 1) * w1 + bx0,
                        (by1 + 1) * w1 + bx1 + 1], axis=1).astype(np.int64)
    cell_flat = (cells[:, 1] * w1 + cells[:, 0]).astype(np.int32)
    dwell = dwell.astype(np.float32)
    sigma_flat = None if sig is None else sig[:, :, 1] * w1 + sig[:, :, 0]
    size = lat.n_pos * n
    cache = np.zeros(size, dtype=np.float32) if size * 4 <= cache_limit else None
    hkeys = hvals = None
    if cache is None and cache_limit > 0:
        hkeys = np.full(1 << HASH_BITS, -1, dtype=np.int64)
        hvals = np.zeros(1 << HASH_BITS, dtype=np.float32)
    return EdgeModel(
        n=n, prim_cost=np.asarray(table.cost, dtype=float), w_p=float(w_p), mode=mode,
        mw=mw, prob=prob_w.ravel(), sat=sat.ravel(), pos_base=pos_base, corners=corners,
        indptr=indptr, cell_flat=cell_flat, dwell=dwell, sigma_flat=sigma_flat, cache=cache,
        hkeys=hkeys, hvals=hvals, run_ptr=run_ptr, run_a=(run_y * w1 + run_x0).astype(np.int64),
        run_b=(run_y * w1 + run_x1 + 1).astype(np.int64), run_cstart=run_cstart,
        run_len=run_len, run_dwell=run_dwell,
        row_change=row_change.ravel(), row_occ=row_occ.ravel(), row_crowd=row_crowd.ravel())


def row_runs(indptr: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, ...]:
    """Row runs of each primitive's swept cells: run_ptr (n+1,), y, x0, x1 (R,), the order
    that sorts the cells by (primitive, row, column) and each run's first sorted cell."""
    n = indptr.shape[0] - 1
    grp = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    if cells.shape[0] == 0:
        z = np.zeros(0, dtype=np.int64)
        return np.zeros(n + 1, dtype=np.int64), z, z, z, z, z
    x, y = cells[:, 0], cells[:, 1]
    span = int(max(np.abs(x).max(), np.abs(y).max())) * 2 + 3
    key = (grp * span + (y + span // 2)) * span + (x + span // 2)
    order = np.arange(key.shape[0])
    if np.any(np.diff(key) < 0):
        order = np.argsort(key, kind="stable")
        grp, x, y, key = grp[order], x[order], y[order], key[order]
    new = np.ones(key.shape[0], dtype=bool)
    new[1:] = np.diff(key) != 1   # same primitive and row, next column: same run
    starts = new.nonzero()[0]
    ends = np.append(starts[1:], key.shape[0]) - 1
    run_ptr = np.zeros(n + 1, dtype=np.int64)
    run_ptr[1:] = np.cumsum(np.bincount(grp[starts], minlength=n))
    return run_ptr, y[starts], x[starts], x[ends], order, starts
