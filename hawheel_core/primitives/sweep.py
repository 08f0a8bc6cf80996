"""Batched swept cells of many representative primitives at once (SPEC 5).

The same cells and dwell as ``footprint.reference_rep_cells`` (the test oracle: sample
each representative with ``verify.sample_states``, rasterise its grown footprints one
at a time), for a batch of representatives in a few array operations: the samples of
all representatives laid end to end with the exact segment displacement in closed form
(``e01``); the exact column y-span of each footprint rectangle from its lowest and
highest vertices; dwell accumulated by weighted ``bincount`` and a cumulative sum per
column, cut at half the smallest sample weight (equal to float32 rounding). Batches of
about ``SAMPLES_PER_BATCH`` samples run on up to two threads; ``write_rep_cells``
streams them to the ``.npy`` files of the swept-cells cache.

Details: ``docs/internals.md`` (Batched swept cells).
"""

from __future__ import annotations

import math
import os
import shutil
import threading
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from hawheel_core.fileio import atomic_writer
from hawheel_core.params import VehicleParams
from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.database import SOLVED, PrimitiveDatabase
from hawheel_core.primitives.tpbvp import seg_integrals

#: Footprint samples per batch (bounds the (samples x columns) temporaries).
SAMPLES_PER_BATCH = 8_000
EPS = 1e-9
#: Dwell values in (CUT_BAND[0], CUT_BAND[1]) x w_min / 2 are "near the cut".
CUT_BAND = (0.02, 1.9)


def sample_dt(db: PrimitiveDatabase, reps: np.ndarray, vehicle: VehicleParams,
              delta: float) -> np.ndarray:
    """(B,) sampling step [s] of representatives ``reps``: no footprint point moves more
    than ``delta`` [m] between samples ((peak v + peak |w| R) dt <= delta), within
    [1e-4, T]."""
    reps = np.asarray(reps, dtype=np.int64)
    T = db.reps.duration[reps]
    a, w = db.reps.a[reps], db.reps.w[reps]
    vs = pg.decode(db.grid, db.reps.key[reps])[1]
    v0 = db.grid.speeds[vs]
    n = a.shape[1]
    v_peak = v0 + np.max(np.abs(np.cumsum(a, axis=1)), axis=1, initial=0.0) * T / n
    w_peak = np.max(np.abs(w), axis=1) if n else np.zeros(len(reps))
    speed = v_peak + w_peak * vehicle.circumradius
    return np.maximum(np.minimum(delta / np.maximum(speed, 1e-9), T), 1e-4)


