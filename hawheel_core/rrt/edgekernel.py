"""Compiled (numba) edge evaluation, ``exposure`` mode: collision and crowd cost per edge.

The look-ups of ``edges.EdgeModel.evaluate`` (layout in ``rrt.edges``), one edge at a
time: summed-area box tests for occupied and crowded cells, then per column run of the
primitive's representative (mapped by its symmetry element) an occupied-cell count
(collision: inf) and the crowd sum (``p W_q`` for a run of constant probability, else
cell by cell; equal to the numpy path to rounding, ~1e-15 relative).
``crowd_dense`` / ``crowd_hashed`` look an edge up in the dense float32 cache
(``crowd + 1``; 0 unknown, inf collision) or the 4-way set-associative hash cache and
evaluate it on a miss; ``extra_cached`` / ``extra_hashed`` return ``w_p crowd`` for a
batch as ``EdgeModel.extra`` does. A hit returns exactly what evaluating again would,
so the cache's size and policy change the number of evaluations, never a result.

Details: ``docs/internals.md`` (Compiled edge evaluation).
"""

from __future__ import annotations

import math
import sys
from typing import NamedTuple

import numpy as np

from hawheel_core.jit import njit


class EdgeKern(NamedTuple):
    """The edge model's arrays for the compiled kernels (``EdgeModel.kern``; layout in
    the module docstring and ``edges.EdgeModel``), passed as one argument ``ek``."""

    pos_sat: np.ndarray
    """(n_pos,) int64 flat SAT index of each lattice position's start cell."""
    corners: np.ndarray
    """(n, 4) int64 SAT offsets of each primitive's bounding-box corners."""
    sat: np.ndarray
    """Summed-area table of the occupied cells (flat)."""
    sat_crowd: np.ndarray
    """Summed-area table of the crowded cells (probability > 0, flat)."""
    rep: np.ndarray
    """(n,) representative of each primitive."""
    sym: np.ndarray
    """(n,) symmetry element of each primitive."""
    run_ptr: np.ndarray
    """(R + 1,) first base run of each representative."""
    run_base: np.ndarray
    """(Q, 3) int16 base column runs (x, y0, y1)."""
    pos_base: np.ndarray
    """(n_pos, 8) int32 start of each position in the line space of each element."""
    occ: np.ndarray
    """Prefix counts of occupied cells along the line spaces."""
    crowded: np.ndarray
    """Prefix counts of crowded cells along the line spaces."""
    change: np.ndarray
    """Prefix counts of probability changes along the line spaces."""
    prob: np.ndarray
    """Probability of each cell in the line spaces."""
    run_dwell: np.ndarray
    """(Q,) normalised dwell of each base run."""
    run_cstart: np.ndarray
    """(Q + 1,) first raw cell dwell of each base run."""
    cell_dwell: np.ndarray
    """(K_r,) float32 raw dwell of each representative cell, in run order."""
    scale: float
    """Normalisation of ``cell_dwell``."""
    symtab: np.ndarray
    """(8, 2) line stride and ascending flag of each symmetry element."""


def _skip_numba_blas_probe() -> None:
    """Let numba's first compile or cache load not import scipy.linalg (~20 MB RSS).

    numba's CPU target imports ``numba.np.arraymath`` then, which probes for a BLAS by
    importing ``scipy.linalg`` only to choose the inner product of ``np.convolve`` /
    ``np.correlate`` (none of our kernels calls them). This imports that module once
    with the probe answering "no BLAS" (it then uses its own loop there); numba's linear
    algebra (``np.dot``, ``@``) still imports scipy itself when a kernel using it is
    compiled. Nothing is done when the module is already loaded."""
    if "numba.np.arraymath" in sys.modules:
        return
    try:
        import numba.np.linalg as linalg
    except ImportError:   # pragma: no cover - another numba layout
        return
    probe = getattr(linalg, "ensure_blas", None)
    if probe is None:   # pragma: no cover
        return

    def no_blas() -> None:
        raise ImportError("BLAS probe skipped (hawheel_core.rrt.edgekernel)")

    linalg.ensure_blas = no_blas
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        linalg.ensure_blas = probe


_skip_numba_blas_probe()


@njit(cache=True)
def _one(p, k, ek):
    """Crowd cost of edge (position p, primitive k), inf on collision (``ek``: EdgeKern)."""
    b = ek.pos_sat[p]
    c0 = b + ek.corners[k, 0]
    c1 = b + ek.corners[k, 1]
    c2 = b + ek.corners[k, 2]
    c3 = b + ek.corners[k, 3]
    occ_box = ek.sat[c3] - ek.sat[c1] - ek.sat[c2] + ek.sat[c0]
    crowd_box = ek.sat_crowd[c3] - ek.sat_crowd[c1] - ek.sat_crowd[c2] + ek.sat_crowd[c0]
    if occ_box == 0 and crowd_box == 0:
        return 0.0
    r = ek.rep[k]
    s = ek.sym[k]
    r0 = ek.run_ptr[r]
    r1 = ek.run_ptr[r + 1]
    base = ek.pos_base[p, s]
    stride = ek.symtab[s, 0]
    up = ek.symtab[s, 1] != 0
    if occ_box > 0:
        for q in range(r0, r1):
            y0 = np.int64(ek.run_base[q, 1])
            y1 = np.int64(ek.run_base[q, 2])
            a = base + stride * np.int64(ek.run_base[q, 0]) + (y0 if up else -y1)
            if ek.occ[a + y1 - y0 + 1] - ek.occ[a] > 0:
                return math.inf
    if crowd_box == 0:
        return 0.0
    total = 0.0
    for q in range(r0, r1):
        y0 = np.int64(ek.run_base[q, 1])
        y1 = np.int64(ek.run_base[q, 2])
        a = base + stride * np.int64(ek.run_base[q, 0]) + (y0 if up else -y1)
        m = y1 - y0 + 1
        e = a + m
        if ek.crowded[e] - ek.crowded[a] == 0:
            continue
        if ek.change[e - 1] - ek.change[a] == 0:
            total += ek.prob[a] * ek.run_dwell[q]
        else:
            cs = ek.run_cstart[q]
            acc = 0.0
            for i in range(m):
                f = a + i if up else e - 1 - i
                acc += np.float64(ek.cell_dwell[cs + i]) * ek.prob[f]
            total += acc * ek.scale
    return total


