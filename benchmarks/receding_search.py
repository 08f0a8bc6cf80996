"""Search or MPC? The receding-horizon search chair on ETH/UCY (issue 15).

Runs the benchmark's ``ethucy`` episodes (or any suite) with
:class:`~hawheel_core.oracle.receding.RecedingSearchChair`: every ``K`` steps the
oracle's space-time A* over the people's constant-velocity prediction (bodies growing
by ``--growth``) for a horizon ``H``, the first ``K`` commands executed through the loop
(``sim.simulate``, which judges contacts as for every planner). Per configuration:
success / collision / at fault / time-out, per scene, contact classes
(``predict_split.contact_fields``) and the per-search wall time [ms] (median,
p99, max). The last line is one JSON object.

    PYTHONPATH=. python benchmarks/receding_search.py --seeds 96 --first-seed 0 \\
        --horizons 4,6,8 --replans 1,3,5 [--growth 0.2] [--nodes 20000] [--out DIR]
    # the search's motion, the MPC's when no search motion is clear:
    PYTHONPATH=. python benchmarks/receding_search.py --horizons 4 --growth 0.2 \\
        --mpc-fallback --nodes 500 [--strict --no-relax] [--smooth] [--near-w 1]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world, outcome_of
from hawheel_core.bench.scenes import make_scene
from hawheel_core.oracle.receding import (
    RecedingSearchChair,
    RecedingSpec,
    search_or_mpc_chair,
    step_stats,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from predict_split import contact_fields, summary, write_episodes  # noqa: E402


def run_one(suite: str, seed: int, spec: RecedingSpec, mpc_fallback: bool = False
            ) -> dict[str, Any]:
    """One episode of the search chair (``mpc_fallback``: the MPC's command when no
    search motion is clear, ``SearchOrMpcChair``): its record."""
    scene = make_scene(suite, seed)
    world = episode_world(scene, "mpc")  # the loop's settings; the chair is ours
    chair: RecedingSearchChair
    if mpc_fallback:  # as ``hawheel bench --planners search_mpc`` with spec SEARCH_MPC
        chair = search_or_mpc_chair(world, spec)
    else:
        chair = RecedingSearchChair(world.mpc, world.robot.vehicle,
                                    np.asarray(scene.goal, float), float(scene.goal_radius),
                                    int(world.sim.substeps), spec)
    t0 = time.process_time()
    tr = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
    outcome, end_t = outcome_of(tr, scene.time_limit)
    v = np.abs(np.asarray(tr.speed, float))
    rec: dict[str, Any] = {
        "suite": suite, "seed": seed, "label": scene.label, "outcome": outcome.value,
        "fault": str(tr.contacts[0].fault) if tr.contacts else "", "end_t": round(end_t, 2),
        "cpu_s": round(time.process_time() - t0, 2), "mean_speed": round(float(v.mean()), 3),
        "searches": len(chair.search_ms), "search_ms": [round(x, 3) for x in chair.search_ms],
        "unclear": int(sum(o != 0 for o in chair.outcomes)),
        "relaxed": int(sum(o >= 10 for o in chair.outcomes)),
        "mpc_steps": int(getattr(chair, "mpc_steps", 0))}
    if tr.contacts:
        rec.update(contact_fields(tr, world.robot.vehicle))
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="ethucy")
    ap.add_argument("--seeds", type=int, default=24)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--horizons", default="6", help="horizons H [s], comma-separated")
    ap.add_argument("--replans", default="1", help="steps K between searches")
    ap.add_argument("--growth", type=float, default=RecedingSpec.growth)
    ap.add_argument("--margin", type=float, default=RecedingSpec.margin)
    ap.add_argument("--nodes", type=int, default=RecedingSpec.max_nodes)
    ap.add_argument("--cell", type=float, default=RecedingSpec.cell, help="pruning cell [m]")
    ap.add_argument("--n-theta", type=int, default=RecedingSpec.n_theta)
    ap.add_argument("--h-weight", type=float, default=RecedingSpec.h_weight)
    ap.add_argument("--partial", type=float, default=RecedingSpec.partial_s,
                    help="a budget-spent search clear this long [s] counts as clear")
    ap.add_argument("--lane-w", type=float, default=RecedingSpec.lane_w,
                    help="cost [s/s] of standing in a person's predicted lane")
    ap.add_argument("--lane-s", type=float, default=RecedingSpec.lane_s)
    ap.add_argument("--lane-r", type=float, default=RecedingSpec.lane_r)
    ap.add_argument("--near-w", type=float, default=RecedingSpec.near_w,
                    help="cost [s/s] of a predicted body touching the footprint, falling "
                         "to 0 at --near-r [m]")
    ap.add_argument("--near-r", type=float, default=RecedingSpec.near_r)
    ap.add_argument("--smooth", action="store_true",
                    help="turn rate and acceleration change by one quantum a step")
    ap.add_argument("--fine", type=float, default=RecedingSpec.fine_s,
                    help="steps of one period up to this time ahead [s], then --hold")
    ap.add_argument("--hold", type=int, default=RecedingSpec.hold)
    ap.add_argument("--keep", action="store_true",
                    help="keep the last clear motion's rest while it stays clear")
    ap.add_argument("--no-relax", action="store_true", help="no second, bare search")
    ap.add_argument("--mpc-fallback", action="store_true",
                    help="the MPC's command when no search motion is clear")
    ap.add_argument("--brake", action="store_true", help="slow down when nothing is clear")
    ap.add_argument("--strict", action="store_true",
                    help="--mpc-fallback: the MPC also when a motion is clear of the bare "
                         "prediction only")
    ap.add_argument("--out", type=Path, default=None, help="write episodes.jsonl here")
    a = ap.parse_args(argv)
    specs = [RecedingSpec(horizon_s=float(h), replan=int(k), growth=a.growth, margin=a.margin,
                          max_nodes=a.nodes, h_weight=a.h_weight,
                          relax=not a.no_relax, brake=a.brake, strict=a.strict,
                          cell=a.cell, n_theta=a.n_theta, partial_s=a.partial,
                          lane_w=a.lane_w, lane_s=a.lane_s, lane_r=a.lane_r,
                          near_w=a.near_w, near_r=a.near_r, smooth=a.smooth,
                          fine_s=a.fine, hold=a.hold, keep=a.keep)
             for h, k in itertools.product(a.horizons.split(","), a.replans.split(","))]
    res: dict[str, Any] = {"suite": a.suite, "first_seed": a.first_seed, "seeds": a.seeds,
                           "configs": []}
    recs_all = []
    for spec in specs:
        tag = f"H{spec.horizon_s:g}_K{spec.replan}"
        recs = []
        for i, seed in enumerate(range(a.first_seed, a.first_seed + a.seeds)):
            r = run_one(a.suite, seed, spec, a.mpc_fallback)
            r["config"] = tag
            recs.append(r)
            print(f"[{tag} {i + 1}/{a.seeds}] {r['seed']} {r['label']}: {r['outcome']} "
                  f"{r['fault']} {r['end_t']} s, {r['cpu_s']} s CPU", file=sys.stderr)
        ms = [x for r in recs for x in r["search_ms"]]
        s = summary(recs)
        s.update({"config": tag, "spec": spec.__dict__, "search": step_stats(ms),
                  "cpu_s": round(sum(r["cpu_s"] for r in recs), 1)})
        res["configs"].append(s)
        print(f"{tag}: success {s['success']:.3f} collision {s['collision']:.3f} at fault "
              f"{s['at_fault']:.3f} time-out {s['timeout']:.3f}; search median "
              f"{s['search']['median_ms']:.1f} p99 {s['search']['p99_ms']:.1f} ms  {s['scenes']}")
        recs_all += recs
    write_episodes(a.out, recs_all)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
