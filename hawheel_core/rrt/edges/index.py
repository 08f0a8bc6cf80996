"""The primitive index of the lattice edges (see the package docstring, "Index")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hawheel_core.primitives.types import PrimitiveTable
from hawheel_core.rrt.lattice import Lattice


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
    flat: tuple | None = None
    """The same as CSR arrays (the lists are views of them): in_ptr (HS + 1,), in_cost,
    in_sdelta, in_cdelta, in_prim, out_ptr, out_cost, out_sdelta, out_prim. Pointers,
    out_sdelta and out_prim int64, costs float64; in_sdelta, in_cdelta and in_prim int32
    when every state index and every cache index ``pos n + prim`` fit in int32 (so
    ``state - sdelta`` and ``pos n + cdelta`` cannot overflow even in int32 arithmetic),
    else int64."""


def _index_dtype(limit: int):
    """int32 when every value, and every sum of a valid index with one, is below
    ``limit`` < 2^31 - 1 (``index + delta`` stays a valid index), else int64."""
    return np.int32 if limit < np.iinfo(np.int32).max else np.int64


def build_index(lat: Lattice, table: PrimitiveTable) -> PrimitiveIndex:
    """Group the primitives by end and by start (heading, speed), sorted by cost."""
    S, HS, n = lat.n_speed, lat.hs, table.n
    dpos = table.dy.astype(np.int64) * lat.px + table.dx.astype(np.int64)
    gs = table.start_heading.astype(np.int32) * S + table.start_speed
    ge = table.end_heading.astype(np.int32) * S + table.end_speed
    cost = np.asarray(table.cost, dtype=float)
    in_order = np.lexsort((cost, ge))
    out_order = np.lexsort((cost, gs))
    in_ptr = np.searchsorted(ge[in_order], np.arange(HS + 1)).astype(np.int64)
    out_ptr = np.searchsorted(gs[out_order], np.arange(HS + 1)).astype(np.int64)
    s_type = _index_dtype(lat.n_states)
    c_type = _index_dtype(lat.n_pos * n)
    k_type = c_type   # ids enter ``pos n + prim`` sums with Python ints too

    def sdelta(order: np.ndarray) -> np.ndarray:   # state index end - start
        d = dpos[order] * HS + ge[order] - gs[order]
        return d.astype(s_type, copy=False)

    def cdelta(order: np.ndarray) -> np.ndarray:   # cache index minus end position * n
        return (order - dpos[order] * n).astype(c_type, copy=False)

    # the out lists stay int64: the exact search indexes numpy arrays with them (an int32
    # index array is cast on every use)
    flat = (in_ptr, cost[in_order], sdelta(in_order), cdelta(in_order),
            in_order.astype(k_type), out_ptr, cost[out_order],
            sdelta(out_order).astype(np.int64), out_order.astype(np.int64))

    def split(ptr, arr):   # per group views of the flat (group-sorted) array
        return [arr[ptr[g]:ptr[g + 1]] for g in range(HS)]
    return PrimitiveIndex(
        in_prim=split(in_ptr, flat[4]), in_cost=split(in_ptr, flat[1]),
        in_sdelta=split(in_ptr, flat[2]), in_cdelta=split(in_ptr, flat[3]),
        out_prim=split(out_ptr, flat[8]), out_cost=split(out_ptr, flat[6]),
        out_sdelta=split(out_ptr, flat[7]), flat=flat)
