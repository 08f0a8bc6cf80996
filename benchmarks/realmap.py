"""Real ROS map benchmark (issue 16) on Nav2's depot map (``scenarios/maps/depot.yaml``).

Prints: the import time (ROS map read + tracing into wall polygons without the cache,
i.e. a first import, and a whole scenario load with the cache), the trace time of a
1,000 x 1,700-cell map (depot tiled; clean and with 1 % speckle), the traced polygon,
ring-edge, convex-piece and boundary-edge counts, the lattice optimum (exact search) and
its time, RRT* time to within 1 % of that optimum over ``--seeds`` seeds from
``--first-seed`` (each a ``--budget`` s run), and the MPC step time (median / p99 of
``Trace.solve_ms`` past the first 5 steps) of the planned and tracked run on depot
against the default 20 x 20 m building's. Targets: import <= 2 s, within 1 % in <= 5 s
(median wall; on a shared machine also the worst seed's CPU-share estimate), MPC p99 <=
1.5 x the building's; and ``--mpc-only-runs`` MPC-only runs among the boxes, the
footprint checked against the grid (never over a non-free cell). Load average before and
after (shared machine). The last line is one JSON object.

    python benchmarks/realmap.py [--seeds 3] [--first-seed 0] [--budget 10] [--no-mpc]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hawheel_core import api, lidar, wall_trace  # noqa: E402
from hawheel_core.maps import build_layered_map  # noqa: E402
from hawheel_core.primitives.build import load_database  # noqa: E402
from hawheel_core.primitives.footprint import swept_cells  # noqa: E402
from hawheel_core.ros_map import load_ros_map  # noqa: E402
from hawheel_core.rrt.exact import exact_search  # noqa: E402
from hawheel_core.rrt.planner import warm_up  # noqa: E402
from hawheel_core.rrt.problem import build_problem  # noqa: E402
from hawheel_core.rrt.rrt_star import rrt_star  # noqa: E402
from hawheel_core.scenario import load_world  # noqa: E402

DEPOT = ROOT / "scenarios" / "maps" / "depot.yaml"
BUILDING = ROOT / "scenarios" / "default.yaml"


def _load() -> str:
    a = os.getloadavg()
    return f"{a[0]:.2f} {a[1]:.2f} {a[2]:.2f}"


def _step_ms(trace) -> tuple[float, float, int]:
    ms = np.asarray(trace.solve_ms, float)[5:]
    ms = ms[np.isfinite(ms)]
    return float(np.median(ms)), float(np.percentile(ms, 99)), int(len(ms))


def _import(world) -> dict:
    yaml_path = DEPOT.parent / "../../assets/maps/depot.yaml"
    t0 = time.perf_counter()
    occ, origin, res = load_ros_map(yaml_path)
    t1 = time.perf_counter()
    tw = wall_trace.traced_walls(occ, origin, res, cache=False)
    t2 = time.perf_counter()
    load_world(DEPOT)
    t3 = time.perf_counter()
    segs = lidar.walls_to_segments(world.map.walls)
    return {"grid": list(occ.shape), "read_s": t1 - t0, "trace_s": t2 - t1,
            "import_s": t2 - t0, "scenario_load_cached_s": t3 - t2,
            "polygons": tw.n_polygons, "ring_edges": tw.n_edges, "pieces": len(tw.pieces),
            "boundary_edges": int(len(segs)), "trace_1000x1700": _big_trace(occ, res)}


def _big_trace(occ: np.ndarray, res: float) -> dict:
    """Trace time (no cache) of a 1,000 x 1,700-cell map (depot tiled), clean and with
    1 % random speckle (seed 0): wall and CPU seconds, pieces."""
    big = np.tile(occ, (4, 3))[:1000, :1700].copy()
    speck = big | (np.random.default_rng(0).random(big.shape) < 0.01)
    out = {}
    for name, grid in (("clean", big), ("speckle_1pct", speck)):
        t0, c0 = time.perf_counter(), time.process_time()
        tw = wall_trace.trace_grid(grid, np.zeros(2), res)
        out[name] = {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                     "polygons": tw.n_polygons, "pieces": len(tw.pieces)}
    return out


def _planner(world, seeds: list[int], budget: float) -> dict:
    gp = world.global_planner
    db = load_database(gp.database)
    layers = build_layered_map(world)
    swept = swept_cells(db, float(layers.resolution), world.robot.vehicle)
    t0 = time.perf_counter()
    pb = build_problem(world.map.bounds, layers, db, swept, world.robot.vehicle,
                       world.robot.pose, gp.start_speed, gp.goal_region, w_p=gp.w_p,
                       crowd_cost=gp.crowd_cost, n_sigma=gp.n_sigma)
    warm_up(pb)
    t_build = time.perf_counter() - t0
    c0 = time.process_time()
    ex = exact_search(pb, v_max=float(db.grid.v_max))
    ex_cpu = time.process_time() - c0
    print(f"lattice {pb.lat.nx} x {pb.lat.ny}, problem build {t_build:.1f} s; exact optimum "
          f"{ex.cost:.3f} in {ex.seconds:.2f} s (CPU {ex_cpu:.2f} s)", flush=True)
    rows = []
    for seed in seeds:
        pb.edges.clear_cache()
        c0 = time.process_time()
        r = rrt_star(pb, 10**12, np.random.default_rng(seed), goal_bias=gp.goal_bias,
                     gamma=gp.gamma, time_limit=budget)
        cpu = time.process_time() - c0
        hit = r.anytime[r.anytime[:, 2] <= 1.01 * ex.cost + 1e-9] if r.anytime.size else []
        w1 = float(hit[0, 1]) if len(hit) else None
        row = {"seed": seed, "cost": r.cost, "iterations": r.iterations,
               "first_solution_s": float(r.anytime[0, 1]) if len(r.anytime) else None,
               "within_1pct_s": w1,
               "iterations_to_1pct": int(hit[0, 0]) if len(hit) else None,
               # the run's CPU share times the wall time to 1 % (a shared machine)
               "within_1pct_cpu_s": (w1 * cpu / float(r.seconds)) if w1 is not None else None,
               "cpu_s": cpu, "wall_s": float(r.seconds)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    w1 = [r["within_1pct_s"] for r in rows]
    c1 = [r["within_1pct_cpu_s"] for r in rows]
    ok = all(x is not None for x in w1)
    return {"problem_build_s": t_build, "exact_cost": ex.cost, "exact_s": ex.seconds,
            "exact_cpu_s": ex_cpu,
            "rrt_within_1pct_s": w1,
            "rrt_within_1pct_s_median": statistics.median(w1) if ok else None,
            "rrt_within_1pct_cpu_s": c1,
            "rrt_within_1pct_cpu_s_max": max(c1) if ok else None,
            "rrt_runs": rows}


def _mpc(world, name: str) -> dict:
    t0 = time.perf_counter()
    trace = api.run_pipeline(world)
    m = api.run_metrics(trace, world)
    med, p99, n = _step_ms(trace)
    out = {"steps": n, "step_ms_median": med, "step_ms_p99": p99, "reached": bool(trace.reached),
           "collisions": m["collisions"], "min_wall_distance_m": m["min_wall_distance_m"],
           "run_s": time.perf_counter() - t0}
    print(f"{name}: {json.dumps(out)}", flush=True)
    return out


def _mpc_only_sweep(world, n: int, seed: int) -> dict:
    """MPC-only runs (no global planner, no people, 20 s) between random free points among
    depot's boxes (start clearance >= 0.8 m, goal >= 0.5 m, seeded): the footprint at
    every logged pose checked against the grid's non-free cells themselves."""
    import dataclasses

    import shapely

    from hawheel_core.vehicle import footprint_corners

    occ, o, r = world.map.ros_occupancy, world.map.ros_origin, world.map.ros_resolution
    iy, ix = np.nonzero(occ)
    x0, y0 = o[0] + ix * r, o[1] + iy * r
    cells = shapely.box(x0, y0, x0 + r, y0 + r)
    tree, union = shapely.STRtree(cells), shapely.union_all(cells)
    rng = np.random.default_rng(seed)

    def free(clear: float) -> np.ndarray:
        while True:
            p = rng.uniform([13.0, 1.2], [28.5, 7.8])
            if union.distance(shapely.Point(p)) >= clear:
                return p

    over = reached = 0
    c0 = time.process_time()
    for _ in range(n):
        s, g = free(0.8), free(0.5)
        pose = np.array([s[0], s[1], np.arctan2(g[1] - s[1], g[0] - s[0])])
        w = dataclasses.replace(world, global_planner=None, goals=(g,), pedestrians=(),
                                robot=dataclasses.replace(world.robot, pose=pose),
                                sim=dataclasses.replace(world.sim, duration=20.0, lidar=False))
        tr = api.run_closed_loop(w)
        fps = shapely.polygons([footprint_corners(q, w.robot.vehicle) for q in tr.pose])
        over += bool(tree.query(fps, predicate="intersects").size)
        reached += bool(np.hypot(*(tr.pose[-1, :2] - g)) <= 0.1)
    out = {"runs": n, "seed": seed, "runs_over_grid": over, "reached": reached,
           "cpu_s": time.process_time() - c0}
    print(f"mpc-only sweep: {json.dumps(out)}", flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--budget", type=float, default=10.0, help="seconds per RRT* run")
    ap.add_argument("--no-mpc", action="store_true", help="skip the closed-loop runs")
    ap.add_argument("--mpc-only-runs", type=int, default=12,
                    help="MPC-only runs among the boxes checked against the grid")
    args = ap.parse_args()
    print(f"load average before: {_load()} on {os.cpu_count()} cores", flush=True)
    world = load_world(DEPOT)
    out: dict = {"scenario": str(DEPOT.relative_to(ROOT)), "load_before": _load()}
    out["import"] = _import(world)
    print(json.dumps(out["import"]), flush=True)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    out["planner"] = _planner(world, seeds, args.budget)
    if not args.no_mpc:
        out["mpc_depot"] = _mpc(world, "depot")
        out["mpc_building"] = _mpc(load_world(BUILDING), "building")
        out["mpc_p99_ratio"] = out["mpc_depot"]["step_ms_p99"] / out["mpc_building"]["step_ms_p99"]
        if args.mpc_only_runs:
            out["mpc_only"] = _mpc_only_sweep(world, args.mpc_only_runs, args.first_seed)
    w1 = out["planner"]["rrt_within_1pct_s_median"]
    big = out["import"]["trace_1000x1700"]
    out["targets"] = {"import_le_2s": out["import"]["import_s"] <= 2.0,
                      "trace_1000x1700_le_2s_cpu": max(v["cpu_s"] for v in big.values()) <= 2.0,
                      "within_1pct_le_5s": w1 is not None and w1 <= 5.0,
                      "within_1pct_le_5s_cpu": (out["planner"]["rrt_within_1pct_cpu_s_max"]
                                                or float("inf")) <= 5.0,
                      "mpc_p99_le_1_5x": (None if args.no_mpc else out["mpc_p99_ratio"] <= 1.5),
                      "mpc_only_never_over_grid": (out["mpc_only"]["runs_over_grid"] == 0
                                                   if "mpc_only" in out else None)}
    out["load_after"] = _load()
    print(f"load average after: {out['load_after']}", flush=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
