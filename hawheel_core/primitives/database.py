"""The motion-primitive database: file format, loading, the full table (SPEC 5, thesis 5.4.1).

File: one deterministic ``.npz`` (fixed zip timestamps) with ``meta`` (JSON: format,
builder version, grid, bounds, weights, vehicle, n_seg, dt), per representative pair
``rep_key``, ``rep_status`` (0 solved, 1 pruned, 2 failed), ``rep_duration``,
``rep_cost`` and the piecewise-constant controls ``rep_a``, ``rep_w`` (float32 in format
2, the rows whose rounding would fail re-integration kept float64 in ``rep_*_exact``;
format 1, all float64, is still read), and a sha256 ``checksum`` over everything else.
Loading checks the checksum, the format and builder versions and re-integrates a sample
of solved primitives (``verify.check_reps``), raising ValueError naming the file. The
full table is rebuilt from the representatives through the symmetry group (``grid``).
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core.fileio import atomic_writer
from hawheel_core.params import VehicleParams
from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.types import GridSpec, PrimitiveTable

FORMAT = "hawheel-primitives"
#: File layout: 2 = float32 controls with float64 exceptions, 1 = float64 controls.
FORMAT_VERSION = 2
READS_FORMATS = (1, 2)
#: The solver and grid conventions that produced the primitives (checkpoints, cache names).
BUILDER_VERSION = 1
#: Solved primitives re-integrated on every load (evenly spread over the file, plus every
#: float64 exception).
LOAD_CHECKS = 256
N_SEG = 16
STATUS_NAMES = ("solved", "pruned", "failed")
SOLVED, PRUNED, FAILED = 0, 1, 2
ASSETS = Path(__file__).resolve().parents[2] / "assets" / "primitives"
CACHE = Path(os.environ.get("HAWHEEL_CACHE", Path.home() / ".cache" / "hawheel"))


@dataclass(frozen=True)
class RepData:
    """Solutions of the representative pairs (R = number of representatives)."""

    key: np.ndarray
    """Pair keys (R,) int64, ascending."""
    status: np.ndarray
    """(R,) int8: 0 solved, 1 pruned, 2 failed."""
    duration: np.ndarray
    """(R,) float64 [s], NaN unless solved."""
    cost: np.ndarray
    """(R,) float64 [s], NaN unless solved."""
    a: np.ndarray
    """(R, n_seg) float64 accelerations [m/s^2] (0 unless solved)."""
    w: np.ndarray
    """(R, n_seg) float64 angular speeds [rad/s] (0 unless solved)."""


def grid_to_dict(g: GridSpec) -> dict[str, Any]:
    """JSON-able grid."""
    return {"cell": g.cell, "extent": g.extent, "n_headings": len(g.headings),
            "speeds": [float(s) for s in g.speeds], "a_max": g.a_max, "w_max": g.w_max,
            "v_max": g.v_max, "r_a": g.r_a, "r_w": g.r_w, "profile": g.profile,
            "t_max": g.t_max}


def grid_from_dict(d: dict[str, Any]) -> GridSpec:
    """Inverse of ``grid_to_dict``."""
    n = int(d["n_headings"])
    return GridSpec(cell=float(d["cell"]), extent=int(d["extent"]),
                    headings=2 * np.pi * np.arange(n) / n,
                    speeds=np.asarray(d["speeds"], dtype=float), a_max=float(d["a_max"]),
                    w_max=float(d["w_max"]), v_max=float(d["v_max"]), r_a=float(d["r_a"]),
                    r_w=float(d["r_w"]), profile=str(d["profile"]), t_max=float(d["t_max"]))


def default_dt(g: GridSpec) -> float:
    """Sampling step [s] of ``states``: at most ~cell/10 of travel at v_max."""
    return float(min(0.1, max(0.005, round(g.cell / (10 * g.v_max), 3))))


def checksum(arrays: dict[str, np.ndarray]) -> str:
    """sha256 hex over sorted (name, dtype, shape, bytes) of the arrays."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype.str).encode())
        h.update(str(a.shape).encode())
        h.update(a.reshape(-1).view(np.uint8).data)   # the bytes, without a copy
    return h.hexdigest()


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Deterministic, atomic .npz (fixed zip timestamps, sorted members, deflate).

    Written through ``fileio.atomic_writer`` (a temporary name unique to the writer,
    then renamed): two writers of the same file never mix their bytes (the last rename
    wins). An exception or signal mid-write (Ctrl-C, SIGTERM) propagates unchanged and
    leaves neither the target nor the temporary file (see :class:`_Detachable`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_writer(path) as out:
        sink = _Detachable(out)
        zf = zipfile.ZipFile(sink, "w", compression=zipfile.ZIP_DEFLATED)  # type: ignore[arg-type]
        try:
            for name in sorted(arrays):
                _write_member(zf, name + ".npy", np.ascontiguousarray(arrays[name]))
            zf.close()
        except BaseException:
            sink.detach()
            zf.fp = None  # abandoned: ZipFile.close and __del__ return at once
            raise


def _write_member(zf: zipfile.ZipFile, name: str, a: np.ndarray) -> None:
    """One array streamed into the archive (no in-memory copy; same bytes as writestr)."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    with zf.open(info, "w", force_zip64=a.nbytes > 2**31 - 2**24) as f:
        np.lib.format.write_array(f, a, allow_pickle=False)


class _Detachable:
    """The archive's file, until an interrupt abandons the archive; then a sink.

    A signal between ``ZipFile.open`` marking a member open and handing it back leaves
    the archive unclosable and the member handle unreachable; when the handle is
    collected, after the file is gone, its close writes here and goes nowhere instead of
    raising from ``__del__``."""

    def __init__(self, f: Any) -> None:
        self._f: Any = f

    def detach(self) -> None:
        self._f = None

    def write(self, b: bytes) -> int:
        return len(b) if self._f is None else self._f.write(b)

    def tell(self) -> int:
        return 0 if self._f is None else self._f.tell()

    def seek(self, offset: int, whence: int = 0) -> int:
        return 0 if self._f is None else self._f.seek(offset, whence)

    def flush(self) -> None:
        if self._f is not None:
            self._f.flush()


def save_database(path: str | Path, grid: GridSpec, reps: RepData,
                  vehicle: VehicleParams | None = None, n_seg: int = N_SEG,
                  extra_meta: dict[str, Any] | None = None) -> None:
    """Write a database file (format ``FORMAT_VERSION``, see the module docstring): the
    controls rounded to float32, except the solved rows whose rounding would fail the
    re-integration check although the float64 row passes (kept float64)."""
    from hawheel_core.primitives.verify import check_reps

    meta = {"format": FORMAT, "format_version": FORMAT_VERSION,
            "builder_version": BUILDER_VERSION, "grid": grid_to_dict(grid),
            "vehicle": asdict(vehicle or VehicleParams()), "n_seg": n_seg,
            "dt": default_dt(grid), **(extra_meta or {})}
    a64, w64 = reps.a.astype(np.float64), reps.w.astype(np.float64)
    a32, w32 = a64.astype(np.float32), w64.astype(np.float32)
    s = np.flatnonzero(reps.status == SOLVED)
    lossy = s[~check_reps(grid, reps.key[s], reps.duration[s], a32[s], w32[s])]
    exact = lossy[check_reps(grid, reps.key[lossy], reps.duration[lossy], a64[lossy],
                             w64[lossy])].astype(np.int64)
    arrays = {
        "meta": np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8),
        "rep_key": reps.key.astype(np.int64), "rep_status": reps.status.astype(np.int8),
        "rep_duration": reps.duration.astype(np.float64),
        "rep_cost": reps.cost.astype(np.float64), "rep_a": a32, "rep_w": w32,
        "rep_exact": exact, "rep_a_exact": a64[exact], "rep_w_exact": w64[exact],
    }
    arrays["checksum"] = np.frombuffer(checksum(arrays).encode(), dtype=np.uint8)
    write_npz(path, arrays)


def read_file(path: str | Path) -> tuple[dict[str, Any], RepData]:
    """Read and check a database file; ValueError naming the file on any problem. The
    controls come back float64 (format 2: float32 rows widened, exceptions restored)."""
    path = Path(path)
    names = ["meta", "rep_key", "rep_status", "rep_duration", "rep_cost", "rep_a", "rep_w"]
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise
    except Exception as e:  # zip / npy corruption
        raise ValueError(f"{path}: not a readable primitive database ({e})") from e
    missing = [n for n in (*names, "checksum") if n not in arrays]
    if missing:
        raise ValueError(f"{path}: not a primitive database (missing {', '.join(missing)})")
    stored = arrays.pop("checksum").tobytes().decode(errors="replace")
    if checksum(arrays) != stored:
        raise ValueError(f"{path}: checksum mismatch (file corrupted or edited)")
    meta = json.loads(arrays["meta"].tobytes().decode())
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: unknown format {meta.get('format')!r}")
    version = meta.get("format_version", 1)
    if version not in READS_FORMATS:
        raise ValueError(f"{path}: format version {version} (this hawheel reads "
                         f"{', '.join(map(str, READS_FORMATS))}; update hawheel)")
    if meta.get("builder_version") != BUILDER_VERSION:
        raise ValueError(f"{path}: builder version {meta.get('builder_version')} "
                         f"(this hawheel reads version {BUILDER_VERSION}; rebuild it)")
    a = arrays["rep_a"].astype(np.float64)
    w = arrays["rep_w"].astype(np.float64)
    if version >= 2:
        ex = [arrays.get(k) for k in ("rep_exact", "rep_a_exact", "rep_w_exact")]
        if any(x is None for x in ex):
            raise ValueError(f"{path}: not a primitive database (missing rep_exact)")
        a[ex[0]], w[ex[0]] = ex[1], ex[2]
    reps = RepData(key=arrays["rep_key"], status=arrays["rep_status"],
                   duration=arrays["rep_duration"], cost=arrays["rep_cost"], a=a, w=w)
    _check_sample(path, grid_from_dict(meta["grid"]), reps,
                  arrays.get("rep_exact", np.zeros(0, np.int64)))
    return meta, reps


def _check_sample(path: Path, g: GridSpec, reps: RepData, exact: np.ndarray) -> None:
    """Re-integrate ``LOAD_CHECKS`` solved primitives spread over the file and every
    float64 exception; ValueError naming the file when any misses its end state or
    bounds (``hawheel primitives verify`` checks them all)."""
    from hawheel_core.primitives.verify import check_reps

    s = np.flatnonzero(reps.status == SOLVED)
    if s.size == 0:
        return
    pick = np.union1d(s[np.linspace(0, s.size - 1, min(s.size, LOAD_CHECKS)).astype(np.int64)],
                      exact)
    ok = check_reps(g, reps.key[pick], reps.duration[pick], reps.a[pick], reps.w[pick])
    if not ok.all():
        raise ValueError(f"{path}: {int((~ok).sum())} of {pick.size} primitives checked on "
                         "load fail the re-integration (run hawheel primitives verify)")


class PrimitiveDatabase:
    """A loaded database: grid, full table, per-representative solutions."""

    def __init__(self, meta: dict[str, Any], reps: RepData, path: Path | None = None) -> None:
        self.meta = meta
        self.path = path
        self.grid: GridSpec = grid_from_dict(meta["grid"])
        self.reps = reps
        self.n_seg: int = int(meta["n_seg"])
        self.dt: float = float(meta["dt"])
        self.vehicle = VehicleParams(**meta["vehicle"])
        self.checksum = content_checksum(reps, meta)
        self.reps = _mapped_controls(reps, self.checksum)
        self.table: PrimitiveTable = _full_table(self.grid, reps)
        H, S = len(self.grid.headings), len(self.grid.speeds)
        start = self.table.start_heading.astype(np.int64) * S + self.table.start_speed
        #: Rows of the table starting at (hs, vs) are start_ptr[hs*S+vs]:start_ptr[hs*S+vs+1].
        self.start_ptr = np.searchsorted(start, np.arange(H * S + 1)).astype(np.int64)

    def by_start(self, hs: int, vs: int) -> slice:
        """Table rows of the primitives starting at heading index hs, speed index vs."""
        k = hs * len(self.grid.speeds) + vs
        return slice(int(self.start_ptr[k]), int(self.start_ptr[k + 1]))

    def status_counts(self) -> dict[str, int]:
        """Representative pairs per status."""
        c = np.bincount(self.reps.status, minlength=3)
        return {n: int(c[i]) for i, n in enumerate(STATUS_NAMES)}

    def rep_states(self, r: int, dt: float | None = None) -> np.ndarray:
        """States (m, 5) t, x, y, th, v of representative r (untransformed)."""
        from hawheel_core.primitives.verify import sample_states

        hs, vs, *_ = pg.decode(self.grid, self.reps.key[r : r + 1])
        th0 = float(self.grid.headings[hs[0]])
        v0 = float(self.grid.speeds[vs[0]])
        return sample_states(th0, v0, float(self.reps.duration[r]), self.reps.a[r],
                             self.reps.w[r], self.dt if dt is None else dt)

    def states(self, i: int, dt: float | None = None) -> np.ndarray:
        """States (m, 5) t, x, y, th, v of table primitive i at fixed dt (from (0, 0))."""
        r = int(self.table.rep[i])
        return pg.transform_states(self.grid, int(self.table.sym[i]), self.rep_states(r, dt))


def content_checksum(reps: RepData, meta: dict[str, Any]) -> str:
    """Content checksum of a database (identifies it in footprint caches)."""
    arrays = {"meta": np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8),
              "rep_key": reps.key, "rep_status": reps.status, "rep_duration": reps.duration,
              "rep_cost": reps.cost, "rep_a": reps.a, "rep_w": reps.w}
    return checksum(arrays)


#: Keys per chunk of ``_full_table`` (bounded int64 temporaries: the symmetry search
#: holds ~20 arrays of the chunk's size; the whole wheelchair grid at once took ~25 MB).
TABLE_CHUNK = 1 << 13


#: Controls smaller than this [bytes] stay in memory (``_mapped_controls``).
MAP_CONTROLS_BYTES = 1 << 20


def _mapped_controls(reps: RepData, key: str) -> RepData:
    """``reps`` whose ``a`` / ``w`` are read-only views of an uncompressed copy in the
    cache (``controls-<key>.npy``, (2, R, n_seg) float64, content-keyed by the database
    checksum, written once and atomically, never in place), mapped: only the rows a
    process samples (a plan's path) become resident, not the two (R, n_seg) arrays
    (5.9 MB for the wheelchair database; the file's bytes are the arrays' own). ``reps``
    itself when they are small (< ``MAP_CONTROLS_BYTES``) or the cache is not writable."""
    if reps.a.nbytes + reps.w.nbytes < MAP_CONTROLS_BYTES or reps.a.shape != reps.w.shape:
        return reps
    path = CACHE / f"controls-{key[:24]}.npy"
    shape = (2, *reps.a.shape)

    def mapped():
        try:
            m = np.load(path, mmap_mode="r", allow_pickle=False)
        except Exception:  # missing, truncated or foreign: (re)write it
            return None
        return m if m.shape == shape and m.dtype == np.float64 else None

    m = mapped()
    if m is None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_writer(path, durable=False) as f:
                np.lib.format.write_array(f, np.stack([reps.a, reps.w]).astype(np.float64),
                                          allow_pickle=False)
        except OSError:
            return reps
        m = mapped()
        if m is None:
            return reps
    return replace(reps, a=m[0], w=m[1])


def _full_table(g: GridSpec, reps: RepData) -> PrimitiveTable:
    """Every solved primitive of the full grid, sorted by key (over chunks of
    ``TABLE_CHUNK`` keys of ``grid.all_keys``: first each key's representative, then the
    solved ones' fields written into the preallocated table)."""
    keys_all = pg.all_keys(g)
    N = len(keys_all)
    r_all = np.zeros(N, dtype=np.int32)
    sym_all = np.zeros(N, dtype=np.int8)
    ok_all = np.zeros(N, dtype=bool)
    for c0 in range(0, N, TABLE_CHUNK):
        keys = keys_all[c0:c0 + TABLE_CHUNK]
        rep_key, sym = pg.representatives(g, keys)
        r = np.searchsorted(reps.key, rep_key)
        r = np.clip(r, 0, max(len(reps.key) - 1, 0))
        if len(reps.key):
            ok_all[c0:c0 + len(keys)] = (reps.key[r] == rep_key) & (reps.status[r] == SOLVED)
        r_all[c0:c0 + len(keys)] = r
        sym_all[c0:c0 + len(keys)] = sym
    sel = np.flatnonzero(ok_all)
    n = sel.size
    cols = [np.empty(n, dtype=np.int16) for _ in range(6)]
    for c0 in range(0, n, TABLE_CHUNK):
        part = sel[c0:c0 + TABLE_CHUNK]
        for col, v in zip(cols, pg.decode(g, keys_all[part]), strict=True):
            col[c0:c0 + part.size] = v
    r = r_all[sel]
    return PrimitiveTable(
        start_heading=cols[0], start_speed=cols[1], dx=cols[2], dy=cols[3],
        end_heading=cols[4], end_speed=cols[5], cost=reps.cost[r].astype(np.float64, copy=False),
        duration=reps.duration[r].astype(np.float64, copy=False), rep=r,
        sym=sym_all[sel])


def resolve(name_or_path: str | Path) -> Path:
    """File of a database name (``wheelchair``, ``thesis``) or a path."""
    s = str(name_or_path)
    if s in pg.PROFILES:
        shipped = ASSETS / f"{s}.npz"
        if shipped.exists():
            return shipped
        return CACHE / f"primitives-{s}-v{BUILDER_VERSION}.npz"
    return Path(s)


def open_database(name_or_path: str | Path) -> PrimitiveDatabase:
    """Open a database file by profile name (``assets/primitives/<name>.npz``, else the
    cache's copy) or path; FileNotFoundError when there is none (``build.load_database``
    builds a missing profile once)."""
    path = resolve(name_or_path)
    if not path.exists():
        hint = (f" (build it: hawheel primitives build --profile {name_or_path} --out {path})"
                if str(name_or_path) in pg.PROFILES else "")
        raise FileNotFoundError(f"{path}: no such primitive database{hint}")
    meta, reps = read_file(path)
    return PrimitiveDatabase(meta, reps, path)


__all__ = ["PrimitiveDatabase", "open_database", "save_database", "read_file", "RepData",
           "STATUS_NAMES"]
