"""The database build job: parallel, resumable, cluster-capable (SPEC 5).

The representative pairs (ascending key, ``grid.representatives``) are cut into
fixed chunks of ``chunk_size`` pairs. A chunk is solved by ``solve_chunk`` with warm
starts only from earlier pairs of the same chunk, so its result depends on nothing
but the grid and the chunk: local processes, a dask.distributed cluster and a resumed
build give byte-identical files. Each finished chunk is checkpointed (atomic .npz) in
``<out>.chunks/``; ``resume=True`` reuses every valid checkpoint of the same grid and
redoes only missing chunks. The checkpoint directory is removed after the final file
is written.

Every solved primitive is verified in the worker (``verify.check_batch``: RK4
re-integration and bounds); a primitive failing it is stored as ``failed``.
``load_database`` opens a profile's file, building it once when it is missing.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from concurrent.futures import as_completed
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core.fileio import atomic_write
from hawheel_core.params import VehicleParams
from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.database import (
    BUILDER_VERSION,
    FAILED,
    N_SEG,
    PRUNED,
    SOLVED,
    PrimitiveDatabase,
    RepData,
    grid_from_dict,
    grid_to_dict,
    open_database,
    resolve,
    save_database,
    write_npz,
)
from hawheel_core.primitives.tpbvp import Limits, Primitive, solve_pair
from hawheel_core.primitives.types import GridSpec
from hawheel_core.primitives.verify import check_batch
from hawheel_core.workers import process_pool

Progress = Callable[[int, int], None]
"""progress(done_pairs, total_pairs)."""
DEFAULT_CHUNK = 128


def rep_keys(g: GridSpec) -> np.ndarray:
    """Keys of the representative pairs of the grid, ascending."""
    rep, _ = pg.representatives(g, pg.all_keys(g))
    return np.unique(rep)


def limits(g: GridSpec) -> Limits:
    """TPBVP limits of a grid."""
    return Limits(a_max=g.a_max, w_max=g.w_max, v_max=g.v_max, r_a=g.r_a, r_w=g.r_w,
                  t_max=g.t_max)


def solve_chunk(grid_dict: dict[str, Any], keys: np.ndarray,
                n_seg: int = N_SEG) -> dict[str, np.ndarray]:
    """Solve and verify the pairs ``keys``; arrays status, duration, cost, a, w."""
    g = grid_from_dict(grid_dict)
    lim = limits(g)
    R = len(keys)
    status = np.full(R, FAILED, dtype=np.int8)
    dur = np.full(R, np.nan)
    cost = np.full(R, np.nan)
    A = np.zeros((R, n_seg))
    W = np.zeros((R, n_seg))
    hs, vs, dx, dy, he, ve = pg.decode(g, keys)
    warm: list[Primitive] = []
    block = None
    for i in range(R):
        b = (hs[i], vs[i], dx[i], dy[i])
        if b != block:
            warm, block = [], b
        st, p = solve_pair(float(g.headings[hs[i]]), float(g.speeds[vs[i]]),
                           float(dx[i] * g.cell), float(dy[i] * g.cell),
                           float(g.headings[he[i]]), float(g.speeds[ve[i]]), lim,
                           n_seg=n_seg, warm=warm[-2:])
        if st == "pruned":
            status[i] = PRUNED
        elif st == "solved" and p is not None:
            status[i] = SOLVED
            dur[i], cost[i], A[i], W[i] = p.duration, p.cost, p.a, p.w
            warm.append(p)
    s = status == SOLVED
    target = np.stack((dx * g.cell, dy * g.cell, g.headings[he], g.speeds[ve]), axis=1)
    ok = check_batch(g.headings[hs][s], g.speeds[vs][s], target[s], dur[s], A[s], W[s],
                     g.a_max, g.w_max, g.v_max, g.t_max)
    bad = np.flatnonzero(s)[~ok]
    status[bad] = FAILED
    dur[bad] = cost[bad] = np.nan
    A[bad] = W[bad] = 0.0
    return {"key": np.asarray(keys, dtype=np.int64), "status": status, "duration": dur,
            "cost": cost, "a": A, "w": W}


def _ckpt_dir(out: Path) -> Path:
    return out.with_name(out.name + ".chunks")


def _load_ckpt(path: Path, keys: np.ndarray) -> dict[str, np.ndarray] | None:
    """A valid checkpoint of exactly these keys, else None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except Exception:
        return None
    if "key" not in d or not np.array_equal(d["key"], keys):
        return None
    return d


