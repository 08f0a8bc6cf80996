"""The edge model: collision and crowd cost of lattice edges (package docstring: the
maths, the look-ups and the caches)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hawheel_core.primitives.types import PrimitiveTable
from hawheel_core.rrt.edgekernel import EdgeKern, evaluate_edges, extra_cached, extra_hashed
from hawheel_core.rrt.edgekernel import _one as edge_one
from hawheel_core.rrt.edges.geometry import (
    RunGeometry,
    SweptLike,
    _small,
    run_geometry,
    transform_cells,
)
from hawheel_core.rrt.lattice import Lattice, map_ratio

#: Default ceiling [bytes] of the lazily committed dense edge cache.
CACHE_LIMIT_BYTES = 1 << 29
#: Batches of at most this many edges are evaluated one by one with scalar look-ups.
SCALAR_EDGES = 4
#: Larger batches are evaluated in chunks of this many edges (bounded temporaries).
EVAL_CHUNK = 8192
#: log2 of the entries of the (4-way) hash cache used when the dense one is too big.
HASH_BITS = 20
_MULT = np.uint64(0x9E3779B97F4A7C15)
_MULT_INT = 0x9E3779B97F4A7C15
_MASK64 = (1 << 64) - 1
#: Summed-area table corners (x0 y0, x1 y0, x0 y1, x1 y1) -> box sum.
_SAT_SIGN = np.array([1, -1, -1, 1], dtype=np.int64)
#: Symmetry elements whose runs keep the base cell order (ascending along the run).
_SYM_ASC = np.array([1, 0, 0, 1, 0, 1, 1, 0], dtype=bool)


@dataclass
class EdgeModel:
    """Workspace answering collision and crowd cost of edges (position, primitive)."""

    n: int
    prim_cost: np.ndarray
    """(n,) primitive costs."""
    w_p: float
    mode: str
    sat: np.ndarray
    """Summed-area table of occupied cells, flat ((mh + 1) (mw + 1),) int32."""
    sat_crowd: np.ndarray
    """Summed-area table of crowded cells (p > 0), same layout."""
    pos_sat: np.ndarray
    """(n_pos,) flat SAT index (stride mw + 1) of each lattice position's start cell."""
    pos_base: np.ndarray
    """(n_pos, 2) base index of each lattice position in row space and column space."""
    corners: np.ndarray
    """(n, 4) int16 (int32 when they do not fit) SAT offsets of each primitive's bounding
    box corners."""
    rep: np.ndarray
    """(n,) representative of each primitive."""
    sym: np.ndarray
    """(n,) symmetry element of each primitive."""
    run_ptr: np.ndarray
    """(R + 1,) CSR of the row runs of each representative."""
    symtab: np.ndarray
    """(8, 2) int64 per symmetry element s: the signed line stride ``(-1)^[s & 2]
    (mh + 1 if s even else mw + 1)`` and 1 if its runs keep the base cell order
    (ascending), else 0. Element s puts base run q = (x, y0, y1) (``run_base``) at
    ``sym_base[s] + stride x + (y0 if ascending else -y1)`` in its line space (+ the
    position's base), one past its end ``y1 - y0 + 1`` cells further (``_run_starts``)."""
    sym_base: np.ndarray
    """(8,) int64 the constant part of the run offsets of each symmetry element."""
    run_dwell: np.ndarray
    """(Q,) total dwell of each run [s] (normalised, see the module docstring)."""
    run_cstart: np.ndarray
    """(Q,) int32 first cell of each run in ``cells`` / ``dwell`` (a view of the
    geometry's (Q + 1,) array, whose last entry is the number of cells)."""
    occ: np.ndarray
    """Row-space then column-space prefix counts of occupied cells, flat."""
    crowded: np.ndarray
    """Same for cells with p > 0."""
    change: np.ndarray
    """Same for probability changes (p differs from the previous cell of the row/column)."""
    prob: np.ndarray
    """Row-space then column-space probability layer, flat."""
    w1: int
    """Row stride of row space (mw + 1)."""
    sigma: np.ndarray | None
    """(R, n_sigma, 2) int32 cells of the thesis-mode samples of each representative."""
    cache: np.ndarray | None
    """(n_pos n,) float32 lazily filled crowd + 1 (0 unknown, inf collision), or None."""
    hkeys: np.ndarray | None = None
    """(2^HASH_BITS,) int32 (int64 for huge key spaces) keys of the hash cache (-1 = empty),
    when ``cache`` is None: buckets of 4 slots (``edgekernel``'s docstring)."""
    hvals: np.ndarray | None = None
    """(2^HASH_BITS,) float32 crowd costs of the hash cache."""
    cell_dwell: np.ndarray | None = None
    """(K_r,) float32 raw dwell of each representative cell, in run order."""
    dwell_scale: float = 1.0
    """Normalisation 1 / m applied to ``cell_dwell`` (see the module docstring)."""
    change_pos: np.ndarray | None = None
    """Sorted flat (like ``prob``) indices c where the probability differs from c - 1."""
    n_evaluated: int = 0
    """Edges evaluated so far (cache misses), for benchmarks."""
    run_base: np.ndarray | None = None
    """(Q, 3) int16 ``RunGeometry.run_base``: the base column runs (x, y0, y1) in cell
    offsets (the run look-ups above, and ``bounds``)."""
    kern: EdgeKern | None = None
    """``exposure`` mode: the arrays of the compiled path (``edgekernel.EdgeKern``);
    None = the numpy path only."""
    compiled: bool = True
    """Use the compiled path when there is one (False: the numpy reference path)."""
    geometry: RunGeometry | None = None
    """The run geometry the model was built from (its ``path``: where map-independent
    data derived from it can be kept, e.g. ``bounds``' tiles)."""

    def evaluate(self, pos: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """Crowd cost (m,) of edges (position, primitive), inf where they collide (the
        compiled kernel in ``exposure`` mode, else ``evaluate_numpy``)."""
        if self.kern is None or not self.compiled:
            return self.evaluate_numpy(pos, prim)
        pos = np.ascontiguousarray(pos, dtype=np.int64)
        prim = np.ascontiguousarray(prim, dtype=np.int64)
        out = np.empty(pos.shape[0])
        evaluate_edges(pos, prim, out, self.kern)
        self.n_evaluated += pos.size
        return out

    def evaluate_numpy(self, pos: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """Crowd cost (m,) of edges (position, primitive), inf where they collide.

        Two summed-area tables answer per edge whether its bounding box holds an
        occupied cell and whether it holds a crowded one: the run-by-run collision test
        only runs where the first does, the crowd sum only for the collision-free edges
        where the second does."""
        pos = np.asarray(pos, dtype=np.int64)
        prim = np.asarray(prim, dtype=np.int64)
        if pos.size <= EVAL_CHUNK:
            self.n_evaluated += pos.size
        if pos.size <= SCALAR_EDGES and self.mode == "exposure":
            return np.array([self._evaluate_one(p, k)
                             for p, k in zip(pos.tolist(), prim.tolist(), strict=True)])
        if pos.size > EVAL_CHUNK:  # bounded temporaries (~26 runs an edge)
            return np.concatenate([self.evaluate_numpy(pos[i:i + EVAL_CHUNK],
                                                 prim[i:i + EVAL_CHUNK])
                                   for i in range(0, pos.size, EVAL_CHUNK)])
        out = np.zeros(pos.shape[0])
        if pos.size == 0:
            return out
        corner = self.pos_sat[pos][:, None] + self.corners[prim]
        box_occ = self.sat[corner] @ _SAT_SIGN
        need = (box_occ > 0).nonzero()[0]
        if need.size:
            grp, idx, a, b, _ = self._runs(pos[need], prim[need])
            hit = np.bincount(grp, weights=self.occ[b] - self.occ[a], minlength=need.size) > 0
            out[need[hit]] = np.inf
        box_crowd = self.sat_crowd[corner] @ _SAT_SIGN
        need = ((box_crowd > 0) & (out == 0)).nonzero()[0]
        if need.size == 0:
            return out
        if self.mode == "thesis":
            out[need] = self._thesis(pos[need], prim[need])
            return out
        grp, idx, a, b, sd = self._runs(pos[need], prim[need])
        rsel = (self.crowded[b] - self.crowded[a]).nonzero()[0]
        g_c, i_c, a_c, b_c = grp[rsel], idx[rsel], a[rsel], b[rsel]
        val = self.prob[a_c] * self.run_dwell[i_c]
        mixed = ((self.change[b_c - 1] - self.change[a_c]) > 0).nonzero()[0]
        if mixed.size:
            val[mixed] = self._cells_sum(a_c[mixed], b_c[mixed], sd[g_c[mixed]],
                                         i_c[mixed])
        out[need] = np.bincount(g_c, weights=val, minlength=need.size)
        return out

    def _runs(self, pos: np.ndarray, prim: np.ndarray) -> tuple[np.ndarray, ...]:
        """The runs of edges (pos, prim): (edge of each run, run id, flat start, flat
        one-past-end in its line space, symmetry element of each edge)."""
        rd = self.rep[prim]
        sd = self.sym[prim].astype(np.int64)
        base = self.pos_base[pos, 1 - (sd & 1)]
        rs = self.run_ptr[rd]
        rl = self.run_ptr[rd + 1] - rs
        grp = np.repeat(np.arange(pos.size), rl)
        idx = np.arange(int(rl.sum())) + np.repeat(rs - (np.cumsum(rl) - rl), rl)
        a = base[grp] + self._run_starts(sd[grp], idx)
        return grp, idx, a, a + self._run_len(idx), sd

    def _run_len(self, q: np.ndarray) -> np.ndarray:
        """Number of cells (int64) of runs q: y1 - y0 + 1 of the base run."""
        assert self.run_base is not None
        return self.run_base[q, 2].astype(np.int64) - self.run_base[q, 1] + 1

    def _run_starts(self, s: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Start offsets (int64) of runs q under symmetry elements s in their line space
        (row space for odd s, column space after it for even s): ``base0 + line stride +
        first`` with line x or -x - 1 (s & 2) and first y0 or -y1 - 1 (descending s)."""
        assert self.run_base is not None
        rb = self.run_base[q].astype(np.int64)
        st = self.symtab[s]
        y = np.where(st[:, 1] == 1, rb[:, 1], -rb[:, 2])
        return self.sym_base[s] + st[:, 0] * rb[:, 0] + y

    def _cells_sum(self, a: np.ndarray, b: np.ndarray, sym: np.ndarray,
                   runs: np.ndarray) -> np.ndarray:
        """sum dwell p over the cells of ``runs`` (flat run-space span a .. b - 1, symmetry
        element ``sym``; cell i of a run lies at a + i (ascending symmetry) or b - 1 - i),
        without a loop: with D(x) the run's dwell over the flat cells [a, x) and W its
        total, ``sum = p(a) W + sum over changes a < c < b of (p(c) - p(c - 1)) (W - D(c))``;
        D(c) is the dwell of the run's first c - a cells (ascending) or W minus that of
        its first b - c cells (descending), summed from the raw cell dwell."""
        assert self.cell_dwell is not None and self.change_pos is not None
        prob, cp = self.prob, self.change_pos
        cs = self.run_cstart[runs]
        W = self.run_dwell[runs]
        total = prob[a] * W
        lo = cp.searchsorted(a, "right")
        cnt = cp.searchsorted(b - 1, "right") - lo
        r = np.repeat(np.arange(runs.size), cnt)
        c = cp[np.arange(r.size) + np.repeat(lo - (np.cumsum(cnt) - cnt), cnt)]
        asc = _SYM_ASC[sym[r]]
        j = np.where(asc, c - a[r], b[r] - c)          # >= 1 cells
        starts = np.cumsum(j) - j
        cells = np.arange(int(j.sum())) + np.repeat(cs[r] - starts, j)
        pre = np.add.reduceat(self.cell_dwell[cells], starts, dtype=np.float64) \
            * self.dwell_scale if r.size else np.zeros(0)
        Wr = W[r]
        beyond = np.where(asc, Wr - pre, pre)           # W - D(c)
        total += np.bincount(r, weights=(prob[c] - prob[c - 1]) * beyond, minlength=runs.size)
        return total

    def _thesis(self, pos: np.ndarray, prim: np.ndarray) -> np.ndarray:
        assert self.sigma is not None
        pts = self.sigma[self.rep[prim]]                         # (m, n_sigma, 2)
        m, q = pts.shape[0], pts.shape[1]
        sy = np.repeat(self.sym[prim].astype(np.int64), q)
        xy = transform_cells(pts.reshape(-1, 2), sy).reshape(m, q, 2)
        flat = self.pos_base[pos, 0][:, None] + xy[:, :, 1] * self.w1 + xy[:, :, 0]
        return self.prob[flat].sum(axis=1)

    def _evaluate_one(self, pos: int, k: int) -> float:
        """``evaluate`` of one edge (the kernel, or scalar look-ups)."""
        if self.kern is not None and self.compiled:
            return float(edge_one(pos, k, self.kern))
        b = self.pos_sat.item(pos)
        c = self.corners[k]
        c0, c1, c2, c3 = c.item(0), c.item(1), c.item(2), c.item(3)
        sat, satc = self.sat, self.sat_crowd
        occ_box = sat.item(b + c3) - sat.item(b + c1) - sat.item(b + c2) + sat.item(b + c0)
        crowd_box = satc.item(b + c3) - satc.item(b + c1) - satc.item(b + c2) \
            + satc.item(b + c0)
        if occ_box == 0 and crowd_box == 0:
            return 0.0
        r = self.rep.item(k)
        sy = self.sym.item(k)
        r0, r1 = self.run_ptr.item(r), self.run_ptr.item(r + 1)
        base = self.pos_base.item(pos, 1 - (sy & 1))
        ra = self._run_starts(np.full(r1 - r0, sy), np.arange(r0, r1)) + base
        rb = ra + self._run_len(np.arange(r0, r1))
        if occ_box and (self.occ[rb] - self.occ[ra]).any():
            return math.inf
        if crowd_box == 0:
            return 0.0
        touch = (self.crowded[rb] - self.crowded[ra]).nonzero()[0]
        if touch.size == 0:
            return 0.0
        ra, rb = ra[touch], rb[touch]
        runs = touch + r0
        mixed = (self.change[rb - 1] - self.change[ra]) > 0
        total = float((self.prob[ra[~mixed]] * self.run_dwell[runs[~mixed]]).sum())
        if mixed.any():
            mr = runs[mixed]
            total += float(self._cells_sum(ra[mixed], rb[mixed], np.full(mr.size, sy),
                                           mr).sum())
        return total

    def clear_cache(self) -> None:
        """Forget every cached edge (benchmarks: each run pays its own evaluations)."""
        if self.cache is not None:
            self.cache[:] = 0.0
        if self.hkeys is not None:
            self.hkeys[:] = -1

    def crowd(self, cidx: np.ndarray) -> np.ndarray:
        """Crowd cost (m,) of edges given by cache index ``pos * n + prim`` (inf = collision)."""
        if self.cache is None:
            if self.hkeys is None or self.hvals is None:
                return self.evaluate(cidx // self.n, cidx % self.n)
            h = ((cidx.astype(np.uint64) * _MULT) >> np.uint64(64 - HASH_BITS)).astype(np.int64)
            slots = (h - (h & 3))[:, None] + np.arange(4)
            keys = self.hkeys[slots]
            hit = keys == cidx[:, None]
            way = hit.argmax(axis=1)
            found = hit.any(axis=1)
            out = self.hvals[slots[np.arange(h.size), way]].astype(np.float64)
            miss = (~found).nonzero()[0]
            if miss.size:
                ci = cidx[miss]
                c = self.evaluate(ci // self.n, ci % self.n)
                empty = keys[miss] == -1     # the first empty slot, else slot h
                slot = np.where(empty.any(axis=1), slots[miss, empty.argmax(axis=1)], h[miss])
                self.hkeys[slot] = ci
                self.hvals[slot] = c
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

    def extra_one(self, c: int) -> float:
        """``extra`` of one edge (cache index c) with scalar look-ups; same values."""
        if self.mode != "exposure":
            return float(self.extra(np.array([c], dtype=np.int64))[0])
        if self.cache is not None:
            v = self.cache.item(c)
            if v == 0.0:
                self.n_evaluated += 1
                v = float(np.float32(self._evaluate_one(c // self.n, c % self.n) + 1.0))
                self.cache[c] = v
            crowd = v - 1.0
        elif self.hkeys is not None and self.hvals is not None:
            h = ((c * _MULT_INT) & _MASK64) >> (64 - HASH_BITS)
            slot = -1
            for j in range(h - (h & 3), h - (h & 3) + 4):
                kj = self.hkeys.item(j)
                if kj == c:
                    slot = j
                    break
                if kj == -1:
                    break
            if slot >= 0:
                crowd = float(self.hvals.item(slot))
            else:
                self.n_evaluated += 1
                crowd = float(np.float32(self._evaluate_one(c // self.n, c % self.n)))
                slot = j if kj == -1 else h
                self.hkeys[slot] = c
                self.hvals[slot] = crowd
        else:
            self.n_evaluated += 1
            crowd = self._evaluate_one(c // self.n, c % self.n)
        return crowd * self.w_p if crowd != math.inf else math.inf

    def extra(self, cidx: np.ndarray) -> np.ndarray:
        """w_p crowd (m,) of edges, inf where they collide (also when w_p = 0)."""
        if self.kern is not None and self.compiled:
            out = np.empty(cidx.shape[0])
            ci = np.ascontiguousarray(cidx, dtype=np.int64)
            if self.cache is not None:
                self.n_evaluated += extra_cached(ci, self.n, self.w_p, self.cache, out,
                                                 self.kern)
                return out
            if self.hkeys is not None and self.hvals is not None:
                self.n_evaluated += extra_hashed(ci, self.n, self.w_p, self.hkeys,
                                                 self.hvals, 64 - HASH_BITS, out, self.kern)
                return out
        c = self.crowd(cidx)
        if self.w_p != 1.0:
            ok = np.isfinite(c)
            c[ok] *= self.w_p
        return c

    def cost(self, cidx: np.ndarray) -> np.ndarray:
        """Edge cost (m,) = primitive cost + w_p crowd (inf = collision)."""
        return self.prim_cost[cidx % self.n] + self.extra(cidx)


def _padded_layers(lat: Lattice, occ0: np.ndarray, prob0: np.ndarray, reach: int,
                   ratio: int, mx0: int, my0: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The layers padded (occupied outside, probability clipped to [0, 1]) so that every
    primitive from every lattice position stays on the grid; and the pad [cells]."""
    span_x = max(mx0 + (lat.nx - 1) * ratio - occ0.shape[1], 0)
    span_y = max(my0 + (lat.ny - 1) * ratio - occ0.shape[0], 0)
    pad = reach + lat.pad * ratio + max(abs(min(mx0, 0)), abs(min(my0, 0)), span_x, span_y) + 2
    occ = np.pad(occ0, pad, constant_values=True)
    prob = np.pad(np.clip(prob0, 0.0, 1.0), pad, constant_values=0.0)
    return occ, prob, pad


def _summed_area(layer: np.ndarray) -> np.ndarray:
    """Summed-area table (h + 1, w + 1) of a boolean layer, int32 counts."""
    mh, mw = layer.shape
    sat = np.zeros((mh + 1, mw + 1), dtype=np.int32)
    sat[1:, 1:] = layer.cumsum(axis=0, dtype=np.int32).cumsum(axis=1, dtype=np.int32)
    return sat


def _spaces(layer: np.ndarray, dtype) -> np.ndarray:
    """Row-space (mh, w1) then column-space (mw, h1) prefix sums of ``layer``, flat."""
    mh, mw = layer.shape
    row = np.zeros((mh, mw + 1), dtype=dtype)
    row[:, 1:] = layer.cumsum(axis=1)
    col = np.zeros((mw, mh + 1), dtype=dtype)
    col[:, 1:] = layer.T.cumsum(axis=1)
    return np.concatenate([row.ravel(), col.ravel()])


def _probability_spaces(prob: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Changes of probability along rows and columns (prefix-summed, row then column
    space) and the probability itself in both spaces, flat."""
    mh, mw = prob.shape
    chg_row = np.zeros((mh, mw), dtype=bool)
    chg_row[:, 1:] = prob[:, 1:] != prob[:, :-1]
    chg_col = np.zeros((mh, mw), dtype=bool)
    chg_col[1:, :] = prob[1:, :] != prob[:-1, :]
    change = np.concatenate([_shifted(chg_row, mw + 1), _shifted(chg_col.T, mh + 1)])
    prob_sp = np.concatenate([np.pad(prob, ((0, 0), (0, 1))).ravel(),
                              np.pad(prob.T, ((0, 0), (0, 1))).ravel()])
    return change, prob_sp


def _symmetry_offsets(w1: int, h1: int, n_row: int) -> tuple[np.ndarray, np.ndarray]:
    """Per symmetry element the signed line stride and ascending flag (``symtab``) and
    the constant part of a run's start (``sym_base``): row space for odd quarter turns,
    column space for even ones, from the base runs (x, y0, y1)."""
    symtab = np.array([[(-1 if sy & 2 else 1) * (w1 if sy % 2 == 1 else h1),
                        int(_SYM_ASC[sy])] for sy in range(8)], dtype=np.int64)
    sym_base = np.array([(0 if sy % 2 == 1 else n_row) - (0 if sy & 2 == 0 else
                         (w1 if sy % 2 == 1 else h1)) - (0 if _SYM_ASC[sy] else 1)
                         for sy in range(8)], dtype=np.int64)
    return symtab, sym_base


def _position_cells(lat: Lattice, pad: int, mx0: int, my0: int, ratio: int, w1: int,
                    h1: int) -> tuple[np.ndarray, np.ndarray]:
    """Per lattice position its start cell in the summed-area table and its base in row
    and column space."""
    pos = np.arange(lat.n_pos)
    pi = pos % lat.px - lat.pad
    pj = pos // lat.px - lat.pad
    cx = (pad + mx0 + pi * ratio).astype(np.int64)
    cy = (pad + my0 + pj * ratio).astype(np.int64)
    return cy * w1 + cx, np.stack([cy * w1 + cx, cx * h1 + cy], axis=1)


def _edge_caches(size: int, cache_limit: int) -> tuple:
    """The dense float32 edge cache when it fits in ``cache_limit`` bytes, else the hash
    cache's keys and values (none with a limit of 0)."""
    cache = np.zeros(size, dtype=np.float32) if size * 4 <= cache_limit else None
    hkeys = hvals = None
    if cache is None and cache_limit > 0:
        key_type = np.int32 if size < (1 << 31) else np.int64
        hkeys = np.full(1 << HASH_BITS, -1, dtype=key_type)
        hvals = np.zeros(1 << HASH_BITS, dtype=np.float32)
    return cache, hkeys, hvals


def build_edge_model(lat: Lattice, occupancy: np.ndarray, probability: np.ndarray,
                     origin: np.ndarray, resolution: float, table: PrimitiveTable,
                     swept: SweptLike, *, w_p: float, mode: str = "exposure",
                     n_sigma: int = 10, states=None,
                     cache_limit: int = CACHE_LIMIT_BYTES, beat=None) -> EdgeModel:
    """Pad the layers, encode the representatives' swept cells as runs, prepare look-ups.

    ``states(k) -> (m, 5)`` (the database's sampled states) is needed in ``thesis`` mode.
    The map-independent runs (``run_geometry``) are computed once per (table, swept).
    ``beat()`` is called after each step (progress without a fraction).
    """
    tick = beat if beat is not None else _no_beat
    if mode not in ("exposure", "thesis"):
        raise ValueError(f"unknown crowd cost mode {mode!r} (exposure or thesis)")
    ratio, mx0, my0 = map_ratio(lat, origin, resolution)
    occ0 = np.asarray(occupancy, dtype=bool)
    prob0 = np.asarray(probability, dtype=float)
    if occ0.shape != prob0.shape:
        raise ValueError("occupancy and probability layers differ in shape")
    n = table.n
    geo = run_geometry(table, swept, mode=mode, n_sigma=n_sigma, states=states,
                       resolution=resolution)
    tick()
    bx0, by0, bx1, by1 = (geo.bbox[:, i].astype(np.int64) for i in range(4))
    occ, prob, pad = _padded_layers(lat, occ0, prob0, geo.reach, ratio, mx0, my0)
    mh, mw = occ.shape
    w1, h1 = mw + 1, mh + 1
    tick()
    change, prob_sp = _probability_spaces(prob)
    tick()
    symtab, sym_base = _symmetry_offsets(w1, h1, mh * w1)
    # the geometry's run_cstart has a sentinel (the cell count); the model keeps a view
    # without it
    cstart = geo.run_cstart
    pos_sat, pos_base = _position_cells(lat, pad, mx0, my0, ratio, w1, h1)
    corners = _small(np.stack([by0 * w1 + bx0, by0 * w1 + bx1 + 1, (by1 + 1) * w1 + bx0,
                               (by1 + 1) * w1 + bx1 + 1], axis=1))
    cache, hkeys, hvals = _edge_caches(lat.n_pos * n, cache_limit)
    occ_sp = _spaces(occ, np.int32)
    tick()
    crowded_sp = _spaces(prob > 0, np.int32)
    tick()
    model = EdgeModel(
        n=n, prim_cost=np.asarray(table.cost, dtype=float), w_p=float(w_p), mode=mode,
        sat=_summed_area(occ).ravel(), sat_crowd=_summed_area(prob > 0).ravel(),
        pos_sat=pos_sat, pos_base=pos_base, corners=corners,
        rep=geo.trep, sym=geo.tsym, run_ptr=geo.run_ptr, symtab=symtab, sym_base=sym_base,
        run_dwell=geo.run_dwell, run_cstart=cstart[:-1],
        occ=occ_sp, crowded=crowded_sp, change=change, prob=prob_sp, w1=w1,
        sigma=geo.sigma, cache=cache, hkeys=hkeys, hvals=hvals, cell_dwell=geo.cell_dwell,
        dwell_scale=geo.dwell_scale, run_base=geo.run_base, geometry=geo,
        change_pos=np.flatnonzero(prob_sp[1:] != prob_sp[:-1]).astype(np.int64) + 1)
    tick()
    if mode == "exposure" and geo.cell_dwell is not None:
        model.kern = EdgeKern(
            model.pos_sat, model.corners, model.sat, model.sat_crowd, model.rep, model.sym,
            model.run_ptr, geo.run_base,
            (model.pos_base[:, 1 - (np.arange(8) & 1)] + sym_base).astype(np.int32),
            model.occ, model.crowded, model.change, model.prob, model.run_dwell, cstart,
            np.ascontiguousarray(geo.cell_dwell), float(geo.dwell_scale), symtab)
        tick()
        warm_kernels(model, tick)
    return model


def _no_beat() -> None:
    pass


def warm_kernels(model: EdgeModel, beat=_no_beat) -> None:
    """Compile (or load from numba's cache) the edge kernels for this model's array
    types, outside any timed search: empty calls, no edge is evaluated; ``beat()``
    after each kernel."""
    if model.kern is None:
        return
    z = np.zeros(0, dtype=np.int64)
    evaluate_edges(z, z, np.zeros(0), model.kern)
    beat()
    extra_cached(z, model.n, model.w_p, np.zeros(1, dtype=np.float32), np.zeros(0),
                 model.kern)
    beat()
    if model.hkeys is not None and model.hvals is not None:
        extra_hashed(z, model.n, model.w_p, model.hkeys, model.hvals, 64 - HASH_BITS,
                     np.zeros(0), model.kern)
        beat()
    edge_one(0, 0, model.kern)   # pure read of position 0's padding: a valid look-up
    beat()
    from hawheel_core.rrt.treekernel import warm

    warm(model.kern, np.int32 if model.hkeys is None else model.hkeys.dtype)


def _shifted(chg: np.ndarray, stride: int) -> np.ndarray:
    """Flat (lines, stride) counts c with c[i] = changes at cells 1..i of the line, so the
    cells a .. b - 1 of a run hold a change inside iff c[b - 1] - c[a] > 0."""
    lines, length = chg.shape
    out = np.zeros((lines, stride), dtype=np.int32)
    out[:, :length] = chg.cumsum(axis=1)
    out[:, length:] = out[:, length - 1:length]
    return out.ravel()
