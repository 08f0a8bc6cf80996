"""Benchmark: build the swept cells of a primitive database (the first plan's setup).

Times ``footprint.compute_rep_cells`` (batched, ``sweep.py``) on the whole database
at one map resolution, ``--repeats`` times (median wall and CPU seconds, CPU from
``time.process_time`` of this process, all threads), once per ``--workers`` value,
then the one-at-a-time reference (``footprint.reference_rep_cells``) on
``--ref-sample`` random representatives, extrapolated to the database, and the
write / load time and size of the cache file, and the process's peak RSS. Last line:
one JSON object.

    python benchmarks/swept_build.py [--db wheelchair] [--res 0.1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hawheel_core.primitives.build import load_database
from hawheel_core.primitives.database import write_npz
from hawheel_core.primitives.footprint import reference_rep_cells
from hawheel_core.primitives.sweep import batched_rep_cells


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", default="wheelchair", help="database name or path")
    ap.add_argument("--res", type=float, default=0.1, help="map resolution [m]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--ref-sample", type=int, default=300,
                    help="representatives timed with the reference (0: skip)")
    args = ap.parse_args(argv)
    db, load_s, _ = _timed(lambda: load_database(args.db))
    vp = db.vehicle
    R = len(db.reps.key)
    print(f"{args.db}: {R} representatives, {db.table.n} primitives, res {args.res} m "
          f"(loaded in {load_s:.2f} s); load average {os.getloadavg()[0]:.2f}",
          file=sys.stderr)
    res: dict[str, object] = {"db": args.db, "res": args.res, "representatives": R,
                              "load_avg_start": round(os.getloadavg()[0], 2)}
    data = None
    for w in args.workers:
        walls, cpus = [], []
        for _ in range(args.repeats):
            data, wall, cpu = _timed(lambda w=w: batched_rep_cells(db, args.res, vp,
                                                                   workers=w))
            walls.append(wall)
            cpus.append(cpu)
        print(f"  batched, {w} thread(s): wall {', '.join(f'{x:.2f}' for x in walls)} s "
              f"(median {np.median(walls):.2f}), CPU {', '.join(f'{x:.2f}' for x in cpus)} s",
              file=sys.stderr)
        res[f"wall_s_{w}t"] = round(float(np.median(walls)), 2)
        res[f"cpu_s_{w}t"] = round(float(np.median(cpus)), 2)
    assert data is not None
    ip, cells, dwell = data
    res["cells"] = int(len(cells))
    res["cells_per_primitive_mean"] = round(float(np.mean(np.diff(ip)[db.table.rep])), 1)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "swept.npz"
        _, write_s, _ = _timed(lambda: write_npz(path, {"indptr": ip, "cells": cells,
                                                        "dwell": dwell}))

        def load():
            with np.load(path) as z:
                return z["indptr"], z["cells"], z["dwell"]

        _, read_s, _ = _timed(load)
        res.update(cache_mb=round(path.stat().st_size / 1e6, 1), cache_write_s=round(write_s, 2),
                   cache_read_s=round(read_s, 2))
    print(f"  {len(cells)} cells; cache file {res['cache_mb']} MB, written in {write_s:.2f} s, "
          f"read in {read_s:.2f} s", file=sys.stderr)
    if args.ref_sample:
        rng = np.random.default_rng(0)
        pick = np.sort(rng.choice(R, min(args.ref_sample, R), replace=False))
        _, wall, cpu = _timed(lambda: reference_rep_cells(db, args.res, vp, reps=pick))
        res["reference_full_s_est"] = round(wall * R / len(pick), 1)
        res["reference_ms_per_rep"] = round(1e3 * wall / len(pick), 2)
        print(f"  reference: {1e3 * wall / len(pick):.2f} ms per representative "
              f"({1e3 * cpu / len(pick):.2f} ms CPU), whole database ~{wall * R / len(pick):.0f} s",
              file=sys.stderr)
    res["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 0)
    res["load_avg_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
