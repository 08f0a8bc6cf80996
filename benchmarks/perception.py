"""Benchmark of perception: tracking quality and the closed loop on perceived people.

For each suite (default circle and square crossings, ``bench/scenes.py``) and seed, the
MPC episode of ``hawheel bench SUITE --perception`` (``bench.episode.run_episode`` with
``perception``, ORCA humans that see the chair, CrowdNav ending): both TiM561 units scan
the scene, ``perception.extract`` finds the people, ``tracker.step`` tracks them and the
MPC drives on the confirmed tracks. Per episode: CLEAR-MOT and RMSE against the ground
truth (``mot.py``), the outcome, and an open-loop re-run of perception + tracking on the
recorded steps' scans with range noise (``--range-noise``, std 2 cm by default; the
simulated lidar itself is exact): its CLEAR-MOT and its time per scan pair (the scan
simulation not counted).

Targets (issue 17): MOTA >= 0.90, velocity RMSE <= 0.15 m/s, <= 1 identity switch per
episode on average, success >= 0.98 with 0 collisions, perception + tracking <= 2 ms per
scan pair (median; CPU time reported too, as the wall time counts a shared machine's load).
The last line is one JSON object.

    python benchmarks/perception.py [--suites circle,square] [--seeds 20] [--first-seed 100]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hawheel_core import lidar, mot, perception, tracker  # noqa: E402
from hawheel_core.bench.episode import run_episode  # noqa: E402
from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S  # noqa: E402
from hawheel_core.bench.scenes import make_scene  # noqa: E402
from hawheel_core.lidar import Scan  # noqa: E402
from hawheel_core.params import BODY_RADIUS_M  # noqa: E402


def open_loop(trace: object, world: object, noise: float, seed: int
              ) -> tuple[list[float], list[float], dict]:
    """Perception + tracking re-run on the recorded steps' scans, ranges with Gaussian
    noise of std ``noise`` [m]: wall and CPU (thread) time [ms] of extract + tracker step
    per scan pair (CPU time: what it costs on an unloaded core; wall time counts the
    load), and CLEAR-MOT of those tracks against the truth."""
    segs = lidar.walls_to_segments(tuple(world.map.walls))
    st = tracker.TrackerState()
    tau = float(world.mpc.tau)
    rng = np.random.default_rng(seed)
    out, cpu, frames = [], [], []
    for k in range(len(trace.t)):
        p = trace.ped_pos[k]
        sc = lidar.scan(trace.pose[k], world.robot.vehicle, world.lidar, segs, p,
                        np.full(len(p), BODY_RADIUS_M))
        if noise > 0.0:
            r = sc.ranges + rng.normal(0.0, noise, sc.ranges.shape)
            d = np.stack([np.cos(sc.angles), np.sin(sc.angles)], axis=-1)
            pts = sc.origin[:, None, :] + d * np.where(np.isfinite(r), r, np.nan)[..., None]
            sc = Scan(sc.origin, sc.angles, r, pts)
        t0, c0 = time.perf_counter(), time.thread_time()
        blobs, _ = perception.extract(sc, resolution=world.lidar.resolution, known_walls=segs)
        st = tracker.step(st, blobs, tau, scan=sc)
        out.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
        tr = tracker.confirmed_tracks(st)
        ok = mot.in_view(trace.pose[k], p, world)
        g = np.flatnonzero(ok)
        frames.append((g, p[g], trace.ped_vel[k][g], tr.ids, tr.pos, tr.vel))
    return out, cpu, mot.clear_mot(frames).as_dict()


def episode(suite: str, seed: int, noise: float) -> dict:
    scene = make_scene(suite, seed)
    mpc = dataclasses.replace(scene.world.mpc, time_limit=DETERMINISTIC_QP_TIME_S)
    scene = dataclasses.replace(scene, world=dataclasses.replace(scene.world, mpc=mpc))
    ep = run_episode(scene, "mpc", perception=True)
    w = scene.world
    p = mot.perception_metrics(ep.trace, w)
    ms, cpu, noisy = open_loop(ep.trace, w, noise, seed)
    return {"suite": suite, "seed": seed, "success": ep.outcome.value == "success",
            "collisions": len(ep.trace.contacts), **p, "ms": ms, "cpu_ms": cpu,
            "noisy": noisy}


def summarise(rows: list[dict]) -> dict:
    def mean(key: str) -> float | None:
        v = [r[key] for r in rows if r[key] is not None]
        return float(np.mean(v)) if v else None

    gt = sum(r["gt"] for r in rows)
    bad = sum(r["misses"] + r["false_positives"] + r["id_switches"] for r in rows)
    ms = np.concatenate([r["ms"] for r in rows]) if rows else np.zeros(0)
    cpu = np.concatenate([r["cpu_ms"] for r in rows]) if rows else np.zeros(0)
    ngt = sum(r["noisy"]["gt"] for r in rows)
    nbad = sum(r["noisy"]["misses"] + r["noisy"]["false_positives"] + r["noisy"]["id_switches"]
               for r in rows)
    nvel = [r["noisy"]["vel_rmse_mps"] for r in rows if r["noisy"]["vel_rmse_mps"] is not None]
    return {
        "episodes": len(rows),
        "mota": 1.0 - bad / gt if gt else None,
        "motp_m": mean("motp_m"),
        "id_switches_per_episode": mean("id_switches"),
        "pos_rmse_m": mean("pos_rmse_m"),
        "vel_rmse_mps": mean("vel_rmse_mps"),
        "success": mean("success"),
        "collisions": int(sum(r["collisions"] for r in rows)),
        "perception_ms_median": float(np.median(ms)) if len(ms) else None,
        "perception_ms_p95": float(np.percentile(ms, 95)) if len(ms) else None,
        "perception_cpu_ms_median": float(np.median(cpu)) if len(cpu) else None,
        "noisy_open_loop": {
            "mota": 1.0 - nbad / ngt if ngt else None,
            "id_switches_per_episode": float(np.mean([r["noisy"]["id_switches"]
                                                      for r in rows])) if rows else None,
            "vel_rmse_mps": float(np.mean(nvel)) if nvel else None},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suites", default="circle,square")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--range-noise", type=float, default=0.02,
                    help="range noise std [m] of the open-loop re-run (default 0.02)")
    args = ap.parse_args()
    out: dict = {"seeds": [args.first_seed, args.first_seed + args.seeds - 1],
                 "range_noise_m": args.range_noise, "load": os.getloadavg()[0]}
    for suite in args.suites.split(","):
        rows = []
        for s in range(args.first_seed, args.first_seed + args.seeds):
            r = episode(suite, s, args.range_noise)
            rows.append(r)
            print(f"{suite} seed {s}: success {r['success']} contacts {r['collisions']} "
                  f"MOTA {r['mota']:.3f} IDSW {r['id_switches']} vel RMSE "
                  f"{r['vel_rmse_mps']:.3f} m/s, perception {np.median(r['ms']):.2f} ms "
                  f"(CPU {np.median(r['cpu_ms']):.2f} ms)",
                  file=sys.stderr, flush=True)
        out[suite] = summarise(rows)
        print(suite, json.dumps(out[suite]), flush=True)
    out["load_end"] = os.getloadavg()[0]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