@njit(cache=True)
def evaluate_edges(pos, prim, out, ek):
    """out[i] = crowd cost of edge (pos[i], prim[i]), inf on collision."""
    for i in range(pos.shape[0]):
        out[i] = _one(pos[i], prim[i], ek)


@njit(cache=True, inline="always")
def crowd_dense(c, n, cache, ek):
    """(crowd cost of edge c = pos n + prim, inf on collision; 1 if it was evaluated now)
    through the dense float32 cache (crowd + 1, 0 = unknown)."""
    v = cache[c]
    if v != 0.0:
        return np.float64(v) - 1.0, 0
    v = np.float32(_one(c // n, c % n, ek) + 1.0)
    cache[c] = v
    return np.float64(v) - 1.0, 1


@njit(cache=True, inline="always")
def crowd_hashed(c, n, hkeys, hvals, shift, ek):
    """``crowd_dense`` through the 4-way hash cache (``shift`` = 64 - its bits; see the
    module docstring)."""
    h = np.int64((np.uint64(c) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(shift))
    b = h - (h & 3)
    slot = h
    for j in range(4):
        kj = hkeys[b + j]
        if kj == c:
            return np.float64(hvals[b + j]), 0
        if kj == -1:
            slot = b + j
            break
    v = np.float32(_one(c // n, c % n, ek))
    hkeys[slot] = c
    hvals[slot] = v
    return np.float64(v), 1


@njit(cache=True)
def extra_cached(cidx, n, w_p, cache, out, ek):
    """out[i] = w_p crowd of edge cidx[i] = pos n + prim (inf on collision) through the
    dense cache; returns the number of edges evaluated."""
    misses = 0
    for i in range(cidx.shape[0]):
        crowd, m = crowd_dense(cidx[i], n, cache, ek)
        misses += m
        out[i] = crowd * w_p if crowd != math.inf else math.inf
    return misses


@njit(cache=True)
def extra_hashed(cidx, n, w_p, hkeys, hvals, shift, out, ek):
    """``extra_cached`` through the hash cache (``shift`` = 64 - its bits)."""
    misses = 0
    for i in range(cidx.shape[0]):
        crowd, m = crowd_hashed(cidx[i], n, hkeys, hvals, shift, ek)
        misses += m
        out[i] = crowd * w_p if crowd != math.inf else math.inf
    return misses


@njit(cache=True)
def square_dwell(rep, sym, ex, ey, r, run_ptr, run_base, run_cstart, cell_dwell, scale,
                 d_start, d_end):
    """Per primitive k: its normalised dwell in the cells of the square S = [-r, r)^2
    around its start point that are not in the square E of the same size around its
    end point (``ex[k], ey[k]`` cells away), and in E (``bounds``' crowd floor).

    The cells come from the representative's base column runs ``run_base`` (x, first y,
    last y; cell i of run q is (x, y0 + i), dwell ``cell_dwell[run_cstart[q] + i]``),
    each mapped by k's symmetry element as ``edges.transform_cells`` does: mirror
    y -> -y - 1 when s >= 4, then s mod 4 quarter turns (x, y) -> (-y - 1, x)."""
    for k in range(rep.shape[0]):
        rr = rep[k]
        s = sym[k]
        mirror = s >= 4
        turns = s & 3
        xe, ye = ex[k], ey[k]
        a = 0.0
        e = 0.0
        for q in range(run_ptr[rr], run_ptr[rr + 1]):
            bx = np.int64(run_base[q, 0])
            y0 = np.int64(run_base[q, 1])
            cs = run_cstart[q]
            for i in range(np.int64(run_base[q, 2]) - y0 + 1):
                by = y0 + i
                if mirror:
                    by = -by - 1
                if turns == 0:
                    x, y = bx, by
                elif turns == 1:
                    x, y = -by - 1, bx
                elif turns == 2:
                    x, y = -bx - 1, -by - 1
                else:
                    x, y = by, -bx - 1
                in_e = xe - r <= x < xe + r and ye - r <= y < ye + r
                if in_e:
                    e += cell_dwell[cs + i]
                elif -r <= x < r and -r <= y < r:
                    a += cell_dwell[cs + i]
        d_start[k] = a * scale
        d_end[k] = e * scale
