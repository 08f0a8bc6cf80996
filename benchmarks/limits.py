"""What the scenario size limits (``hawheel_core.scenario.models.MAX_*``) cost at their
worst: the closed loop's time per controller step with one dimension at its limit, and
the run time that gives over the most steps a run may have (``MAX_STEPS``).

Each case is the 6.1.5a scenario (four pedestrians, walls) with one parameter at its
limit, run for ``--steps`` controller steps (median time per step; the QP's iteration cap
only, no wall-clock cap), in this process. Worst run [s] = median step x MAX_STEPS x the
substeps factor where the substeps are the case. The machine is shared: the load goes
with the figures.

    python benchmarks/limits.py [--steps 20]

Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hawheel_core import sim  # noqa: E402
from hawheel_core.scenario import load_world, models  # noqa: E402
from hawheel_core.world import PedestrianSpec  # noqa: E402


def _case(world, name: str):  # noqa: ANN001, ANN202
    mpc, simp = world.mpc, world.sim
    if name == "default":
        return world
    if name == "horizon":
        return dataclasses.replace(world, mpc=dataclasses.replace(mpc, horizon=models.MAX_HORIZON))
    if name == "polygon_sides":
        return dataclasses.replace(world, mpc=dataclasses.replace(
            mpc, speed_polygon_sides=models.MAX_POLYGON_SIDES, ped_sides=models.MAX_POLYGON_SIDES))
    if name == "substeps":
        return dataclasses.replace(world, sim=dataclasses.replace(
            simp, substeps=models.MAX_SUBSTEPS))
    if name == "pedestrians":
        rng = np.random.default_rng(0)
        lo, hi = world.map.bounds
        peds = tuple(PedestrianSpec(id=f"q{i}", position=rng.uniform(lo + 1, hi - 1),
                                    velocity=rng.uniform(-0.5, 0.5, 2), behaviour="constant")
                     for i in range(models.MAX_PEDESTRIANS))
        return dataclasses.replace(world, pedestrians=peds)
    if name == "lidar_beams":
        fov = world.lidar.fov
        return dataclasses.replace(world, lidar=dataclasses.replace(
            world.lidar, resolution=fov / models.MAX_LIDAR_BEAMS))
    raise ValueError(name)


CASES = ("default", "horizon", "polygon_sides", "substeps", "pedestrians", "lidar_beams")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args()
    base = load_world(REPO / "scenarios" / "thesis" / "6_1_5a.yaml")
    out = {}
    for name in args.cases.split(","):
        w = _case(base, name)
        w = dataclasses.replace(w, sim=dataclasses.replace(
            w.sim, duration=w.mpc.tau * args.steps, wall_clock_limits=False))
        sim.simulate(dataclasses.replace(w, sim=dataclasses.replace(
            w.sim, duration=w.mpc.tau * 2)), np.random.default_rng(0))  # warm (numba, caches)
        t0 = time.perf_counter()
        trace = sim.simulate(w, np.random.default_rng(0))
        secs = time.perf_counter() - t0
        steps = max(len(getattr(trace, "t", [])) - 1, 1)
        per = secs / steps
        worst = per * models.MAX_STEPS
        out[name] = {"ms_per_step": round(1e3 * per, 2), "steps": steps,
                     "worst_run_s": round(worst, 0)}
        print(f"{name:<14} {1e3 * per:8.2f} ms/step over {steps} steps -> "
              f"{models.MAX_STEPS} steps: {worst:7.0f} s", flush=True)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    load = os.getloadavg()[0]
    print(f"peak RSS {rss:.0f} MB, load {load:.1f}")
    print(json.dumps({"cases": out, "peak_rss_mb": round(rss, 1), "load_avg_1min": round(load, 2),
                      "max_steps": models.MAX_STEPS}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
