"""Map cells swept by the oriented footprint along each primitive (SPEC 5, thesis 5.4.2).

For a map resolution dividing the lattice cell, the cells of every representative
primitive are computed once, conservatively: the primitive is sampled exactly at a step
where no point of the footprint moves more than ``res / 4``, and each footprint grown
by half that is rasterised exactly, so no touched cell is missed (``sweep.py`` does it
in batches; ``reference_rep_cells`` is its oracle). Cells are offsets from the start
lattice point's cell, with their ``dwell`` [s] under the footprint; the table's other
primitives map their representative's cells by quarter turns and the mirror, exactly.
Cached per (database, resolution, footprint) under ``~/.cache/hawheel/`` as ``.npy``
files mapped read-only; entries are only replaced by renaming a new file onto the name.

Details: ``docs/internals.md`` (Swept cells).
"""

from __future__ import annotations

import functools
import hashlib
import math
import mmap
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hawheel_core.fileio import atomic_writer
from hawheel_core.params import VehicleParams
from hawheel_core.primitives import grid as pg
from hawheel_core.primitives._malloc import trim
from hawheel_core.primitives.database import CACHE, SOLVED, PrimitiveDatabase

#: 2: strips clipped to the edges that meet them (version 1 rasterised every pose's
#: axis-aligned bounding box, more cells); batched computation.
FOOTPRINT_VERSION = 2
#: On-disk layout of the swept-cells cache: 2 = one uncompressed ``.npy`` per array
#: (indptr, cells, dwell, total), memory-mapped on load (1 was one compressed ``.npz``).
CACHE_LAYOUT = 2
#: The arrays of a cache entry, ``swept-<key>.<name>.npy``.
_CACHE_ARRAYS = ("indptr", "cells", "dwell", "total")


