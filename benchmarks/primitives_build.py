"""Benchmark: build a fixed random slice of a primitive grid's representative pairs.

The slice is ``--pairs // 128`` whole build chunks (128 consecutive representatives
each) drawn with a fixed seed.

Prints solves per second per core (pairs / CPU seconds of the solving processes, so
a loaded machine does not distort it; the wall-clock rate is printed too), the
solved / pruned / failed fractions and the projected full-database time on
``--cores`` cores. Last line: one JSON object.

    python benchmarks/primitives_build.py [--profile thesis] [--pairs 2000] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.build import build_database, rep_keys
from hawheel_core.primitives.database import read_file


def _cpu() -> float:
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", choices=sorted(pg.PROFILES), default="thesis")
    ap.add_argument("--pairs", type=int, default=2000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cores", type=int, default=2, help="cores of the projection")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    g = pg.PROFILES[args.profile]()
    t0 = time.perf_counter()
    keys = rep_keys(g)
    t_keys = time.perf_counter() - t0
    # A fixed random set of whole chunks (contiguous representatives, as in the real
    # build, where neighbouring pairs warm-start each other).
    rng = np.random.default_rng(args.seed)
    chunk = 128
    n_chunks = max(1, min(args.pairs, len(keys)) // chunk)
    starts = np.sort(rng.choice(max(len(keys) // chunk, 1), size=n_chunks, replace=False))
    pick = np.concatenate([keys[s * chunk:(s + 1) * chunk] for s in starts])
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "slice.npz"
        c0, w0 = _cpu(), time.perf_counter()
        build_database(g, out, workers=args.workers, keys=pick, chunk_size=chunk)
        cpu, wall = _cpu() - c0, time.perf_counter() - w0
        _, reps = read_file(out)
    st = reps.status
    n = len(st)
    rate = n / max(cpu, 1e-9)
    res = {
        "profile": args.profile, "pairs": n, "representatives_full": int(len(keys)),
        "workers": args.workers, "cpu_s": round(cpu, 2), "wall_s": round(wall, 2),
        "wall_pairs_per_s": round(n / wall, 2),
        "solves_per_s_per_core": round(rate, 2),
        "solved_frac": round(float(np.mean(st == 0)), 4),
        "pruned_frac": round(float(np.mean(st == 1)), 4),
        "failed_frac": round(float(np.mean(st == 2)), 4),
        "projected_full_build_min": round(len(keys) / (rate * args.cores) / 60, 1),
        "median_duration_s": round(float(np.nanmedian(reps.duration)), 3),
        "key_enumeration_s": round(t_keys, 2),
    }
    print(f"{args.profile}: {n} representative pairs of {len(keys)} in {wall:.1f} s wall, "
          f"{cpu:.1f} s CPU ({args.workers} workers)", file=sys.stderr)
    print(f"  {rate:.1f} solves/s per core; solved {res['solved_frac']:.2%}, pruned "
          f"{res['pruned_frac']:.2%}, failed {res['failed_frac']:.2%}", file=sys.stderr)
    print(f"  projected full build on {args.cores} cores: "
          f"{res['projected_full_build_min']} min", file=sys.stderr)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