def _series(z: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """sum_m coef[m] z^m (Horner)."""
    out = np.full_like(z, coef[-1])
    for c in coef[-2::-1]:
        out *= z
        out += c
    return out


#: Taylor coefficients in z = x^2 of Re E_1(x) and Im E_1(x) / x (|x| < ``_E_SERIES``).
_RE_E1 = np.array([(-1) ** m / (math.factorial(2 * m) * (2 * m + 2)) for m in range(11)])
_IM_E1 = np.array([(-1) ** m / (math.factorial(2 * m + 1) * (2 * m + 3)) for m in range(11)])
_E_SERIES = 1.5


def e01(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(E_0(x), E_1(x), cos x, sin x), ``E_n(x) = int_0^1 s^n e^{i x s} ds`` (x real).

    E_0 = (sin x + i (1 - cos x)) / x; E_1 by its Taylor series in x^2 for
    |x| < 1.5 (11 terms, exact to rounding), else (x sin x - (1 - cos x)
    + i (sin x - x cos x)) / x^2; 1 - cos x = 2 sin^2(x / 2) (no cancellation).
    """
    s2, c2 = np.sin(0.5 * x), np.cos(0.5 * x)
    sx = 2.0 * s2 * c2
    omc = 2.0 * s2 * s2
    cx = 1.0 - omc
    zero = x == 0.0
    xs = np.where(zero, 1.0, x)
    E0 = np.where(zero, 1.0, sx / xs) + 1j * (omc / xs)
    z = x * x
    E1 = _series(z, _RE_E1) + 1j * (x * _series(z, _IM_E1))
    big = np.flatnonzero(np.abs(x) >= _E_SERIES)
    if big.size:
        xb, sb, ob, cb = x[big], sx[big], omc[big], cx[big]
        E1[big] = ((xb * sb - ob) + 1j * (sb - xb * cb)) / (xb * xb)
    return E0, E1, cx, sx


def batch_states(db: PrimitiveDatabase, reps: np.ndarray, dt: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Samples of representatives ``reps`` at steps ``dt`` (B,), laid end to end.

    Returns (ptr (B + 1,) sample offsets, t (M,), pos (M,) complex x + i y, th (M,),
    rot (M,) e^{i th}): rep ``reps[b]``'s samples are ``ptr[b]:ptr[b + 1]``, equal
    (to rounding) to ``db.rep_states(reps[b], dt[b])`` (columns t, x, y, th).
    """
    reps = np.asarray(reps, dtype=np.int64)
    B = len(reps)
    T = db.reps.duration[reps]
    a, w = db.reps.a[reps], db.reps.w[reps]
    n = a.shape[1]
    hs, vs = pg.decode(db.grid, db.reps.key[reps])[:2]
    th0 = db.grid.headings[hs]
    v0 = db.grid.speeds[vs]
    # t = np.arange(0, T, dt), then T appended (or replacing a last sample within 1e-9)
    m = np.ceil(T / dt).astype(np.int64)
    last = (m - 1) * dt
    app = (m == 0) | (T - last > 1e-9)
    cnt = m + app
    ptr = np.concatenate(([0], np.cumsum(cnt)))
    M = int(ptr[-1])
    owner = np.repeat(np.arange(B), cnt)
    i = np.arange(M) - ptr[owner]
    t = i * dt[owner]
    t[ptr[1:] - 1] = T
    # control nodes (as in sample_states)
    h = T / n
    phi, dv = w * h[:, None], a * h[:, None]
    zero = np.zeros((B, 1))
    th_n = th0[:, None] + np.concatenate((zero, np.cumsum(phi, axis=1)), axis=1)
    v_n = v0[:, None] + np.concatenate((zero, np.cumsum(dv, axis=1)), axis=1)
    E = seg_integrals(phi.ravel()).reshape(3, B, n)
    rot_n = np.exp(1j * th_n)
    seg = h[:, None] * rot_n[:, :-1] * (v_n[:, :-1] * E[0] + dv * E[1])
    p_n = np.concatenate((zero.astype(complex), np.cumsum(seg, axis=1)), axis=1)
    # samples: node k plus the partial segment sigma in [0, 1]
    ho = h[owner]
    k = np.minimum((t / ho).astype(int), n - 1)
    sig = t / ho - k
    kn = owner * n + k  # into (B, n) arrays
    kn1 = owner * (n + 1) + k  # into (B, n + 1) node arrays
    phik = phi.ravel()[kn]
    rotk = rot_n.ravel()[kn1]
    E0, E1, cx, sx = e01(phik * sig)
    part = ho * rotk * (v_n.ravel()[kn1] * sig * E0 + dv.ravel()[kn] * sig * sig * E1)
    pos = p_n.ravel()[kn1] + part
    th = th_n.ravel()[kn1] + phik * sig
    rot = rotk * (cx + 1j * sx)
    return ptr, t, pos, th, rot


def _rect_params(xs: tuple, ys: tuple) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    """Column range and boundary chains of rectangles from their corners.

    ``xs``, ``ys``: four (P,) arrays, the corners in cyclic order starting at the
    lowest one (B, N1, T, N2; T the highest). Returns (x0 (P,) first column, ncol (P,)
    number of columns, (x_B, y_B, s_l, s_r), (x_T, y_T, s_l, s_r)) with s_l, s_r the
    slopes of the edges left and right of B (of T); 0 for a vertical edge.
    """
    xB, xN1, xT, xN2 = xs
    yB, yN1, yT, yN2 = ys
    x0 = np.floor(np.minimum(np.minimum(xB, xT), np.minimum(xN1, xN2)) - EPS)
    x1 = np.floor(np.maximum(np.maximum(xB, xT), np.maximum(xN1, xN2)) + EPS)
    ncol = (x1 - x0).astype(np.int64) + 1
    left = xN1 <= xN2
    xl, yl = np.where(left, xN1, xN2), np.where(left, yN1, yN2)
    xr, yr = np.where(left, xN2, xN1), np.where(left, yN2, yN1)

    def slopes(xv: np.ndarray, yv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            sl = np.where(xv > xl, (yv - yl) / (xv - xl), 0.0)
            sr = np.where(xr > xv, (yr - yv) / (xr - xv), 0.0)
        return sl, sr

    return x0, ncol, (xB, yB, *slopes(xB, yB)), (xT, yT, *slopes(xT, yT))


def _chain(u: np.ndarray, yv: np.ndarray, sl: np.ndarray, sr: np.ndarray, C: int,
           lower: bool) -> np.ndarray:
    """(P, C) lowest (``lower``) or highest y of quads over the column strips
    ``[x0 + j - eps, x0 + j + 1 + eps]``, j < C, for vertex v at ``u = x_v - x0``.

    v is the quad's lowest (highest) vertex; its two edges are the lower (upper)
    boundary, convex (concave) in x, so the extreme over a strip is at the strip's
    point nearest to x_v: ``y_v + max(dx s_l, dx s_r)`` (min for the upper boundary)
    with ``dx = clip(x_v, lo, hi) - x_v``.
    """
    j = np.arange(C, dtype=float)
    u = u[:, None]
    dx = np.maximum(u, j - EPS)
    np.minimum(dx, j + (1 + EPS), out=dx)
    dx -= u
    y = dx * sl[:, None]
    np.multiply(dx, sr[:, None], out=dx)
    (np.maximum if lower else np.minimum)(y, dx, out=y)
    y += yv[:, None]
    return y


def rect_column_spans(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
    """Column strips of rectangles ``corners`` (P, 4, 2) in cell units (cyclic order).

    Returns (x0 (P,) first column, valid (P, C) column in range, r0, r1 (P, C) first
    and last row touched): the cells of ``rasterise_rects`` (column ``x0 + j``, rows
    r0..r1 where valid).
    """
    v = np.argmin(corners[:, :, 1], axis=1)
    rows = np.arange(len(v))
    order = [(v + k) % 4 for k in range(4)]
    xs = tuple(corners[rows, o, 0] for o in order)
    ys = tuple(corners[rows, o, 1] for o in order)
    x0, ncol, (xb, yb, slb, srb), (xt, yt, slt, srt) = _rect_params(xs, ys)
    C = int(ncol.max()) if len(ncol) else 1
    valid = np.arange(C)[None, :] < ncol[:, None]
    r0 = np.floor(_chain(xb - x0, yb, slb, srb, C, True) - EPS).astype(np.int64)
    r1 = np.floor(_chain(xt - x0, yt, slt, srt, C, False) + EPS).astype(np.int64)
    return x0.astype(np.int64), valid, r0, r1


def _sample_weights(t: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    """Time weight [s] of each sample: half the gaps either side (0 past a primitive's
    ends)."""
    d = np.diff(t, append=0.0)
    d[ptr[1:] - 1] = 0.0
    prev = np.concatenate(([0.0], d[:-1]))
    prev[ptr[:-1]] = 0.0
    return 0.5 * (d + prev)


def _corners(pos: np.ndarray, rot: np.ndarray, vehicle: VehicleParams, delta: float,
             res: float) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """x and y [cells] of the four corners of the footprint grown by ``delta`` at each
    pose, from the lowest corner on (counter-clockwise)."""
    grow = delta / 2
    hl, hw = vehicle.length / 2 + grow, vehicle.width / 2 + grow
    f = vehicle.footprint_offset
    c, s = rot.real, rot.imag
    x, y = pos.real, pos.imag
    # corners (local (lx, ly), heading th) from the lowest: ly = -hw when cos th > 0,
    # lx = f - hl when sin th > 0; the highest is the opposite corner
    lxB = np.where(s > 0, f - hl, f + hl)
    lxT = np.where(s > 0, f + hl, f - hl)
    lyB = np.where(c > 0, -hw, hw)
    lyT = -lyB
    loc = ((lxB, lyB), (lxT, lyB), (lxT, lyT), (lxB, lyT))
    xs = tuple((x + c * lx - s * ly) / res for lx, ly in loc)
    ys = tuple((y + s * lx + c * ly) / res for lx, ly in loc)
    return xs, ys


def _touched(dw: np.ndarray, w_min: float, start: np.ndarray, stop: np.ndarray, cols: int,
             SY: int) -> np.ndarray:
    """Which cells a pose touched. A touched cell's dwell is at least the smallest
    sample weight w_min; an untouched one is a rounding residue (< 1e-10 s): cut at
    w_min / 2, or count poses exactly when some value lies near the cut."""
    thr = 0.5 * w_min
    if np.any((dw > CUT_BAND[0] * thr) & (dw < CUT_BAND[1] * thr)):
        size = cols * SY
        hits = np.bincount(start, minlength=size) - np.bincount(stop, minlength=size)
        return np.cumsum(hits.reshape(cols, SY), axis=1)[:, :-1].ravel() > 0
    return dw > thr


def _batch_cells(db: PrimitiveDatabase, reps: np.ndarray, dt: np.ndarray, res: float,
                 vehicle: VehicleParams, delta: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(counts (B,), cells (K, 2) int64, dwell (K,) float64) of one batch."""
    B = len(reps)
    ptr, t, pos, _, rot = batch_states(db, reps, dt)
    owner = np.repeat(np.arange(B), np.diff(ptr))
    first = ptr[:-1]
    wt = _sample_weights(t, ptr)
    xs, ys = _corners(pos, rot, vehicle, delta, res)
    x0, ncol, (xb, yb, slb, srb), (xt, yt, slt, srt) = _rect_params(xs, ys)
    # per-representative grid: columns cx0.., rows cy0.. (one spare row for the ends)
    cx0 = np.minimum.reduceat(x0, first)
    cx1 = np.maximum.reduceat(x0 + ncol - 1, first)
    cy0 = np.minimum.reduceat(np.floor(yb - EPS), first)
    cy1 = np.maximum.reduceat(np.floor(yt + EPS), first)
    SX = int((cx1 - cx0).max()) + 1
    SY = int((cy1 - cy0).max()) + 2
    q0 = (owner * SX + (x0 - cx0[owner])) * SY - cy0[owner]
    starts, stops, weights = [], [], []
    for C in np.unique(ncol):  # poses with C columns: no padding
        i = np.flatnonzero(ncol == C)
        base = q0[i][:, None] + (SY * np.arange(C, dtype=float))[None, :]
        ylo = _chain(xb[i] - x0[i], yb[i] - EPS, slb[i], srb[i], int(C), True)
        yhi = _chain(xt[i] - x0[i], yt[i] + EPS, slt[i], srt[i], int(C), False)
        np.floor(ylo, out=ylo)
        ylo += base
        starts.append(ylo.astype(np.int64).ravel())
        np.floor(yhi, out=yhi)
        yhi += base
        yhi += 1.0
        stops.append(yhi.astype(np.int64).ravel())
        weights.append(np.repeat(wt[i], C))
    start = np.concatenate(starts)
    stop = np.concatenate(stops)
    w = np.concatenate(weights)
    size = B * SX * SY
    dw = (np.bincount(start, weights=w, minlength=size)
          - np.bincount(stop, weights=w, minlength=size))
    dw = np.cumsum(dw.reshape(B * SX, SY), axis=1)[:, :-1].ravel()
    flat = np.flatnonzero(_touched(dw, float(wt.min()), start, stop, B * SX, SY))
    b, rem = np.divmod(flat, SX * (SY - 1))
    ix, iy = np.divmod(rem, SY - 1)
    cells = np.stack((ix + cx0[b], iy + cy0[b]), axis=1).astype(np.int64)
    return np.bincount(b, minlength=B), cells, dw[flat]


def iter_rep_cell_batches(db: PrimitiveDatabase, res: float, vehicle: VehicleParams,
                          reps: np.ndarray, workers: int | None = None
                          ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The batches of ``batched_rep_cells`` in order: (positions in ``reps`` (B,), their
    cell counts (B,), cells (K_b, 2) int16, dwell (K_b,) float32). Unsolved
    representatives appear in no batch (no cells). Batches run on ``workers`` threads
    (default: up to 2 cores; numpy releases the GIL in the array operations), at most
    ``2 workers`` of them ahead of the consumer (bounded memory)."""
    delta = res / 4
    reps = np.asarray(reps, dtype=np.int64)
    solved = np.flatnonzero(db.reps.status[reps] == SOLVED)
    dt = sample_dt(db, reps[solved], vehicle, delta)
    nsamp = np.ceil(db.reps.duration[reps[solved]] / dt) + 1
    # batch boundaries: about SAMPLES_PER_BATCH samples each
    edges = np.searchsorted(np.cumsum(nsamp), np.arange(SAMPLES_PER_BATCH, nsamp.sum(),
                                                        SAMPLES_PER_BATCH))
    bounds = np.unique(np.concatenate(([0], edges, [len(solved)])))
    spans = list(zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True))

    def one(span: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        a, b = span
        cnt, c, d = _batch_cells(db, reps[solved[a:b]], dt[a:b], res, vehicle, delta)
        return solved[a:b], cnt, c.astype(np.int16), d.astype(np.float32)

    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    workers = max(1, min(workers, len(spans)))
    with ThreadPoolExecutor(workers) as ex:
        ahead: deque = deque()
        for span in spans:
            ahead.append(ex.submit(one, span))
            if len(ahead) > 2 * workers:
                yield ahead.popleft().result()
        while ahead:
            yield ahead.popleft().result()


def batched_rep_cells(db: PrimitiveDatabase, res: float, vehicle: VehicleParams,
                      reps: np.ndarray | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      workers: int | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR (indptr (R'+1,), cells (K, 2) int16, dwell (K,) float32) over ``reps`` (default
    every representative; unsolved ones have no cells). ``progress(done, total)``.

    Batches run on ``workers`` threads (``iter_rep_cell_batches``); the result does not
    depend on it. ``write_rep_cells`` streams the same arrays to files instead.
    """
    if reps is None:
        reps = np.arange(len(db.reps.key))
    reps = np.asarray(reps, dtype=np.int64)
    counts = np.zeros(len(reps), dtype=np.int64)
    n_solved = int(np.count_nonzero(db.reps.status[reps] == SOLVED))
    all_c, all_d = [], []
    done = 0
    for idx, cnt, c, d in iter_rep_cell_batches(db, res, vehicle, reps, workers):
        counts[idx] = cnt
        all_c.append(c)
        all_d.append(d)
        done += len(idx)
        if progress is not None:
            progress(done, n_solved)
    indptr = np.concatenate(([0], np.cumsum(counts)))
    # one array at a time, parts freed (``write_rep_cells`` keeps one batch at a time)
    cells = np.concatenate(all_c) if all_c else np.zeros((0, 2), np.int16)
    all_c.clear()
    dwell = np.concatenate(all_d) if all_d else np.zeros(0, np.float32)
    all_d.clear()
    return indptr, cells, dwell


def write_rep_cells(db: PrimitiveDatabase, res: float, vehicle: VehicleParams,
                    cells_path: Path, dwell_path: Path,
                    progress: Callable[[int, int], None] | None = None,
                    workers: int | None = None) -> np.ndarray:
    """``batched_rep_cells`` of every representative written to ``cells_path`` and
    ``dwell_path`` as ``.npy`` files, one batch in memory at a time (each batch appended
    to a raw temporary file, then the ``.npy`` header and the raw bytes copied into a
    temporary name renamed onto the path). Returns indptr (R + 1,)."""
    reps = np.arange(len(db.reps.key))
    counts = np.zeros(len(reps), dtype=np.int64)
    n_solved = int(np.count_nonzero(db.reps.status == SOLVED))
    tag = f"{os.getpid()}-{threading.get_ident()}"
    raw_c = cells_path.with_name(f"{cells_path.name}.{tag}.raw")
    raw_d = dwell_path.with_name(f"{dwell_path.name}.{tag}.raw")
    try:
        done = 0
        with open(raw_c, "wb") as fc, open(raw_d, "wb") as fd:
            for idx, cnt, c, d in iter_rep_cell_batches(db, res, vehicle, reps, workers):
                counts[idx] = cnt
                fc.write(np.ascontiguousarray(c).data)
                fd.write(np.ascontiguousarray(d).data)
                done += len(idx)
                if progress is not None:
                    progress(done, n_solved)
        K = int(counts.sum())
        _raw_to_npy(raw_c, cells_path, np.dtype(np.int16), (K, 2))
        _raw_to_npy(raw_d, dwell_path, np.dtype(np.float32), (K,))
    finally:
        raw_c.unlink(missing_ok=True)
        raw_d.unlink(missing_ok=True)
    return np.concatenate(([0], np.cumsum(counts)))


def _raw_to_npy(raw: Path, path: Path, dtype: np.dtype, shape: tuple[int, ...]) -> None:
    """The ``.npy`` file of a raw C-order array file (``fileio.atomic_writer``; a cache:
    no fsync)."""
    with open(raw, "rb") as r, atomic_writer(path, durable=False) as f:
        np.lib.format.write_array_header_1_0(
            f, {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False,
                "shape": shape})
        shutil.copyfileobj(r, f, 1 << 20)


__all__ = ["batched_rep_cells", "batch_states", "iter_rep_cell_batches", "rect_column_spans",
           "sample_dt", "write_rep_cells"]
