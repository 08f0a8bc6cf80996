"""Real-time factor of the closed-loop simulator on thesis scenario 6.1.5c.

Target (issue 3): a 60 s scenario simulates at >= 50x real time on this 2-core machine.
Runs the scenario ``--repeat`` times (after one warm-up run that pays the imports and
first solver set-up) and prints, per configuration, the median wall time (and process
CPU time, less sensitive to other jobs on a shared machine), the simulated
time, the real-time factor (simulated / wall), and the shares of the MPC step
(``solve_ms``, measured by the controller) and of the simulator's own work (sensing,
lidar, integration, collision checks, logging). Last line: one JSON object.

    python benchmarks/sim_realtime.py [--repeat 3] [--scenario scenarios/thesis/6_1_5c.yaml]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from hawheel_core import sim
from hawheel_core.scenario import load_world

REPO = Path(__file__).resolve().parent.parent


def _measure(world, repeat: int) -> dict:
    sim.simulate(world, np.random.default_rng(world.seed))  # warm-up
    walls, cpus, mpcs, sims = [], [], [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        tr = sim.simulate(world, np.random.default_rng(world.seed))
        wall = time.perf_counter() - t0
        cpus.append(time.process_time() - c0)
        walls.append(wall)
        mpcs.append(float(np.sum(tr.solve_ms)) / 1e3)
        sims.append(len(tr.t) * world.mpc.tau)
    wall = statistics.median(walls)
    mpc = statistics.median(mpcs)
    simulated = sims[0]
    cpu = statistics.median(cpus)
    return {"wall_s": wall, "cpu_s": cpu, "simulated_s": simulated,
            "realtime_factor": simulated / wall, "realtime_factor_cpu": simulated / cpu,
            "mpc_s": mpc, "sim_overhead_s": max(0.0, wall - mpc), "steps": int(round(
                simulated / world.mpc.tau)), "reached": bool(tr.reached)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "thesis" / "6_1_5c.yaml"))
    args = ap.parse_args()
    world = load_world(args.scenario)
    # the figure is for 60 s of simulated time
    world = dataclasses.replace(world, sim=dataclasses.replace(world.sim, duration=60.0))
    out = {}
    for label, lidar in (("lidar_on", True), ("lidar_off", False)):
        w = dataclasses.replace(world, sim=dataclasses.replace(world.sim, lidar=lidar))
        r = _measure(w, args.repeat)
        out[label] = r
        print(f"{label:9s}: {r['steps']} steps, {r['simulated_s']:.1f} s simulated in "
              f"{r['wall_s']:.3f} s wall (median of {args.repeat}) -> "
              f"{r['realtime_factor']:.1f}x real time ({r['realtime_factor_cpu']:.1f}x by CPU "
              f"time {r['cpu_s']:.3f} s); MPC {r['mpc_s']:.3f} s, "
              f"simulator {r['sim_overhead_s']:.3f} s", file=sys.stderr)
    on, off = out["lidar_on"], out["lidar_off"]
    print(json.dumps({
        "realtime_factor_6_1_5c": round(on["realtime_factor"], 2),
        "realtime_factor_6_1_5c_no_lidar": round(off["realtime_factor"], 2),
        "realtime_factor_6_1_5c_cpu": round(on["realtime_factor_cpu"], 2),
        "wall_s": round(on["wall_s"], 4),
        "simulated_s": round(on["simulated_s"], 2),
        "mpc_share": round(on["mpc_s"] / on["wall_s"], 3),
        "sim_overhead_ms_per_step": round(1e3 * on["sim_overhead_s"] / max(on["steps"], 1), 3),
        "lidar_ms_per_step": round(1e3 * (on["sim_overhead_s"] - off["sim_overhead_s"])
                                   / max(on["steps"], 1), 3),
        "target": 50.0,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
