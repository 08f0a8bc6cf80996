"""A uniform-grid spatial index of wall pieces and edges (issue 16: big maps cost no
more per step).

Each item (an MPC wall piece, a lidar wall edge) is listed in every cell of side
``cell`` [m] its bounding box meets; cells are stored row-major in CSR form, so the
items of a box of cells are one contiguous slice per row. :meth:`BoxIndex.query`
returns, sorted and without repeats, every item whose bounding box meets the query
box: a superset of the items within a distance ``r`` of a point (box ``p +- r``), so a
caller that then applies its exact test picks exactly what it would from all items,
in the same (index) order.

:func:`index_for` builds one index per item array and keeps it while the array lives
(weak reference), so callers holding the same walls for a whole run build it once.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

#: Cell side [m] of the index (about the MPC's wall range / 4 and a room's size / 10).
CELL = 1.0


@dataclass(frozen=True)
class BoxIndex:
    """Items by grid cell (CSR)."""

    origin: np.ndarray
    """Lower-left corner (2,) [m] of cell (0, 0)."""
    cell: float
    """Cell side [m]."""
    nx: int
    ny: int
    start: np.ndarray
    """(ny nx + 1,) int64: items of cell (ix, iy) are ``items[start[k]:start[k+1]]``,
    ``k = iy nx + ix``."""
    items: np.ndarray
    """(L,) int64 item ids, by cell."""
    lo: np.ndarray
    """(N, 2) [m] lower corners of the items' bounding boxes."""
    hi: np.ndarray
    """(N, 2) [m] upper corners."""

    def query(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Sorted ids (int64) of the items whose bounding box meets [lo, hi] (2,) [m]."""
        c0 = np.floor((np.asarray(lo, float) - self.origin) / self.cell).astype(np.int64)
        c1 = np.floor((np.asarray(hi, float) - self.origin) / self.cell).astype(np.int64)
        ix0, iy0 = max(int(c0[0]), 0), max(int(c0[1]), 0)
        ix1, iy1 = min(int(c1[0]), self.nx - 1), min(int(c1[1]), self.ny - 1)
        if ix1 < ix0 or iy1 < iy0:
            return np.zeros(0, dtype=np.int64)
        parts = [self.items[self.start[iy * self.nx + ix0]:self.start[iy * self.nx + ix1 + 1]]
                 for iy in range(iy0, iy1 + 1)]
        ids = np.unique(np.concatenate(parts))
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        b0, b1 = self.lo[ids], self.hi[ids]
        keep = ((b1[:, 0] >= lo[0]) & (b1[:, 1] >= lo[1]) & (b0[:, 0] <= hi[0])
                & (b0[:, 1] <= hi[1]))
        return ids[keep]


def build_index(lo: np.ndarray, hi: np.ndarray, cell: float = CELL) -> BoxIndex:
    """Index of items with bounding boxes lo, hi (N, 2) [m]."""
    lo = np.asarray(lo, float).reshape(-1, 2)
    hi = np.asarray(hi, float).reshape(-1, 2)
    n = len(lo)
    if n == 0:
        return BoxIndex(np.zeros(2), cell, 1, 1, np.zeros(2, np.int64), np.zeros(0, np.int64),
                        lo, hi)
    origin = lo.min(axis=0)
    span = hi.max(axis=0) - origin
    nx, ny = (int(math.floor(s / cell)) + 1 for s in span)
    c0 = np.floor((lo - origin) / cell).astype(np.int64)
    c1 = np.minimum(np.floor((hi - origin) / cell).astype(np.int64), [nx - 1, ny - 1])
    wx, wy = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
    count = wx * wy
    ids = np.repeat(np.arange(n), count)
    k = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    cx = c0[ids, 0] + k % wx[ids]
    cy = c0[ids, 1] + k // wx[ids]
    key = cy * nx + cx
    order = np.argsort(key, kind="stable")
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(np.bincount(key, minlength=nx * ny), out=start[1:])
    return BoxIndex(origin, float(cell), nx, ny, start, ids[order].astype(np.int64), lo, hi)


_CACHE: dict[int, tuple[weakref.ref, BoxIndex]] = {}


def index_for(points: np.ndarray, cell: float = CELL) -> BoxIndex:
    """Index of the items ``points`` (N, V, 2) [m] (pieces or segments: bounding box of
    each item's V points), built once per array object while it lives."""
    key = id(points)
    hit = _CACHE.get(key)
    if hit is not None and hit[0]() is points and hit[1].cell == cell:
        return hit[1]
    pts = np.asarray(points, float)
    index = build_index(pts.min(axis=1), pts.max(axis=1), cell)
    for k in [k for k, (ref, _) in _CACHE.items() if ref() is None]:
        del _CACHE[k]
    _CACHE[key] = (weakref.ref(points), index)
    return index


def near(points: np.ndarray, point: np.ndarray, radius: float) -> np.ndarray:
    """Sorted ids of the items of ``points`` (N, V, 2) whose bounding box meets the box
    ``point +- radius``: all items within ``radius`` [m] of ``point`` (2,) among others."""
    p = np.asarray(point, float)
    return index_for(points).query(p - radius, p + radius)


__all__ = ["CELL", "BoxIndex", "build_index", "index_for", "near", "polygons_containing_box",
           "walls_meeting_box"]


_POLY_CACHE: dict[int, tuple[object, np.ndarray, np.ndarray, np.ndarray]] = {}


def _polygon_boxes(walls: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounding boxes lo, hi (n, 2) [m] of the polygons of ``walls`` and which have 3 or
    more vertices (n,), worked out once per ``walls`` tuple object (the last few kept)."""
    hit = _POLY_CACHE.get(id(walls))
    if hit is None or hit[0] is not walls:
        lo = np.full((len(walls), 2), np.inf)
        hi = np.full((len(walls), 2), -np.inf)
        ok = np.zeros(len(walls), dtype=bool)
        for i, w in enumerate(walls):
            p = np.asarray(w, float).reshape(-1, 2)
            if len(p):
                lo[i], hi[i], ok[i] = p.min(axis=0), p.max(axis=0), len(p) >= 3
        if len(_POLY_CACHE) >= 8:
            _POLY_CACHE.pop(next(iter(_POLY_CACHE)))
        hit = _POLY_CACHE[id(walls)] = (walls, lo, hi, ok)
    return hit[1], hit[2], hit[3]


def polygons_containing_box(walls: tuple[np.ndarray, ...], point: np.ndarray) -> np.ndarray:
    """Indices (ascending) of the polygons (3 or more vertices) of ``walls`` whose bounding
    box holds ``point`` (2,) [m]: the only ones that can contain it."""
    lo, hi, ok = _polygon_boxes(walls)
    x, y = float(point[0]), float(point[1])
    return np.flatnonzero(ok & (lo[:, 0] <= x) & (hi[:, 0] >= x) & (lo[:, 1] <= y)
                          & (hi[:, 1] >= y))


def walls_meeting_box(walls: tuple[np.ndarray, ...], lo: np.ndarray, hi: np.ndarray
                      ) -> np.ndarray:
    """Indices (ascending) of the walls (polygons or segments) whose bounding box meets
    the box [lo, hi] (2,) [m]: the only ones that can touch a shape inside it."""
    blo, bhi, _ = _polygon_boxes(walls)
    return np.flatnonzero((blo[:, 0] <= hi[0]) & (bhi[:, 0] >= lo[0]) & (blo[:, 1] <= hi[1])
                          & (bhi[:, 1] >= lo[1]))
