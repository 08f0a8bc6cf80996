"""Peak memory of the global planner on the 6.2a map (SPEC 5: wheelchair DB <= 300 MB;
issue 20: thesis DB <= 1 GB; ``cold`` is also the first plan of a fresh clone).

Each case runs in a fresh subprocess (so one case's memory never counts in another's):

* ``rrt``: one RRT* plan (the scenario's iterations, seed 0), caches warm
  (swept cells and run geometry read from ``HAWHEEL_CACHE`` / ~/.cache/hawheel);
* ``exact``: one exact lattice plan, caches warm;
* ``fresh``: one RRT* plan with ``HAWHEEL_CACHE`` pointed at an empty temporary folder,
  so the swept cells and the run geometry are built (and written) first;
* ``cold``: ``fresh`` with ``NUMBA_CACHE_DIR`` empty too (a fresh machine: the compiled
  kernels are compiled, not loaded).

Before the warm cases, one short plan in a throwaway process fills the caches (swept
cells, run geometry, numba's compiled kernels), so a code change that recompiles a kernel
does not count in the warm figures; before ``fresh``, a second one with an empty
``HAWHEEL_CACHE`` compiles the kernels only a build runs (the bounds' tiles of a fresh
run geometry: without it the first ``fresh`` run after a kernel change measured 293 MB
and the later ones 277 MB; compiling is what ``cold`` measures). ``--no-warmup`` skips
both.

A case goes through the steps ``api.plan`` takes (database, layers, swept cells, problem,
search, plan), recording after each the process's peak RSS so far (``ru_maxrss``) and its
current RSS; a second run of the same case under ``tracemalloc`` (slower, not used for
the RSS figures) gives each step's traced peak and the biggest live allocations by source
line after the search. The plan's cost and a digest of its path are printed too, so a
memory change can be checked not to change the plan. CPU time (``time.process_time``)
and the load average go with every figure: the machine is shared. The last line is one
JSON object.

    python benchmarks/memory.py [--cases rrt,exact,fresh,cold] [--database wheelchair]
        [--iterations N] [--no-trace] [--no-warmup]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SCENARIO = ROOT / "scenarios" / "thesis" / "6_2a.yaml"
TOP = 12


def _rss_mb() -> tuple[float, float, float, float]:
    """(peak RSS so far, current RSS, its anonymous part, its file-backed part) [MB]."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kb = {}
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(("VmRSS:", "RssAnon:", "RssFile:")):
                kb[line.split(":")[0]] = int(line.split()[1])
    return peak, kb["VmRSS"] / 1024, kb["RssAnon"] / 1024, kb["RssFile"] / 1024


def child(case: str, database: str, iterations: int | None, trace: bool) -> dict:
    """Run one case in this (fresh) process; returns its figures."""
    import tracemalloc

    if trace:
        tracemalloc.start(1)
    steps: list[dict] = []
    c_start = time.process_time()
    w_start = time.perf_counter()

    def step(name: str) -> None:
        peak, cur, anon, file = _rss_mb()
        row = {"step": name, "peak_rss_mb": round(peak, 1), "rss_mb": round(cur, 1),
               "anon_mb": round(anon, 1), "file_mb": round(file, 1),
               "cpu_s": round(time.process_time() - c_start, 2),
               "wall_s": round(time.perf_counter() - w_start, 2)}
        if trace:
            tcur, tpeak = tracemalloc.get_traced_memory()
            row.update(traced_mb=round(tcur / 2**20, 1), traced_peak_mb=round(tpeak / 2**20, 1))
            tracemalloc.reset_peak()
        steps.append(row)

    import dataclasses

    import numpy as np

    from hawheel_core import api
    from hawheel_core.maps import build_layered_map
    from hawheel_core.primitives.footprint import wait_for_cache_writes
    from hawheel_core.rrt.planner import problem_for_world, search, to_plan
    from hawheel_core.scenario import load_world

    world = load_world(SCENARIO)
    gp = dataclasses.replace(world.global_planner, database=database,
                             planner="lattice" if case == "exact" else "rrt")
    world = dataclasses.replace(world, global_planner=gp)
    step("import")
    db = api.planner_database(gp.database)
    step("database")
    layers = build_layered_map(world)
    step("layers")
    swept = api._swept_for(db, layers.resolution, world.robot.vehicle)
    step("swept_cells")
    pb = problem_for_world(world, gp, db, swept=swept, layers=layers)
    step("problem")
    res = search(pb, gp, float(db.grid.v_max), np.random.default_rng(world.seed),
                 iterations=iterations)
    step("search")
    top = []
    if trace:
        snap = tracemalloc.take_snapshot()
        for st in snap.statistics("lineno")[:TOP]:
            fr = st.traceback[0]
            top.append({"where": f"{Path(fr.filename).name}:{fr.lineno}",
                        "mb": round(st.size / 2**20, 1), "blocks": st.count})
    p = to_plan(pb, res, db, gp, gp.planner)
    step("plan")
    wait_for_cache_writes()
    step("cache_written")
    path_digest = hashlib.sha256(np.ascontiguousarray(p.path).tobytes()).hexdigest()[:16]
    out = {"case": case, "trace": trace, "database": database, "found": bool(p.found),
           "cost": float(p.cost), "path_digest": path_digest, "iterations": p.iterations,
           "tree_nodes": p.tree_nodes, "peak_rss_mb": steps[-1]["peak_rss_mb"],
           "cpu_s": round(time.process_time() - c_start, 2), "steps": steps}
    if trace:
        out["top_after_search"] = top
    return out


