"""Ride comfort of the planned-and-tracked chair (issue 14): no stop-and-go.

Routes in the default building (``scenarios/default.yaml``): its own start and goal,
thesis 6.2d (``scenarios/thesis/6_2d.yaml``) and three more start/goal pairs across
the building. Each is planned (``api.plan``, the scenario's planner settings and
seed) and tracked by the MPC (``mpc.reference: trajectory``, the default; with
``--waypoints`` also the thesis's waypoint regulation on the same plan). Per run:
reached, contacts, speed dips while cruising (a fall of >= 0.15 m/s below the last
3 s's maximum that recovers, ``metrics.speed_dips``), speed std while cruising, RMS
and peak jerk of C (planar), peak planar acceleration of C, time to goal.

Then ``hawheel bench SUITE`` for each of ``--suites`` (default circle; ``--bench-seeds``
episodes from ``--first-seed``) for the MPC and the ORCA chair: their mean RMS jerk of
C (``bench.metrics`` ``jerk_rms``) and the MPC's success; the benchmark's MPC has no
plan (``bench.episode.BENCH_REFERENCE``, the line reference; ``--bench-reference``).

Targets: every run reaches its goal without contact, <= 1 speed dip while cruising,
RMS jerk of C <= 0.6 m/s^3; in every suite run the MPC's RMS jerk <= 1.5 x the ORCA
chair's on the same seeds. Prints a table, then one JSON object (last line).

``--held-out``: instead, the routes nobody tuned on (``HELD_OUT``), with
``--shift DT`` every walker started ``DT`` s later along their path (``position + DT
velocity``; negative: earlier), the same targets.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hawheel_core import api, sim  # noqa: E402
from hawheel_core.metrics import compute_metrics  # noqa: E402
from hawheel_core.scenario import load_world  # noqa: E402

#: Extra start poses (x, y, heading) and goal centres in the default building.
ROUTES = {
    "sw_to_ne": ((1.0, 2.0, 0.0), (17.5, 16.5)),
    "ne_to_sw": ((18.0, 18.0, math.pi), (2.5, 2.5)),
    "hall_w_to_e": ((1.0, 10.0, 0.0), (18.5, 10.5)),
}
#: Held-out start poses and goals (``--held-out``), checked but never tuned on (e_to_w,
#: (18.5, 10.5) -> (1.5, 10), is left out: a walker starts on its start pose).
HELD_OUT = {
    "se_to_nw": ((17.0, 3.0, math.pi), (1.5, 17.5)),
    "nw_to_ne": ((1.0, 18.0, 0.0), (17.5, 16.5)),
    "ne_to_se": ((18.0, 18.0, -math.pi / 2), (17.0, 3.0)),
    "sw_to_nw": ((1.0, 2.0, math.pi / 2), (1.5, 17.5)),
    "se_to_sw": ((17.0, 3.0, math.pi), (2.5, 2.5)),
    "ne_to_nw": ((18.0, 18.0, math.pi), (1.5, 17.5)),
    "sw_to_se": ((1.5, 2.5, 0.0), (17.5, 2.5)),
    "se_to_ne": ((17.5, 2.5, math.pi / 2), (17.5, 17.5)),
    "hall_e_to_sw": ((18.5, 8.5, math.pi), (2.5, 4.0)),
}
DIP_TARGET, JERK_TARGET, RATIO_TARGET = 1, 0.6, 1.5


def _shifted(world, dt: float):
    """``world`` with every walker ``dt`` [s] further along their path."""
    peds = tuple(replace(p, position=np.asarray(p.position) + dt * np.asarray(p.velocity))
                 for p in world.pedestrians)
    return replace(world, pedestrians=peds)


def _worlds(held_out: bool = False, shift: float = 0.0) -> dict:
    base = load_world(ROOT / "scenarios" / "default.yaml")
    out = ({} if held_out else
           {"default": base, "6.2d": load_world(ROOT / "scenarios" / "thesis" / "6_2d.yaml")})
    for name, (pose, goal) in (HELD_OUT if held_out else ROUTES).items():
        gp = base.global_planner
        gr = replace(gp.goal_region, center=goal)
        out[name] = replace(base, name=f"default building {name}",
                            robot=replace(base.robot, pose=np.array(pose, float)),
                            global_planner=replace(gp, goal_region=gr))
    return {k: _shifted(w, shift) for k, w in out.items()} if shift else out


def _ride(world, plan, reference: str) -> dict:
    w = replace(world, mpc=replace(world.mpc, reference=reference),
                sim=replace(world.sim, lidar=False))
    tr = sim.simulate(w, np.random.default_rng(w.seed), plan=plan)
    m = compute_metrics(tr, w)
    return {"reached": bool(tr.reached), "contacts": len(tr.contacts),
            "at_fault": m["collisions_at_fault"], "dips": m["speed_dips"],
            "speed_std": m["speed_std_cruise_mps"], "jerk_rms": m["jerk_c_rms_mps3"],
            "jerk_peak": m["jerk_c_peak_mps3"], "accel_peak": m["planar_accel_peak_mps2"],
            "time_s": m["time_to_goal_s"], "infeasible": m["infeasible_steps"]}


def _bench(suite: str, seeds: list[int], reference: str | None = None) -> dict:
    from hawheel_core.bench import episode
    from hawheel_core.bench.runner import run_suite

    if reference:
        episode.BENCH_REFERENCE = reference

    res = run_suite(suite, seeds, ("mpc", "orca"), progress=True, plots=False)
    s = res["summary"]
    return {"seeds": [seeds[0], seeds[-1]], "mpc_jerk_rms": s["mpc"]["jerk_rms"],
            "orca_jerk_rms": s["orca"]["jerk_rms"], "mpc_success": s["mpc"]["success"],
            "mpc_collision": s["mpc"]["collision"],
            "ratio": s["mpc"]["jerk_rms"] / s["orca"]["jerk_rms"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--waypoints", action="store_true",
                    help="also track each plan with the thesis's waypoint regulation")
    ap.add_argument("--bench-seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--routes", default="", help="comma-separated subset of the routes")
    ap.add_argument("--suites", default="circle",
                    help="comma-separated benchmark suites for the jerk ratio")
    ap.add_argument("--bench-reference", choices=("waypoints", "line"), default=None,
                    help="the benchmark MPC's mpc.reference (default: bench.episode's)")
    ap.add_argument("--held-out", action="store_true",
                    help="the held-out routes (HELD_OUT) instead of the benchmark's")
    ap.add_argument("--shift", type=float, default=0.0,
                    help="start every walker this many seconds later along their path")
    args = ap.parse_args(argv)
    worlds = _worlds(args.held_out, args.shift)
    if args.routes:
        worlds = {k: v for k, v in worlds.items() if k in args.routes.split(",")}
    rows = {}
    for name, world in worlds.items():
        t0 = time.perf_counter()
        plan = api.plan(world, rng=np.random.default_rng(world.seed))
        print(f"{name}: planned in {time.perf_counter() - t0:.1f} s (found {plan.found})",
              file=sys.stderr, flush=True)
        if not plan.found:
            rows[name] = {"trajectory": {"reached": False, "plan_found": False}}
            continue
        rows[name] = {"trajectory": _ride(world, plan, "trajectory")}
        if args.waypoints:
            rows[name]["waypoints"] = _ride(world, plan, "waypoints")
        for ref, r in rows[name].items():
            print(f"  {ref:10s} reached {r['reached']} contacts {r['contacts']} dips "
                  f"{r['dips']} std {r['speed_std']:.3f} jerk rms {r['jerk_rms']:.2f} peak "
                  f"{r['jerk_peak']:.2f} accel peak {r['accel_peak']:.2f} time {r['time_s']}",
                  flush=True)
    seeds = list(range(args.first_seed, args.first_seed + args.bench_seeds))
    bench = {}
    for suite in (args.suites.split(",") if args.bench_seeds > 0 else []):
        b = bench[suite] = _bench(suite, seeds, args.bench_reference)
        print(f"{suite} seeds {seeds[0]}-{seeds[-1]}: MPC success {b['mpc_success']:.2f}, "
              f"jerk rms {b['mpc_jerk_rms']:.2f}, ORCA {b['orca_jerk_rms']:.2f}, "
              f"ratio {b['ratio']:.2f}", flush=True)
    tr = [r["trajectory"] for r in rows.values()]
    ok = {
        "all_reached_without_contact": all(r["reached"] and r.get("contacts", 1) == 0
                                           for r in tr),
        "dips_ok": all(r.get("dips", 99) <= DIP_TARGET for r in tr),
        "jerk_ok": all((r.get("jerk_rms") or 99) <= JERK_TARGET for r in tr),
        "bench_ratio_ok": (all(b["ratio"] <= RATIO_TARGET for b in bench.values())
                           if bench else None),  # None: no suite run
    }
    print(json.dumps({"routes": rows, "bench": bench, "targets": ok}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
