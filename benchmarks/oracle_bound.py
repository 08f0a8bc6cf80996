"""The oracle bound (issue 22): the achievable limit on a blind suite and each planner's gap.

Runs ``hawheel bench SUITE --planners oracle,...`` (``run_suite``), prints the oracle's
verdict counts (solved with a witness, certified infeasible, unknown), success
(achievable limit) and upper bound (proven), its search time per seed, each planner's
success relative to it, the seeds the oracle solves and the MPC does not, and seeds
where a planner contradicts the certificate (solved a certified infeasible seed or
arrived before the certified lower bound: must be none); then the
wall time of the run and the oracle's projected time for 500 seeds on ``workers``
unshared cores (mean search CPU time x 500 / workers). Last line: one JSON object.

    python benchmarks/oracle_bound.py [--suite circle_blind] [--seeds 100]
                                      [--first-seed 10000] [--planners oracle,mpc,orca]
                                      [--workers 2] [--out DIR]
    python benchmarks/oracle_bound.py --records DIR [DIR ...]

``--records`` runs nothing: it merges the ``episodes.jsonl`` of earlier ``hawheel bench``
runs of one suite (e.g. a long seed range run in parts) and reports the bound over all
of them, and the oracle's projected time for 500 seeds on 2 unshared cores.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from hawheel_core.bench.runner import run_suite
from hawheel_core.oracle.report import oracle_markdown, oracle_summary


def merged(dirs: list[str]) -> tuple[str, list[dict]]:
    """(suite, records) of the bench outputs ``dirs`` (one suite; a seed twice is refused)."""
    records, seen = [], set()
    for d in dirs:
        with open(os.path.join(d, "episodes.jsonl"), encoding="utf-8") as f:
            for line in f:
                r = json.loads(line)
                key = (r["planner"], r["seed"])
                if key in seen:
                    raise SystemExit(f"{d}: {key} is in two of the runs")
                seen.add(key)
                records.append(r)
    suites = {r["suite"] for r in records}
    if len(suites) != 1:
        raise SystemExit(f"the runs mix suites {sorted(suites)}")
    return suites.pop(), records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="circle_blind")
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=10000)
    ap.add_argument("--planners", default="oracle,mpc,orca")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    ap.add_argument("--records", nargs="+", default=None, metavar="DIR")
    a = ap.parse_args()
    if a.records:
        suite, records = merged(a.records)
        o = oracle_summary(records)
        if o is None:
            raise SystemExit("no oracle records in " + " ".join(a.records))
        print(oracle_markdown(o, suite))
        seeds = sorted({r["seed"] for r in records})
        proj = o["cpu_per_seed_s"]["mean"] * 500 / 2
        print(f"{len(seeds)} seeds {seeds[0]}..{seeds[-1]} from {len(a.records)} runs; oracle "
              f"CPU mean {o['cpu_per_seed_s']['mean']:.2f} s per seed -> 500 seeds "
              f"~{proj / 60:.1f} min on 2 unshared cores")
        print(json.dumps({"suite": suite, "seeds": len(seeds), "first_seed": seeds[0],
                          "last_seed": seeds[-1], **_figures(o),
                          "projected_500_seeds_min": proj / 60}))
        return
    planners = [p for p in a.planners.split(",") if p]
    if "oracle" not in planners:
        planners.insert(0, "oracle")
    t0 = time.perf_counter()
    res = run_suite(a.suite, range(a.first_seed, a.first_seed + a.seeds), planners,
                    workers=a.workers, out=a.out, progress=True, plots=False)
    wall = time.perf_counter() - t0
    o = res["oracle"]
    t, c = o["time_per_seed_s"], o["cpu_per_seed_s"]
    print(res["table"].split("#### oracle bound")[-1])
    load = os.getloadavg()[0]
    proj = c["mean"] * 500 / max(1, a.workers)  # CPU time: what an unshared core gives
    print(f"run: {a.seeds} seeds {a.first_seed}..{a.first_seed + a.seeds - 1}, planners "
          f"{','.join(planners)}, {a.workers} workers, {wall:.0f} s wall, load {load:.1f}; "
          f"oracle search wall mean {t['mean']:.2f} s, CPU mean {c['mean']:.2f} s per seed -> "
          f"500 seeds ~{proj / 60:.1f} min on {a.workers} unshared cores")
    out = {"suite": a.suite, "seeds": a.seeds, "first_seed": a.first_seed, **_figures(o),
           "projected_500_seeds_min": proj / 60, "wall_s": wall, "load": load}
    print(json.dumps(out))


def _figures(o: dict) -> dict:
    t, c = o["time_per_seed_s"], o["cpu_per_seed_s"]
    return {
        "oracle_success": o["success"], "upper_bound": o["upper_bound"],
        "certified_infeasible": len(o["infeasible"]), "unknown": len(o["unknown"]),
        "arrival_over_certified_s_mean": o["arrival_over_certified_s_mean"],
        "oracle_s_median": t["median"], "oracle_s_mean": t["mean"], "oracle_s_max": t["max"],
        "oracle_cpu_s_mean": c["mean"], "oracle_cpu_s_median": c["median"],
        "planners": {p: {k: d[k] for k in ("success", "relative", "gap")}
                     | {"beaten": len(d["beaten"]), "oracle_only": len(d["oracle_only"]),
                        "faster_than_bound": len(d["faster_than_bound"]),
                        "solved_unknown": len(d["beyond_solved"])}
                     for p, d in o["planners"].items()}}


if __name__ == "__main__":
    main()
