"""Sweep one MPC parameter over a small benchmark suite and compare the outcomes.

    python examples/sweep_bench.py [--suite circle] [--param v_max]
        [--values 0.5,0.7,0.9] [--seeds 5] [--time-limit 30]

Each value is set with ``api.with_params`` (checked against the parameter's declared
bounds, as in a scenario file) on every scene of the suite; the MPC chair runs each
episode through the one closed loop (``sim.simulate``). Prints one row per value:
successes, collisions, time-outs and the mean time of the successful episodes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from hawheel_core import api
from hawheel_core.bench.episode import Outcome, run_episode
from hawheel_core.bench.scenes import make_scene


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="circle", help="circle, square, corridor, doorway ...")
    ap.add_argument("--param", default="v_max", help="an mpc parameter (see hawheel schema)")
    ap.add_argument("--values", default="0.5,0.7,0.9", help="comma-separated values")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 of the suite")
    ap.add_argument("--time-limit", type=float, default=None, help="episode cap [s]")
    args = ap.parse_args(argv)

    values = [float(v) for v in args.values.split(",")]
    rows = []
    for value in values:
        outcomes, times = [], []
        for seed in range(args.seeds):
            scene = make_scene(args.suite, seed)
            try:
                world = api.with_params(scene.world, mpc={args.param: value})
            except api.ScenarioError as exc:  # unknown parameter or value out of bounds
                raise SystemExit(str(exc)) from None
            scene = dataclasses.replace(scene, world=world)
            if args.time_limit is not None:
                scene = dataclasses.replace(scene, time_limit=args.time_limit)
            ep = run_episode(scene, "mpc")
            outcomes.append(ep.outcome)
            if ep.outcome is Outcome.SUCCESS:
                times.append(ep.end_t)
        rows.append({args.param: value, "episodes": len(outcomes),
                     **{o.value: outcomes.count(o) for o in
                        (Outcome.SUCCESS, Outcome.COLLISION, Outcome.TIMEOUT)},
                     "mean_time_s": float(np.mean(times)) if times else None})
    print(f"{args.suite}, seeds 0-{args.seeds - 1}, mpc.{args.param}:")
    for r in rows:
        print(f"  {r[args.param]:>6g}: {r['success']} success, {r['collision']} collision, "
              f"{r['timeout']} timeout, mean time "
              + (f"{r['mean_time_s']:.1f} s" if r["mean_time_s"] is not None else "-"))
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