def tqdm_progress(desc: str = "primitives") -> tuple[Progress, Callable[[], None]]:
    """A tqdm bar on stderr (rate and ETA) as a progress callback, and its closer."""
    from tqdm import tqdm

    bar = tqdm(total=0, desc=desc, unit="pair", smoothing=0.05, dynamic_ncols=True)

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    return update, bar.close


def build_database(grid: GridSpec, out: str | Path, workers: int | None = None,
                   scheduler: str | None = None, resume: bool = False,
                   progress: Progress | None = None, chunk_size: int = DEFAULT_CHUNK,
                   vehicle: VehicleParams | None = None, n_seg: int = N_SEG,
                   keys: np.ndarray | None = None) -> Path:
    """Build the database of ``grid`` into ``out``; returns the path.

    ``workers``: local processes (default: all cores; 1 runs in this process).
    ``scheduler``: a dask.distributed scheduler address (then ``workers`` is ignored).
    ``resume``: reuse the checkpoints of an interrupted build of the same grid.
    ``keys``: build only these representative pairs (benchmarks, tests).
    """
    pg.check_grid(grid)
    out = Path(out)
    gd = grid_to_dict(grid)
    all_k = rep_keys(grid) if keys is None else np.asarray(keys, dtype=np.int64)
    bounds = [(i, min(i + chunk_size, len(all_k))) for i in range(0, len(all_k), chunk_size)]
    ck = _ckpt_dir(out)
    stamp = {"grid": gd, "builder_version": BUILDER_VERSION, "chunk_size": chunk_size,
             "n_seg": n_seg, "n_pairs": len(all_k)}
    _prepare_checkpoints(ck, stamp, resume)
    results: dict[int, dict[str, np.ndarray]] = {}
    for c, (a, b) in enumerate(bounds):
        d = _load_ckpt(ck / f"chunk_{c:06d}.npz", all_k[a:b]) if resume else None
        if d is not None:
            results[c] = d
    todo = [c for c in range(len(bounds)) if c not in results]
    total = len(all_k)
    done = sum(len(results[c]["key"]) for c in results)

    def finish(c: int, d: dict[str, np.ndarray]) -> None:
        nonlocal done
        write_npz(ck / f"chunk_{c:06d}.npz", d)
        results[c] = d
        done += len(d["key"])
        if progress is not None:
            progress(done, total)

    if progress is not None:
        progress(done, total)
    if scheduler:
        _run_dask(scheduler, gd, all_k, bounds, todo, n_seg, finish)
    else:
        _solve_chunks(gd, all_k, bounds, todo, n_seg, workers, finish)
    reps = _concat([results[c] for c in range(len(bounds))], n_seg)
    save_database(out, grid, reps, vehicle=vehicle, n_seg=n_seg)
    shutil.rmtree(ck, ignore_errors=True)
    return out


def _prepare_checkpoints(ck: Path, stamp: dict, resume: bool) -> None:
    """The checkpoint folder for the build ``stamp``: kept when resuming the same build
    (a different one is refused), else emptied."""
    if ck.exists() and resume:
        try:
            old = json.loads((ck / "build.json").read_text())
        except (OSError, ValueError):
            old = None
        if old != stamp:
            raise ValueError(f"{ck}: checkpoints of a different build; remove the directory "
                             "or build without --resume")
    elif ck.exists():
        shutil.rmtree(ck)
    ck.mkdir(parents=True, exist_ok=True)
    atomic_write(ck / "build.json", json.dumps(stamp, sort_keys=True))