def run_case(case: str, database: str, iterations: int | None, trace: bool) -> dict:
    """One case in a fresh interpreter (``fresh``: with an empty ``HAWHEEL_CACHE``)."""
    env = dict(os.environ)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", case,
           "--database", database]
    if iterations is not None:
        cmd += ["--iterations", str(iterations)]
    if trace:
        cmd.append("--trace")
    from hawheel_core.jit import cache_root as jit_cache_root

    with tempfile.TemporaryDirectory(prefix="hawheel-mem-") as tmp:
        if case in ("fresh", "cold"):
            env["HAWHEEL_CACHE"] = str(Path(tmp) / "hawheel")
        # numba's cache sits under HAWHEEL_CACHE by default (hawheel_core.jit): ``fresh``
        # keeps this machine's, ``cold`` starts from an empty one
        env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba") if case == "cold" \
            else os.environ.get("NUMBA_CACHE_DIR", str(jit_cache_root()))
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"case {case} failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="rrt,exact,fresh,cold")
    ap.add_argument("--database", default="wheelchair")
    ap.add_argument("--iterations", type=int, default=None,
                    help="RRT* iterations (default: the scenario's)")
    ap.add_argument("--no-trace", action="store_true", help="skip the tracemalloc runs")
    ap.add_argument("--no-warmup", action="store_true",
                    help="measure the warm cases without filling the caches first")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.database, args.iterations, args.trace)))
        return 0
    load_before = os.getloadavg()
    print(f"load average before: {load_before[0]:.2f} {load_before[1]:.2f} "
          f"{load_before[2]:.2f} on {os.cpu_count()} cores", flush=True)
    out: dict = {"database": args.database, "load_average_before": load_before[0]}
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    if not args.no_warmup and {"rrt", "exact", "fresh"} & set(cases):
        w = run_case("rrt", args.database, 2000, trace=False)
        print(f"warm-up plan (2000 iterations, fills the caches): CPU {w['cpu_s']:.1f} s",
              flush=True)
    if not args.no_warmup and "fresh" in cases:
        w = run_case("fresh", args.database, 2000, trace=False)
        print(f"warm-up fresh plan (2000 iterations, compiles the build's kernels): CPU "
              f"{w['cpu_s']:.1f} s", flush=True)
    for case in cases:
        r = run_case(case, args.database, args.iterations, trace=False)
        print(f"{case}: peak RSS {r['peak_rss_mb']:.0f} MB, CPU {r['cpu_s']:.1f} s, wall "
              f"{r['steps'][-1]['wall_s']:.1f} s, cost "
              f"{r['cost']:.4f}, path {r['path_digest']}", flush=True)
        for s in r["steps"]:
            print(f"  {s['step']:<14} peak {s['peak_rss_mb']:7.1f} MB  now {s['rss_mb']:7.1f} MB"
                  f" (anon {s['anon_mb']:6.1f}, file {s['file_mb']:5.1f})"
                  f"  cpu {s['cpu_s']:6.2f} s  wall {s['wall_s']:6.2f} s", flush=True)
        out[f"{case}_peak_rss_mb"] = r["peak_rss_mb"]
        out[f"{case}_cpu_s"] = r["cpu_s"]
        out[f"{case}_wall_s"] = r["steps"][-1]["wall_s"]
        out[f"{case}_cost"] = r["cost"]
        out[f"{case}_path_digest"] = r["path_digest"]
        out[f"{case}_steps"] = {s["step"]: s["peak_rss_mb"] for s in r["steps"]}
        if not args.no_trace:
            t = run_case(case, args.database, args.iterations, trace=True)
            print(f"  tracemalloc run (peak RSS {t['peak_rss_mb']:.0f} MB with tracing):",
                  flush=True)
            for s in t["steps"]:
                print(f"    {s['step']:<14} traced peak {s['traced_peak_mb']:7.1f} MB  "
                      f"live {s['traced_mb']:7.1f} MB", flush=True)
            print("    biggest live allocations after the search:", flush=True)
            for a in t["top_after_search"]:
                print(f"      {a['mb']:7.1f} MB  {a['where']} ({a['blocks']} blocks)",
                      flush=True)
            out[f"{case}_traced_steps"] = {s["step"]: s["traced_peak_mb"] for s in t["steps"]}
            out[f"{case}_top"] = t["top_after_search"][:6]
    out["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
