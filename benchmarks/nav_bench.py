"""Navigation benchmark: CrowdNav circle crossing, 5 humans, chair v_max 0.7 m/s.

Two conditions: humans (ORCA) *seeing* the chair (suite ``circle``) and *ignoring* it
(``circle_blind``). Prints success, collision and timeout rates, mean time to goal and
the intimate-space time share per planner and condition, checks the MPC against the
targets of issue 7, and ends with one JSON line.

Targets (MPC): seeing: success >= 0.99, no collision, mean time <= 14 s; ignoring:
success >= 0.90, collisions <= 0.05; both: intimate-space time <= 1 %.

    python benchmarks/nav_bench.py [--seeds 500] [--first-seed 0]
                                   [--planners mpc,orca,sf,straight] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from hawheel_core.bench.runner import run_suite

CONDITIONS = (("seeing", "circle"), ("ignoring", "circle_blind"))


def targets(cond: str, s: dict[str, float]) -> dict[str, bool]:
    """Whether the MPC meets each target of the condition."""
    out = {"intimate_le_1pct": s["intimate_space_frac"] <= 0.01}
    if cond == "seeing":
        out["success_ge_0.99"] = s["success"] >= 0.99
        out["no_collision"] = s["collision"] == 0.0
        t = s["time_to_goal_s"]
        out["time_le_14s"] = math.isfinite(t) and t <= 14.0
    else:
        out["success_ge_0.90"] = s["success"] >= 0.90
        out["collision_le_0.05"] = s["collision"] <= 0.05
    return out


def mpc_version() -> str:
    """HEAD commit, with ``+dirty`` when the MPC's files differ from it."""
    repo = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=repo, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "hawheel_core/mpc"], cwd=repo,
                               check=True, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=500)
    ap.add_argument("--first-seed", type=int, default=0,
                    help="first seed (judge on seeds nobody tuned on)")
    ap.add_argument("--planners", default="mpc,orca,sf,straight")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None, help="also write each suite's reports under DIR/")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--realtime", action="store_true",
                    help="keep the MPC's QP wall-time cap (load-dependent results)")
    args = ap.parse_args(argv)
    planners = [p for p in args.planners.split(",") if p]
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    result: dict[str, object] = {"seeds": args.seeds, "first_seed": args.first_seed,
                                 "humans": 5, "v_max": 0.7,
                                 "realtime": args.realtime, "mpc_version": mpc_version()}
    t0 = time.perf_counter()
    for cond, suite in CONDITIONS:
        out = f"{args.out}/{suite}" if args.out else None
        res = run_suite(suite, seeds, planners, workers=args.workers, out=out,
                        progress=not args.quiet, plots=out is not None,
                        realtime=args.realtime)
        print(f"\n== circle crossing, humans {cond} the chair (seeds {seeds[0]}-{seeds[-1]}) ==")
        print(f"{'planner':10s} {'success':>8s} {'collision':>9s} {'timeout':>8s} "
              f"{'time [s]':>9s} {'intimate':>9s} {'at fault':>8s} {'unseen':>7s} "
              f"{'struck':>7s} "
              f"{'jerk':>5s} {'p99 ms':>7s}")
        cond_out: dict[str, object] = {}
        for p, s in res["summary"].items():
            print(f"{p:10s} {s['success']:8.3f} {s['collision']:9.3f} {s['timeout']:8.3f} "
                  f"{s['time_to_goal_s']:9.2f} {100 * s['intimate_space_frac']:8.2f}% "
                  f"{s['collision_at_fault']:8.3f} {s['collision_unseen']:7.3f} "
                  f"{s['collision_struck']:7.3f} "
                  f"{s['jerk_rms']:5.2f} {s['solve_ms_p99']:7.1f}")
            cond_out[p] = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                           for k, v in s.items()}
        if "mpc" in res["summary"]:
            tg = targets(cond, res["summary"]["mpc"])
            cond_out["mpc_targets"] = tg
            bad = [r for r in res["records"] if r["planner"] == "mpc"
                   and r["outcome"] != "success"]
            cond_out["mpc_failed_seeds"] = {
                o: [r["seed"] for r in bad if r["outcome"] == o]
                for o in ("collision", "timeout", "error")}
            print("mpc targets: " + ", ".join(f"{k} {'ok' if v else 'MISSED'}"
                                              for k, v in tg.items()))
            for o, seeds in cond_out["mpc_failed_seeds"].items():  # type: ignore[union-attr]
                if seeds:
                    print(f"mpc {o} seeds: {seeds[:40]}{' ...' if len(seeds) > 40 else ''}")
        result[cond] = cond_out
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    sys.stdout.flush()
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