def _solve_chunks(gd: dict, all_k: np.ndarray, bounds: list[tuple[int, int]], todo: list[int],
                  n_seg: int, workers: int | None,
                  finish: Callable[[int, dict[str, np.ndarray]], None]) -> None:
    """Solve the chunks ``todo`` here (one worker) or in local worker processes."""
    nw = workers or _cpu_count()
    if nw <= 1 or len(todo) <= 1:
        for c in todo:
            a, b = bounds[c]
            finish(c, solve_chunk(gd, all_k[a:b], n_seg))
        return
    with process_pool(nw) as ex:  # workers stopped on Ctrl-C / SIGTERM
        futs = {ex.submit(solve_chunk, gd, all_k[bounds[c][0]:bounds[c][1]], n_seg): c
                for c in todo}
        for f in as_completed(futs):
            finish(futs[f], f.result())


def _concat(parts: list[dict[str, np.ndarray]], n_seg: int) -> RepData:
    """The solved representative pairs of all chunks, in chunk order."""
    if parts:
        cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    else:
        cat = {"key": np.zeros(0, np.int64), "status": np.zeros(0, np.int8),
               "duration": np.zeros(0), "cost": np.zeros(0), "a": np.zeros((0, n_seg)),
               "w": np.zeros((0, n_seg))}
    return RepData(key=cat["key"], status=cat["status"], duration=cat["duration"],
                   cost=cat["cost"], a=cat["a"], w=cat["w"])


def load_database(name_or_path: str | Path, progress: Progress | None = None,
                  workers: int | None = None) -> PrimitiveDatabase:
    """Open a database by profile name or path (``database.open_database``); a profile
    whose file is neither shipped (``assets/primitives/<name>.npz``) nor cached is built
    once into the cache (``~/.cache/hawheel/``, ``HAWHEEL_CACHE`` overrides; progress bar
    on stderr unless ``progress`` is given; resumable)."""
    path = resolve(name_or_path)
    s = str(name_or_path)
    if not path.exists() and s in pg.PROFILES:
        close = None
        if progress is None:
            progress, close = tqdm_progress(f"building the {s} primitive database (once)")
        try:
            build_database(pg.PROFILES[s](), out=path, workers=workers, progress=progress,
                           resume=True)
        finally:
            if close is not None:
                close()
    return open_database(path)


def _run_dask(address: str, gd: dict[str, Any], all_k: np.ndarray,
              bounds: list[tuple[int, int]], todo: list[int], n_seg: int,
              finish: Callable[[int, dict[str, np.ndarray]], None]) -> None:
    """Solve the chunks ``todo`` on a dask.distributed cluster."""
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as das_completed
    except ImportError as e:  # pragma: no cover - optional extra
        raise RuntimeError("--scheduler needs dask.distributed (pip install 'hawheel[cluster]')"
                           ) from e
    client = address if not isinstance(address, str) else Client(address)
    own = isinstance(address, str)
    try:
        futs = [client.submit(solve_chunk, gd, all_k[bounds[c][0]:bounds[c][1]], n_seg,
                              pure=False) for c in todo]
        index = {f.key: c for f, c in zip(futs, todo, strict=True)}
        for f in das_completed(futs):
            finish(index[f.key], f.result())
    finally:
        if own:
            client.close()


def _cpu_count() -> int:
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def status_fractions(status: np.ndarray) -> dict[str, float]:
    """Fractions of solved / pruned / failed pairs."""
    n = max(len(status), 1)
    return {"solved_frac": float(np.sum(status == SOLVED) / n),
            "pruned_frac": float(np.sum(status == PRUNED) / n),
            "failed_frac": float(np.sum(status == FAILED) / n), "n": int(len(status))}
