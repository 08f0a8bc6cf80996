"""The map-independent run geometry of the lattice edges (package docstring, "Memory"):
the representatives' swept cells as base column runs, their bounding boxes and dwell,
computed once per (table, swept cells) and kept on disk under ``HAWHEEL_CACHE``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from hawheel_core.primitives.types import PrimitiveTable

#: Cells per chunk of ``row_runs`` (bounded temporaries when the run geometry is built).
RUN_CHUNK = 1 << 20


class SweptLike(Protocol):
    indptr: np.ndarray
    cells: np.ndarray
    dwell: np.ndarray


def _swept_reps(swept, n: int) -> tuple[np.ndarray, ...]:
    """(rep_indptr, rep_cells, rep_dwell, table_rep, table_sym) of ``SweptCells`` or of a
    plain full-table CSR (each primitive its own representative)."""
    if hasattr(swept, "rep_indptr") and hasattr(swept, "table_rep"):
        return (np.asarray(swept.rep_indptr, np.int64), np.asarray(swept.rep_cells),
                np.asarray(swept.rep_dwell), np.asarray(swept.table_rep, np.int64),
                np.asarray(swept.table_sym, np.int64))
    indptr = np.asarray(swept.indptr, np.int64)
    if indptr.shape[0] != n + 1:
        raise ValueError(f"swept cells cover {indptr.shape[0] - 1} primitives, table has {n}")
    return (indptr, np.asarray(swept.cells), np.asarray(swept.dwell),
            np.arange(n, dtype=np.int64), np.zeros(n, dtype=np.int64))


def transform_cells(cells: np.ndarray, sym: np.ndarray | int) -> np.ndarray:
    """Cell offsets (k, 2) int64 mapped by symmetry element(s) ``sym`` (scalar or (k,)):
    mirror (x, y) -> (x, -y - 1) when sym >= 4, then sym % 4 quarter turns
    (x, y) -> (-y - 1, x) (exact for cells whose lower-left corner is the origin)."""
    x = cells[:, 0].astype(np.int64)
    y = cells[:, 1].astype(np.int64)
    sym = np.broadcast_to(np.asarray(sym, dtype=np.int64), x.shape)
    y = np.where(sym >= 4, -y - 1, y)
    r = sym % 4
    x, y = np.where(r == 1, -y - 1, np.where(r == 2, -x - 1, np.where(r == 3, y, x))), \
        np.where(r == 1, x, np.where(r == 2, -y - 1, np.where(r == 3, -x - 1, y)))
    return np.stack([x, y], axis=1)


@dataclass(frozen=True)
class RunGeometry:
    """The map-independent part of an edge model: runs, bounding boxes, normalisation."""

    trep: np.ndarray
    tsym: np.ndarray
    run_ptr: np.ndarray
    run_dwell: np.ndarray
    run_cstart: np.ndarray
    """(Q + 1,) int32 first cell of each run in ``cell_dwell``, then the cell count."""
    run_base: np.ndarray
    """(Q, 3) int16 x, first y, last y of each base (column) run; a symmetry element's
    runs follow by ``sym_runs`` (8 x smaller than storing all eight, SPEC 5 memory)."""
    bbox: np.ndarray
    """(n, 4) int16 (int32 if they do not fit) x0, y0, x1, y1 of each table primitive's
    cells."""
    reach: int
    sigma: np.ndarray | None
    cell_dwell: np.ndarray
    """(K_r,) float32 raw dwell of each representative cell in run order (the swept
    cells' own array when the runs keep its order)."""
    dwell_scale: float
    """1 / m: the normalisation of the dwell."""
    path: Path | None = None
    """Where it is kept on disk (None: memory only)."""

    @property
    def run_len(self) -> np.ndarray:
        """(Q,) int32 number of cells of each run (derived, not kept)."""
        return np.diff(self.run_cstart).astype(np.int32)

    @functools.cached_property
    def run_sym(self) -> np.ndarray:
        """(8, Q, 3) int16 per symmetry element: line coordinate, first, last cell along
        it (computed on first access, one element at a time, then kept)."""
        out = np.empty((8, self.run_base.shape[0], 3), dtype=np.int16)
        for sy in range(8):
            out[sy] = sym_runs(self.run_base, sy)
        return out


def sym_runs(run_base: np.ndarray, sy: int) -> np.ndarray:
    """(Q, 3) int64 runs of symmetry element ``sy`` from the base column runs (x, y0, y1):
    row runs (y fixed; line y, first and last x) for odd quarter turns, column runs (x
    fixed; line x, first and last y) for even ones."""
    p0 = transform_cells(run_base[:, [0, 1]], sy)
    p1 = transform_cells(run_base[:, [0, 2]], sy)
    line, along = (1, 0) if sy % 2 == 1 else (0, 1)
    return np.stack([p0[:, line], np.minimum(p0[:, along], p1[:, along]),
                     np.maximum(p0[:, along], p1[:, along])], axis=1)


#: RunGeometry per (swept, table, mode, n_sigma, resolution) object ids; holds the keyed
#: objects so the ids stay valid. A few entries only (one per database in practice).
_GEOMETRY: dict[tuple, tuple] = {}
_GEOMETRY_MAX = 4
#: Version of the on-disk run geometry (bump when its layout or meaning changes).
GEOMETRY_VERSION = 3  # 3: base runs only (was the runs of all 8 symmetry elements)
#: Arrays of a RunGeometry stored on disk (the cell dwell comes from the swept cells).
_STORED = ("trep", "tsym", "run_ptr", "run_dwell", "run_cstart", "run_base", "bbox")


def run_geometry(table: PrimitiveTable, swept: SweptLike, *, mode: str = "exposure",
                 n_sigma: int = 10, states=None, resolution: float = 0.1,
                 cache_dir: Path | None | bool = None) -> RunGeometry:
    """``RunGeometry`` of (table, swept): computed once per process for the same objects
    and persisted on disk (``cache_dir``, default ``HAWHEEL_CACHE`` or ~/.cache/hawheel;
    ``False`` = memory only), keyed by a digest of the swept cells, the table and the
    mode, so a new process loads it instead of rebuilding it."""
    key = (id(table), id(swept), mode, int(n_sigma) if mode == "thesis" else 0,
           float(resolution) if mode == "thesis" else 0.0)
    hit = _GEOMETRY.get(key)
    if hit is not None and hit[0] is table and hit[1] is swept:
        return hit[2]
    path = None if cache_dir is False else _geometry_path(
        table, swept, mode, n_sigma, resolution, cache_dir)
    geo = _load_geometry(path, table, swept) if path is not None else None
    if geo is None:
        geo, order = _build_geometry(table, swept, mode=mode, n_sigma=n_sigma, states=states,
                                     resolution=resolution)
        if path is not None:
            _save_geometry(path, geo, order)
    if path is not None:
        geo = dataclasses.replace(geo, path=path)
    if len(_GEOMETRY) >= _GEOMETRY_MAX:
        _GEOMETRY.pop(next(iter(_GEOMETRY)))
    _GEOMETRY[key] = (table, swept, geo)
    return geo


def _geometry_path(table: PrimitiveTable, swept: SweptLike, mode: str, n_sigma: int,
                   resolution: float, cache_dir: Path | None | bool) -> Path:
    from hawheel_core.primitives.database import CACHE

    h = hashlib.blake2b(digest_size=16)
    h.update(f"v{GEOMETRY_VERSION}|{mode}|{int(n_sigma) if mode == 'thesis' else 0}|"
             f"{float(resolution) if mode == 'thesis' else 0.0:.9g}|{table.n}".encode())
    key = getattr(swept, "key", "")
    if key:  # ``SweptCells.key`` identifies the cells: no need to read them
        h.update(f"swept {key}".encode())
    for arr in (*(() if key else _swept_reps(swept, table.n)), table.duration, table.dx,
                table.dy, table.start_heading, table.end_heading):
        a = np.ascontiguousarray(arr)
        h.update(str((a.shape, a.dtype.str)).encode())
        h.update(a.data)
    base = CACHE if cache_dir is None or cache_dir is True else Path(cache_dir)
    return base / f"runs-{h.hexdigest()}.npz"


def _save_geometry(path: Path, geo: RunGeometry, order: np.ndarray | None) -> None:
    from hawheel_core.primitives.database import write_npz

    arrays = {name: getattr(geo, name) for name in _STORED}
    arrays.update(bbox=geo.bbox.astype(np.int16), trep=geo.trep.astype(np.int32),
                  run_cstart=geo.run_cstart[:-1].astype(np.int32))
    arrays["reach"] = np.array(geo.reach)
    arrays["order"] = np.zeros(0, np.int64) if order is None else order
    if geo.sigma is not None:
        arrays["sigma"] = geo.sigma
    with contextlib.suppress(OSError):
        write_npz(path, arrays)


def _load_geometry(path: Path, table: PrimitiveTable, swept: SweptLike) -> RunGeometry | None:
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {name: z[name] for name in z.files}
        cell_dwell, scale = _dwell_and_scale(table, swept)
        order = d["order"]
        if order.size:
            cell_dwell = cell_dwell[order]
        run_cstart = np.append(d["run_cstart"], cell_dwell.shape[0]).astype(np.int32)
        return RunGeometry(
            trep=d["trep"].astype(np.int32, copy=False),
            tsym=d["tsym"].astype(np.int8, copy=False),
            run_ptr=d["run_ptr"].astype(np.int64, copy=False), run_dwell=d["run_dwell"],
            run_cstart=run_cstart, run_base=d["run_base"], bbox=_small(d["bbox"]),
            reach=int(d["reach"].reshape(-1)[0]),
            sigma=d.get("sigma"), cell_dwell=cell_dwell, dwell_scale=scale)
    except Exception:  # a damaged or foreign file: rebuild (and overwrite it)
        return None


def _dwell_and_scale(table: PrimitiveTable, swept: SweptLike) -> tuple[np.ndarray, float]:
    """(raw float32 representative dwell, m^-1 = sum duration / sum dwell), the sums over
    the whole table, each primitive counted through its representative."""
    rip, _, rdwell, trep, _ = _swept_reps(swept, table.n)
    rdwell = np.asarray(rdwell, dtype=np.float32)
    R = rip.shape[0] - 1
    rep_total = getattr(swept, "rep_total", None)  # SweptCells: without reading the dwell
    if rep_total is None:
        rep_total = np.add.reduceat(rdwell, rip[:-1], dtype=np.float64) if rdwell.size \
            else np.zeros(R)
        rep_total[np.diff(rip) == 0] = 0.0
    total_dwell = float(rep_total[trep].sum())
    scale = float(np.sum(table.duration)) / total_dwell if total_dwell > 0 else 1.0
    return rdwell, scale


def _build_geometry(table: PrimitiveTable, swept: SweptLike, *, mode: str, n_sigma: int,
                    states, resolution: float) -> tuple[RunGeometry, np.ndarray | None]:
    """(geometry, the cell order of the runs or None when the stored order is kept)."""
    n = table.n
    rip, rcells, _, trep, tsym = _swept_reps(swept, n)
    R = rip.shape[0] - 1
    rcells = rcells.reshape(-1, 2)   # int16 as stored (row_runs widens per chunk)
    cell_dwell, scale = _dwell_and_scale(table, swept)
    # mapped cache files (SweptCells): their pages are dropped after each pass over them,
    # so the cells (35 MB on the wheelchair DB) and the dwell (35 MB) are never resident
    # together
    release = getattr(swept, "release_pages", None) or (lambda: None)
    # runs of the representatives, cells in run order
    # base runs are column runs (x fixed): the footprint module lists cells by (x, y)
    run_ptr, run_x, run_y0, run_y1, order, run_cstart = row_runs(rip, rcells[:, ::-1],
                                                                 release=release)
    identity = order.size == 0 or bool(np.all(order == np.arange(order.size)))
    if not identity:
        rcells, cell_dwell = rcells[order], cell_dwell[order]
    release()
    run_dwell = np.add.reduceat(cell_dwell, run_cstart, dtype=np.float64) * scale \
        if run_cstart.size else np.zeros(0)
    release()
    rb = _rep_boxes(rip, rcells)
    release()
    sig = None
    if mode == "thesis":
        sig = _sigma_cells(R, trep, tsym, n_sigma, states, resolution)
        rb[:, 0] = np.minimum(rb[:, 0], sig[:, :, 0].min(axis=1))
        rb[:, 1] = np.minimum(rb[:, 1], sig[:, :, 1].min(axis=1))
        rb[:, 2] = np.maximum(rb[:, 2], sig[:, :, 0].max(axis=1))
        rb[:, 3] = np.maximum(rb[:, 3], sig[:, :, 1].max(axis=1))
    lo = transform_cells(rb[trep][:, [0, 1]], tsym)
    hi = transform_cells(rb[trep][:, [2, 3]], tsym)
    bbox = _small(np.stack([np.minimum(lo[:, 0], hi[:, 0]), np.minimum(lo[:, 1], hi[:, 1]),
                            np.maximum(lo[:, 0], hi[:, 0]), np.maximum(lo[:, 1], hi[:, 1])],
                           axis=1))
    reach = int(max(np.abs(rb).max(initial=0), 0)) + 1
    run_base = np.stack([run_x, run_y0, run_y1], axis=1).astype(np.int16)
    if not np.array_equal(np.diff(np.append(run_cstart, rcells.shape[0])),
                          run_base[:, 2].astype(np.int64) - run_base[:, 1] + 1):
        raise AssertionError("a base run is not one stretch of consecutive cells")
    geo = RunGeometry(cell_dwell=cell_dwell, dwell_scale=scale, trep=trep.astype(np.int32),
                      tsym=tsym.astype(np.int8), run_ptr=run_ptr, run_dwell=run_dwell,
                      run_cstart=np.append(run_cstart, rcells.shape[0]).astype(np.int32),
                      run_base=run_base, bbox=bbox, reach=reach, sigma=sig)
    return geo, None if identity else order


def _rep_boxes(rip: np.ndarray, rcells: np.ndarray) -> np.ndarray:
    """(R, 4) int64 cell bounding box (x0, y0, x1, y1) of each representative's swept
    cells (zeros for one without cells)."""
    rb = np.zeros((rip.shape[0] - 1, 4), dtype=np.int64)
    nonempty = np.diff(rip) > 0
    if rcells.shape[0]:
        st = rip[:-1][nonempty]
        for col, (fn, c) in enumerate(((np.minimum, 0), (np.minimum, 1), (np.maximum, 0),
                                       (np.maximum, 1))):
            rb[nonempty, col] = fn.reduceat(rcells[:, c], st)
    return rb


def _sigma_cells(R: int, trep: np.ndarray, tsym: np.ndarray, n_sigma: int, states,
                 resolution: float) -> np.ndarray:
    """(R, n_sigma, 2) int32 cells of the thesis crowd cost's sample points: ``n_sigma``
    equal time steps along each representative's sampled states (from a table primitive
    that is its own representative)."""
    if states is None:
        raise ValueError("thesis crowd cost needs the database's sampled states")
    first = np.full(R, -1, dtype=np.int64)
    own = np.flatnonzero(tsym == 0)
    first[trep[own[::-1]]] = own[::-1]
    sig = np.zeros((R, n_sigma, 2), dtype=np.int32)
    for r in np.flatnonzero(first >= 0):
        st = np.asarray(states(int(first[r])))
        t = st[:, 0]
        tj = t[-1] * np.arange(1, n_sigma + 1) / n_sigma
        sig[r, :, 0] = np.floor(np.interp(tj, t, st[:, 1]) / resolution + 1e-9)
        sig[r, :, 1] = np.floor(np.interp(tj, t, st[:, 2]) / resolution + 1e-9)
    return sig


def _small(a: np.ndarray) -> np.ndarray:
    """Integer array as int16 when its values fit, else int32."""
    a = np.asarray(a)
    if a.size == 0 or (int(a.min()) >= -32768 and int(a.max()) <= 32767):
        return a.astype(np.int16, copy=False)
    return a.astype(np.int32, copy=False)


def row_runs(indptr: np.ndarray, cells: np.ndarray,
             release: Callable[[], None] | None = None) -> tuple[np.ndarray, ...]:
    """Row runs of each primitive's swept cells: run_ptr (n+1,), y, x0, x1 (R,), the order
    that sorts the cells by (primitive, row, column) (empty when they already are sorted)
    and each run's first sorted cell.

    Computed over chunks of whole primitives of about ``RUN_CHUNK`` cells (a run never
    spans two primitives, and the sort key orders primitives first), so the int64
    temporaries stay bounded; ``release()`` (if given) is called after each chunk (the
    swept cells' ``release_pages``: a mapped file's pages then never pile up)."""
    n = indptr.shape[0] - 1
    K = cells.shape[0]
    if K == 0:
        z = np.zeros(0, dtype=np.int64)
        return np.zeros(n + 1, dtype=np.int64), z, z, z, z, z
    x, y = cells[:, 0], cells[:, 1]
    span = int(max(-int(x.min()), int(x.max()), -int(y.min()), int(y.max()))) * 2 + 3
    counts = np.zeros(n, dtype=np.int64)
    parts: list[tuple[np.ndarray, ...]] = []
    order = np.zeros(0, dtype=np.int64)
    p0 = 0
    while p0 < n:
        c0 = int(indptr[p0])
        p1 = max(int(np.searchsorted(indptr, c0 + RUN_CHUNK, side="right")) - 1, p0 + 1)
        p1 = min(p1, n)
        c1 = int(indptr[p1])
        if c1 > c0:
            grp = np.repeat(np.arange(p0, p1, dtype=np.int64), np.diff(indptr[p0:p1 + 1]))
            cx, cy = x[c0:c1], y[c0:c1]
            key = (grp * span + (cy.astype(np.int64) + span // 2)) * span \
                + (cx.astype(np.int64) + span // 2)
            if np.any(np.diff(key) < 0):
                o = np.argsort(key, kind="stable")
                grp, cx, cy, key = grp[o], cx[o], cy[o], key[o]
                if order.size == 0:
                    order = np.arange(K, dtype=np.int64)
                order[c0:c1] = o + c0
            new = np.ones(key.shape[0], dtype=bool)
            new[1:] = np.diff(key) != 1   # same primitive and row, next column: same run
            starts = new.nonzero()[0]
            ends = np.append(starts[1:], key.shape[0]) - 1
            counts[p0:p1] = np.bincount(grp[starts] - p0, minlength=p1 - p0)
            parts.append((cy[starts], cx[starts], cx[ends], starts + c0))
            if release is not None:
                release()
        p0 = p1
    run_ptr = np.zeros(n + 1, dtype=np.int64)
    run_ptr[1:] = np.cumsum(counts)
    ry, rx0, rx1, rstart = (np.concatenate([p[i] for p in parts]) for i in range(4))
    return run_ptr, ry, rx0, rx1, order, rstart
