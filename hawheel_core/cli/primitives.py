"""`hawheel primitives {build,info,verify}`: the motion-primitive database.

build   solve a grid profile (or a custom grid) into one .npz, in parallel, resumable.
info    JSON metadata and status counts on stdout.
verify  re-integrate every stored primitive; exit 1 on any failure.
convert rewrite a database (any format this hawheel reads) in the current format.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("primitives", help="build, inspect and verify motion-primitive databases",
                       description="Motion-primitive databases (SPEC 5).")
    ps = p.add_subparsers(dest="prim_command", metavar="ACTION")
    ps.required = True
    b = ps.add_parser("build", help="build a database file")
    b.add_argument("--profile", choices=("thesis", "wheelchair"), default="wheelchair")
    b.add_argument("--cell", type=float, help="lattice cell [m]")
    b.add_argument("--extent", type=int, help="end positions in [-extent, extent]^2 cells")
    b.add_argument("--headings", type=int, help="number of headings")
    b.add_argument("--speeds", type=str, help="comma-separated speeds [m/s]")
    b.add_argument("--a-max", type=float, dest="a_max", help="acceleration bound [m/s^2]")
    b.add_argument("--w-max", type=float, dest="w_max", help="angular speed bound [rad/s]")
    b.add_argument("--v-max", type=float, dest="v_max", help="speed bound [m/s]")
    b.add_argument("--r-a", type=float, dest="r_a", help="weight of a^2")
    b.add_argument("--r-w", type=float, dest="r_w", help="weight of w^2")
    b.add_argument("--t-max", type=float, dest="t_max", help="longest primitive [s]")
    b.add_argument("--out", required=True, help="output .npz")
    b.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    b.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    b.add_argument("--resume", action="store_true", help="reuse checkpoints of a killed build")
    b.add_argument("--chunk-size", type=int, default=None, dest="chunk_size",
                   help="pairs per chunk (checkpoint granularity)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.set_defaults(func=_build)
    i = ps.add_parser("info", help="JSON metadata and status counts")
    i.add_argument("file")
    i.set_defaults(func=_info)
    v = ps.add_parser("verify", help="re-integrate every primitive (exit 1 on any failure)")
    v.add_argument("file")
    v.add_argument("--strict", action="store_true",
                   help="also fail when some pair is neither solved nor pruned")
    v.set_defaults(func=_verify)
    c = ps.add_parser("convert", help="rewrite a database in the current file format")
    c.add_argument("file")
    c.add_argument("out")
    c.set_defaults(func=_convert)


def _err(msg: str) -> int:
    print(f"hawheel primitives: {msg}", file=sys.stderr)
    return 1


def _not_regular(path: str) -> bool:
    """True (after one line) when ``path`` exists but is a FIFO, device or directory
    (reading it would block or never end); a profile name that is no file passes."""
    import os
    import stat

    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    if stat.S_ISREG(mode):
        return False
    _err(f"{path}: not a regular file")
    return True


def _build(args: argparse.Namespace) -> int:
    from hawheel_core.primitives import grid as pg
    from hawheel_core.primitives.build import DEFAULT_CHUNK, build_database, tqdm_progress

    try:
        speeds = None if args.speeds is None else [float(s) for s in args.speeds.split(",")]
        g = pg.custom_grid(pg.PROFILES[args.profile](), cell=args.cell, extent=args.extent,
                          headings=args.headings, speeds=speeds, a_max=args.a_max,
                          w_max=args.w_max, v_max=args.v_max, r_a=args.r_a, r_w=args.r_w,
                          t_max=args.t_max)
    except ValueError as e:
        return _err(str(e))
    if args.workers is not None and args.workers < 1:
        return _err("--workers must be >= 1")
    from hawheel_core.cli.common import bad_out_file

    if bad_out_file("primitives build", args.out):
        return 1
    prog, close = (None, lambda: None) if args.no_progress else tqdm_progress(g.profile)
    t0 = time.perf_counter()
    try:
        build_database(g, args.out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, progress=prog,
                       chunk_size=args.chunk_size or DEFAULT_CHUNK)
    except (ValueError, RuntimeError, OSError) as e:
        close()
        return _err(str(e))
    close()
    print(json.dumps({"out": args.out, "seconds": round(time.perf_counter() - t0, 1),
                      **_summary(args.out)}))
    return 0


def _summary(path: str) -> dict:
    import os

    from hawheel_core.primitives.database import open_database

    db = open_database(path)
    return {"bytes": os.path.getsize(path), "representatives": len(db.reps.key),
            "primitives": db.table.n, "status": db.status_counts()}


def _info(args: argparse.Namespace) -> int:
    import os

    from hawheel_core.primitives.database import open_database

    if _not_regular(args.file):
        return 1
    try:
        db = open_database(args.file)
    except (ValueError, FileNotFoundError) as e:
        return _err(str(e))
    out = {"file": args.file, "bytes": os.path.getsize(db.path), **db.meta,
           "checksum": db.checksum, "representatives": len(db.reps.key),
           "primitives": db.table.n, "status": db.status_counts()}
    print(json.dumps(out, indent=2, sort_keys=True))
    return 0


def _verify(args: argparse.Namespace) -> int:
    import numpy as np

    from hawheel_core.primitives.database import SOLVED, open_database
    from hawheel_core.primitives.verify import check_reps

    if _not_regular(args.file):
        return 1
    try:
        db = open_database(args.file)
    except (ValueError, FileNotFoundError) as e:
        return _err(str(e))
    g, r = db.grid, db.reps
    s = np.flatnonzero(r.status == SOLVED)
    ok = check_reps(g, r.key[s], r.duration[s], r.a[s], r.w[s])
    # the stored cost is the solver's; format 2 stores the controls rounded to float32
    rel = 1e-9 if db.meta.get("format_version", 1) < 2 else 1e-6
    cost_ok = np.abs(r.cost[s] - (r.duration[s] + r.duration[s] / db.n_seg * np.sum(
        g.r_a * r.a[s] ** 2 + g.r_w * r.w[s] ** 2, axis=1))) <= rel * np.maximum(1, r.cost[s])
    bad = int(np.sum(~ok | ~cost_ok))
    counts = db.status_counts()
    print(json.dumps({"file": args.file, "verified": int(len(s)), "bad": bad,
                      "status": counts}))
    if bad:
        return _err(f"{bad} stored primitives fail verification")
    if args.strict and counts["failed"]:
        return _err(f"{counts['failed']} pairs neither solved nor pruned")
    return 0


def _convert(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    from hawheel_core.params import VehicleParams
    from hawheel_core.primitives.database import grid_from_dict, read_file, save_database

    if Path(args.out).resolve() == Path(args.file).resolve():
        return _err("convert: the output must be another file")
    from hawheel_core.cli.common import bad_out_file

    if bad_out_file("primitives convert", args.out, what="OUT"):
        return 1
    if _not_regular(args.file):
        return 1
    try:
        meta, reps = read_file(args.file)
    except (ValueError, FileNotFoundError) as e:
        return _err(str(e))
    extra = {k: v for k, v in meta.items() if k not in (
        "format", "format_version", "builder_version", "grid", "vehicle", "n_seg", "dt")}
    save_database(args.out, grid_from_dict(meta["grid"]), reps,
                  vehicle=VehicleParams(**meta["vehicle"]), n_seg=int(meta["n_seg"]),
                  extra_meta=extra)
    print(json.dumps({"file": args.file, "out": args.out, "bytes_in": os.path.getsize(args.file),
                      "bytes_out": os.path.getsize(args.out)}))
    return 0