@dataclass(frozen=True)
class SweptCells:
    """Swept cells of the representatives, mapped to any table primitive on demand.

    The lean data are the representatives' CSR (``rep_*``) and the table's ``rep`` /
    ``sym``: ``of(i)`` and ``gather(idx)`` map cells at lookup (SPEC 5 memory rule).
    ``indptr`` / ``cells`` / ``dwell`` are the full-table CSR, expanded on first access
    (about 8 bytes per cell: the wheelchair database at 0.1 m is ~69 M cells, 0.55 GB,
    against 8.7 M for its representatives; prefer ``of`` / ``gather`` or work on those).
    """

    resolution: float
    """Map cell [m]."""
    rep_indptr: np.ndarray
    """(R + 1,) int64 CSR over the database's representatives (``db.reps``)."""
    rep_cells: np.ndarray
    """(K_r, 2) int16 map-cell offsets (ix, iy) from the start lattice point's cell."""
    rep_dwell: np.ndarray
    """(K_r,) float32 seconds each cell spends under the footprint."""
    table_rep: np.ndarray
    """(n,) representative of each table primitive (``db.table.rep``)."""
    table_sym: np.ndarray
    """(n,) symmetry element of each table primitive (``db.table.sym``)."""
    key: str = ""
    """Content key: equal non-empty keys mean equal cells (database checksum, resolution,
    footprint, ``FOOTPRINT_VERSION``); lets consumers key caches without hashing cells."""
    rep_total: np.ndarray | None = None
    """(R,) float64 total dwell [s] of each representative (``rep_dwell_totals``)."""
    maps: tuple = field(default=(), repr=False, compare=False)
    """The read-only file mappings behind ``rep_cells`` / ``rep_dwell`` (cached cells)."""

    def release_pages(self) -> None:
        """Drop the mapped cache pages from this process's memory (Linux ``MADV_DONTNEED``
        on the read-only mappings; the arrays stay valid and read them back on demand).
        Called once the edge model holds what it needs (``rrt/problem.py``)."""
        if not hasattr(mmap, "MADV_DONTNEED"):
            return
        for m in self.maps:
            m.madvise(mmap.MADV_DONTNEED)

    @property
    def n(self) -> int:
        """Number of table primitives."""
        return int(self.table_rep.shape[0])

    def counts(self) -> np.ndarray:
        """(n,) number of swept cells of each table primitive."""
        return (self.rep_indptr[1:] - self.rep_indptr[:-1])[self.table_rep]

    def of(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(cells (k, 2) int32, dwell (k,)) of table primitive i."""
        r = int(self.table_rep[i])
        a, b = int(self.rep_indptr[r]), int(self.rep_indptr[r + 1])
        return transform_cells(self.rep_cells[a:b], int(self.table_sym[i])), self.rep_dwell[a:b]

    def gather(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CSR (indptr (k+1,), cells (K, 2) int16, dwell (K,)) of table primitives idx."""
        idx = np.asarray(idx, dtype=np.int64)
        reps = self.table_rep[idx]
        cnt = self.rep_indptr[reps + 1] - self.rep_indptr[reps]
        indptr = np.concatenate(([0], np.cumsum(cnt))).astype(np.int64)
        K = int(indptr[-1])
        cells = np.empty((K, 2), dtype=np.int16)
        dwell = np.empty(K, dtype=np.float32)
        block = 8192  # primitives per block: bounded temporaries
        for a in range(0, len(idx), block):
            b = min(a + block, len(idx))
            k0, k1 = int(indptr[a]), int(indptr[b])
            loc = np.repeat(np.arange(a, b), cnt[a:b])
            src = self.rep_indptr[reps[loc]] + (np.arange(k0, k1) - indptr[loc])
            cells[k0:k1] = transform_cells(self.rep_cells[src], self.table_sym[idx[loc]])
            dwell[k0:k1] = self.rep_dwell[src]
        return indptr, cells, dwell

    @functools.cached_property
    def _full(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.gather(np.arange(self.n))

    @property
    def indptr(self) -> np.ndarray:
        """(n + 1,) int64 full-table CSR offsets (expanded on first access)."""
        return self._full[0]

    @property
    def cells(self) -> np.ndarray:
        """(K, 2) int16 full-table cells (expanded on first access)."""
        return self._full[1]

    @property
    def dwell(self) -> np.ndarray:
        """(K,) float32 full-table dwell [s] (expanded on first access)."""
        return self._full[2]


def transform_cells(cells: np.ndarray, sym: np.ndarray | int) -> np.ndarray:
    """Cell offsets (k, 2) mapped through symmetry element(s) (scalar or (k,))."""
    ix = cells[:, 0].astype(np.int32)
    iy = cells[:, 1].astype(np.int32)
    sym = np.broadcast_to(np.asarray(sym), ix.shape)
    m = sym >= 4
    iy = np.where(m, -iy - 1, iy)
    r = sym % 4
    for _ in range(3):
        turn = r > 0
        ix, iy = np.where(turn, -iy - 1, ix), np.where(turn, ix, iy)
        r = np.where(turn, r - 1, r)
    return np.stack((ix, iy), axis=1)


def rasterise_rects(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cells touched by convex quads ``corners`` (P, 4, 2) in cell units.

    Returns (pose index (k,), cells (k, 2)) for every (pose, touched cell).
    """
    P = corners.shape[0]
    eps = 1e-9
    x0 = np.floor(corners[:, :, 0].min(axis=1) - eps).astype(np.int64)
    x1 = np.floor(corners[:, :, 0].max(axis=1) + eps).astype(np.int64)
    C = int((x1 - x0).max()) + 1
    cols = x0[:, None] + np.arange(C)[None, :]  # (P, C)
    valid = cols <= x1[:, None]
    a = corners
    b = np.roll(corners, -1, axis=1)
    ax, ay = a[:, None, :, 0], a[:, None, :, 1]  # (P, 1, 4)
    bx, by = b[:, None, :, 0], b[:, None, :, 1]
    lo = cols[:, :, None].astype(float) - eps
    hi = lo + 1.0 + 2 * eps
    dx = bx - ax
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (lo - ax) / dx
        tb = (hi - ax) / dx
    vert = np.abs(dx) < 1e-15
    t0 = np.where(vert, 0.0, np.minimum(ta, tb))
    t1 = np.where(vert, 1.0, np.maximum(ta, tb))
    inside_v = (ax >= lo) & (ax <= hi)
    # the edge meets the strip when its parameter interval [t0, t1] meets [0, 1]
    has = np.where(vert, inside_v, (t0 <= 1.0) & (t1 >= 0.0))
    t0 = np.clip(t0, 0.0, 1.0)
    t1 = np.clip(t1, 0.0, 1.0)
    ya = ay + t0 * (by - ay)
    yb = ay + t1 * (by - ay)
    ymin = np.where(has, np.minimum(ya, yb), np.inf).min(axis=2)
    ymax = np.where(has, np.maximum(ya, yb), -np.inf).max(axis=2)
    valid &= np.isfinite(ymin)
    r0 = np.floor(np.where(valid, ymin, 0.0) - eps).astype(np.int64)
    r1 = np.floor(np.where(valid, ymax, 0.0) + eps).astype(np.int64)
    cnt = np.where(valid, r1 - r0 + 1, 0)
    flat_cnt = cnt.ravel()
    rep_idx = np.repeat(np.arange(P * C), flat_cnt)
    start = np.repeat(np.cumsum(flat_cnt) - flat_cnt, flat_cnt)
    iy = r0.ravel()[rep_idx] + (np.arange(rep_idx.size) - start)
    ix = cols.ravel()[rep_idx]
    return rep_idx // C, np.stack((ix, iy), axis=1)


def rep_swept(states: np.ndarray, res: float, vehicle: VehicleParams, delta: float,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(cells (k, 2) int, dwell (k,)) of one primitive sampled at dt (states (m, 5))."""
    grow = delta / 2
    hl, hw = vehicle.length / 2 + grow, vehicle.width / 2 + grow
    f = vehicle.footprint_offset
    local = np.array([[f + hl, -hw], [f + hl, hw], [f - hl, hw], [f - hl, -hw]])
    c, s = np.cos(states[:, 3]), np.sin(states[:, 3])
    X = states[:, 1, None] + c[:, None] * local[None, :, 0] - s[:, None] * local[None, :, 1]
    Y = states[:, 2, None] + s[:, None] * local[None, :, 0] + c[:, None] * local[None, :, 1]
    pose, cells = rasterise_rects(np.stack((X, Y), axis=2) / res)
    # time weight of each sample: dt, last one the remainder
    wt = np.diff(states[:, 0], append=states[-1, 0])
    wt = 0.5 * (wt + np.concatenate(([0.0], wt[:-1])))
    lo = cells.min(axis=0)
    span = cells.max(axis=0) - lo + 1
    flat = (cells[:, 0] - lo[0]) * span[1] + (cells[:, 1] - lo[1])
    dwell_all = np.bincount(flat, weights=wt[pose], minlength=int(span[0] * span[1]))
    touched = np.bincount(flat, minlength=int(span[0] * span[1])) > 0
    idx = np.flatnonzero(touched)
    out = np.stack((idx // span[1] + lo[0], idx % span[1] + lo[1]), axis=1)
    dwell = dwell_all[idx]
    return out, dwell


def _sample_dt(db: PrimitiveDatabase, r: int, vehicle: VehicleParams, delta: float) -> float:
    T0 = float(db.reps.duration[r])
    v0 = float(db.grid.speeds[pg.decode(db.grid, db.reps.key[r : r + 1])[1][0]])
    v_peak = v0 + float(np.max(np.abs(np.cumsum(db.reps.a[r])), initial=0.0)) * T0 / len(
        db.reps.a[r])
    w_peak = float(np.max(np.abs(db.reps.w[r]))) if db.reps.w.shape[1] else 0.0
    rad = vehicle.circumradius
    speed = v_peak + w_peak * rad
    T = float(db.reps.duration[r])
    return max(min(delta / max(speed, 1e-9), T), 1e-4)


def reference_rep_cells(db: PrimitiveDatabase, res: float, vehicle: VehicleParams,
                        reps: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``compute_rep_cells`` one representative at a time (``sample_states`` and
    ``rasterise_rects``): the oracle of the batched computation (slow: tests only)."""
    delta = res / 4
    reps = np.arange(len(db.reps.key)) if reps is None else np.asarray(reps)
    counts = np.zeros(len(reps), dtype=np.int64)
    all_c, all_d = [], []
    for i, r in enumerate(reps):
        if db.reps.status[r] != SOLVED:
            continue
        dt = _sample_dt(db, int(r), vehicle, delta)
        st = db.rep_states(int(r), dt)
        c, d = rep_swept(st, res, vehicle, delta, dt)
        counts[i] = len(c)
        all_c.append(c)
        all_d.append(d)
    indptr = np.concatenate(([0], np.cumsum(counts)))
    cells = (np.concatenate(all_c) if all_c else np.zeros((0, 2))).astype(np.int16)
    dwell = (np.concatenate(all_d) if all_d else np.zeros(0)).astype(np.float32)
    return indptr, cells, dwell


def compute_rep_cells(db: PrimitiveDatabase, res: float, vehicle: VehicleParams,
                      progress: Callable[[int, int], None] | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR (indptr (R+1,), cells (K, 2) int16, dwell (K,) float32) over representatives
    (batched: ``sweep.batched_rep_cells``)."""
    from hawheel_core.primitives.sweep import batched_rep_cells

    return batched_rep_cells(db, res, vehicle, progress=progress)


def rep_dwell_totals(indptr: np.ndarray, dwell: np.ndarray) -> np.ndarray:
    """(R,) float64 sum of each representative's dwell (``np.add.reduceat`` over the
    non-empty ones, 0 for the empty ones)."""
    R = int(indptr.shape[0]) - 1
    total = np.zeros(R, dtype=np.float64)
    ne = np.flatnonzero(np.diff(indptr) > 0)
    if ne.size:
        total[ne] = np.add.reduceat(dwell, indptr[:-1][ne], dtype=np.float64)
    return total


def _cache_key(db: PrimitiveDatabase, res: float, vehicle: VehicleParams) -> str:
    tag = f"{db.checksum}|{res:.9g}|{vehicle.length:.9g}|{vehicle.width:.9g}|" \
          f"{vehicle.footprint_offset:.9g}|{FOOTPRINT_VERSION}"
    return hashlib.sha256(tag.encode()).hexdigest()[:24]


def _cache_files(key: str) -> dict[str, Path]:
    return {name: CACHE / f"swept-{key}.v{CACHE_LAYOUT}.{name}.npy" for name in _CACHE_ARRAYS}


def _save_npy(path: Path, a: np.ndarray) -> None:
    """One ``.npy`` file, atomically (``fileio.atomic_writer``; a cache: no fsync)."""
    with atomic_writer(path, durable=False) as f:
        np.lib.format.write_array(f, np.ascontiguousarray(a), allow_pickle=False)


def _build_cache(db: PrimitiveDatabase, res: float, vehicle: VehicleParams,
                 files: dict[str, Path]) -> tuple[np.ndarray, ...] | None:
    """Compute the swept cells straight into the cache files (one batch in memory at a
    time, ``sweep.write_rep_cells``), then map them; None when the folder is not
    writable."""
    from hawheel_core.primitives.sweep import write_rep_cells

    try:
        files["cells"].parent.mkdir(parents=True, exist_ok=True)
        indptr = write_rep_cells(db, res, vehicle, files["cells"], files["dwell"])
        dwell = np.load(files["dwell"], mmap_mode="r", allow_pickle=False)
        _save_npy(files["total"], rep_dwell_totals(indptr, dwell))
        _save_npy(files["indptr"], indptr)   # last: marks the entry complete
    except OSError:
        return None
    finally:
        trim()   # the build threads' freed blocks (``_malloc``)
    return _read_cache(files, len(db.reps.key))


def _map_npy(path: Path) -> tuple[np.ndarray, mmap.mmap | None]:
    """A C-order ``.npy`` file as a read-only array over a file mapping (and the mapping;
    None for an empty array)."""
    with open(path, "rb") as f:
        major, _ = np.lib.format.read_magic(f)
        read = np.lib.format.read_array_header_1_0 if major == 1 \
            else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read(f)
        offset = f.tell()
        count = math.prod(shape)
        if fortran or dtype.hasobject:
            raise ValueError(f"{path}: not a plain C-order array")
        if count == 0:
            return np.zeros(shape, dtype=dtype), None
        m = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    return np.frombuffer(m, dtype=dtype, count=count, offset=offset).reshape(shape), m


def _read_cache(files: dict[str, Path], n_reps: int) -> tuple | None:
    """(indptr, cells, dwell, total, mappings) from the cache (cells and dwell mapped
    read-only), or None when an entry is missing, unreadable or inconsistent."""
    try:
        indptr = np.load(files["indptr"], allow_pickle=False)
        total = np.load(files["total"], allow_pickle=False)
        cells, mc = _map_npy(files["cells"])
        dwell, md = _map_npy(files["dwell"])
    except Exception:  # missing, truncated or foreign files: rebuild
        return None
    K = int(indptr[-1]) if indptr.ndim == 1 and indptr.size else -1
    if (indptr.shape != (n_reps + 1,) or total.shape != (n_reps,) or cells.shape != (K, 2)
            or dwell.shape != (K,) or cells.dtype != np.int16 or dwell.dtype != np.float32):
        return None
    return indptr, cells, dwell, total, tuple(m for m in (mc, md) if m is not None)


def wait_for_cache_writes(timeout: float | None = None) -> None:
    """Nothing to wait for: the cache is written while the cells are computed (kept for
    callers of the former background write)."""


def swept_cells(db: PrimitiveDatabase, resolution: float,
                vehicle: VehicleParams | None = None, cache: bool = True) -> SweptCells:
    """Swept cells of every table primitive at map resolution ``resolution`` [m]."""
    vehicle = vehicle or db.vehicle
    res = float(resolution)
    ratio = db.grid.cell / res
    if not (res > 0 and abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1):
        raise ValueError(f"map resolution {res} m must divide the lattice cell "
                         f"{db.grid.cell} m")
    key = _cache_key(db, res, vehicle)
    files = _cache_files(key)
    data = None
    if cache:
        data = _read_cache(files, len(db.reps.key)) or _build_cache(db, res, vehicle, files)
    if data is None:   # no cache (or an unwritable one): in memory
        rip, rc, rd = compute_rep_cells(db, res, vehicle)
        data = (rip, rc, rd, rep_dwell_totals(rip, rd), ())
    rip, rc, rd, total, maps = data
    return SweptCells(resolution=res, rep_indptr=rip, rep_cells=rc, rep_dwell=rd,
                      table_rep=db.table.rep, table_sym=db.table.sym, key=key,
                      rep_total=total, maps=maps)


__all__ = ["SweptCells", "swept_cells", "transform_cells", "rasterise_rects",
           "rep_dwell_totals", "wait_for_cache_writes"]
