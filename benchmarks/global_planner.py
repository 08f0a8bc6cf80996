"""Global planner benchmark on the 6.2a map (RRT* MP vs the lattice optimum vs OMPL RRT*).

Over ``--seeds`` seeds (medians), each RRT* run for the same wall-clock ``--budget``:
iterations per second on the binary map (no crowd layer) and on the probabilistic map
(and their ratio), time to the first solution, time to within 5 % and 1 % of the
lattice optimum (exact A* over the same lattice, edges and costs: its time too), and
OMPL's RRT* over a Reeds-Shepp space of the chair's turning radius (v_max / w_max of
the database) with a footprint validity checker on the same binary layer, for the same
budget (``pip install ompl``; skipped with a note when missing). Then one run of the
thesis's 700,000 iterations (``--full``, time capped at 2 x 70 s), and one budget run
without the branch-and-bound pruning (the thesis's whole-map tree) for comparison.
Wall-clock and CPU-time (``time.process_time``) figures are both printed, with the load
average before and after: the machine is shared. The last line is one JSON object.

    python benchmarks/global_planner.py [--scenario scenarios/thesis/6_2a.yaml]
        [--database NAME] [--seeds 5] [--budget 20] [--full 700000]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hawheel_core.maps import build_layered_map  # noqa: E402
from hawheel_core.primitives.build import load_database  # noqa: E402
from hawheel_core.rrt.exact import exact_search  # noqa: E402
from hawheel_core.rrt.lattice import footprint_offsets  # noqa: E402
from hawheel_core.rrt.planner import warm_up  # noqa: E402
from hawheel_core.rrt.problem import build_problem  # noqa: E402
from hawheel_core.rrt.rrt_star import rrt_star  # noqa: E402
from hawheel_core.scenario import load_world  # noqa: E402


def med(xs: list[float | None]) -> float | None:
    v = [x for x in xs if x is not None and math.isfinite(x)]
    return statistics.median(v) if v else None


#: Iterations asked of a budget run: more than any run reaches, so the clock ends it.
RUN_CAP = 10**12


def best_found(res) -> tuple[int, float]:
    """(iterations, seconds) when a run found its final best cost (both 0: none)."""
    if res.anytime.shape[0] == 0:
        return 0, 0.0
    return int(res.anytime[-1, 0]), float(res.anytime[-1, 1])


def first_time_below(anytime: np.ndarray, level: float) -> float | None:
    rows = anytime[anytime[:, 2] <= level + 1e-9]
    return float(rows[0, 1]) if rows.shape[0] else None


def run_ompl(world, layers, vehicle, radius: float, budget: float, seed: int,
             w_p: float | None = None) -> dict:
    """OMPL RRT* in a Reeds-Shepp space; footprint validity on the binary layer; with
    ``w_p`` a state-cost integral objective 1 + w_p p(x) (Python callback)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    occ = np.asarray(layers.occupancy, bool)
    prob = np.asarray(layers.probability, float)
    ny, nx = occ.shape
    res = float(layers.resolution)
    ox, oy = float(layers.origin[0]), float(layers.origin[1])
    offs = [footprint_offsets(2 * math.pi * h / 64, vehicle, res) for h in range(64)]
    b = world.map.bounds
    space = ob.ReedsSheppStateSpace(radius)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, float(b[0, 0]))
    bounds.setLow(1, float(b[0, 1]))
    bounds.setHigh(0, float(b[1, 0]))
    bounds.setHigh(1, float(b[1, 1]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    def valid(st) -> bool:
        x, y, th = st.getX(), st.getY(), st.getYaw()
        o = offs[int(round((th % (2 * math.pi)) / (2 * math.pi) * 64)) % 64]
        cx = int(math.floor((x - ox) / res)) + o[:, 0]
        cy = int(math.floor((y - oy) / res)) + o[:, 1]
        if cx.min() < 0 or cy.min() < 0 or cx.max() >= nx or cy.max() >= ny:
            return False
        return not occ[cy, cx].any()

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.005)
    pose = world.robot.pose
    start = space.allocState()
    start.setXY(float(pose[0]), float(pose[1]))
    start.setYaw(float(pose[2]))
    g = world.global_planner.goal_region
    goal = space.allocState()
    goal.setXY(float(g.center[0]), float(g.center[1]))
    goal.setYaw(0.0 if g.heading is None else float(g.heading))
    ss.setStartAndGoalStates(start, goal, 0.5)
    if w_p is not None:
        class Crowd(ob.StateCostIntegralObjective):
            def stateCost(self, st):  # noqa: N802
                i = int((st.getX() - ox) / res)
                j = int((st.getY() - oy) / res)
                p = prob[j, i] if 0 <= i < nx and 0 <= j < ny else 0.0
                return ob.Cost(1.0 + w_p * p)

        ss.setOptimizationObjective(Crowd(si, True))
    planner = og.RRTstar(si)
    ss.setPlanner(planner)
    t0 = time.perf_counter()
    c0 = time.process_time()
    solved = ss.solve(budget)
    secs = time.perf_counter() - t0
    cpu = time.process_time() - c0
    its = int(planner.numIterations())
    length = ss.getSolutionPath().length() if bool(solved) else math.inf
    return {"it_per_s": its / secs, "it_per_cpu_s": its / max(cpu, 1e-9), "iterations": its,
            "found": bool(solved), "path_length_m": length}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios/thesis/6_2a.yaml"))
    ap.add_argument("--database", default=None, help="override the scenario's database")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--budget", type=float, default=20.0, help="seconds per RRT* run")
    ap.add_argument("--no-ompl", action="store_true")
    ap.add_argument("--full", type=int, default=700_000,
                    help="iterations of the single full run (0 = skip)")
    args = ap.parse_args()

    from hawheel_core.primitives.footprint import swept_cells

    load_before = os.getloadavg()
    print(f"load average before: {load_before[0]:.2f} {load_before[1]:.2f} "
          f"{load_before[2]:.2f} on {os.cpu_count()} cores", flush=True)
    world = load_world(args.scenario)
    gp = world.global_planner
    if gp is None:
        print("the scenario has no global_planner", file=sys.stderr)
        return 1
    from hawheel_core.primitives.database import resolve

    name = args.database or gp.database
    if args.database is None and not resolve(name).exists():
        # never start a long database build from a benchmark: the shipped one instead
        print(f"database {name!r} is not built here: using 'wheelchair' "
              "(pass --database to choose)", flush=True)
        name = "wheelchair"
    t0 = time.perf_counter()
    db = load_database(name)
    t_db = time.perf_counter() - t0
    layers = build_layered_map(world)
    t0 = time.perf_counter()
    swept = swept_cells(db, float(layers.resolution), world.robot.vehicle)
    t_swept = time.perf_counter() - t0
    n_cells = int(swept.counts().sum()) if hasattr(swept, "counts") else int(swept.indptr[-1])
    print(f"database {name}: {db.table.n} primitives (load {t_db:.1f} s), swept cells "
          f"{n_cells} over the table ({t_swept:.1f} s)", flush=True)

    def problem(prob: bool):
        lay = layers if prob else dataclasses.replace(
            layers, probability=np.zeros_like(layers.probability))
        t = time.perf_counter()
        pb = build_problem(world.map.bounds, lay, db, swept, world.robot.vehicle,
                           world.robot.pose, gp.start_speed, gp.goal_region, w_p=gp.w_p,
                           crowd_cost=gp.crowd_cost, n_sigma=gp.n_sigma)
        warm_up(pb)
        return pb, time.perf_counter() - t

    pb_prob, t_build = problem(True)
    _, t_rebuild = problem(True)   # same map again: cached geometry and edge model
    print(f"lattice: {pb_prob.lat.nx} x {pb_prob.lat.ny} positions, {pb_prob.free_states.size} "
          f"free states, problem build {t_build:.1f} s (same map again {t_rebuild:.2f} s)",
          flush=True)
    c0 = time.process_time()
    ex = exact_search(pb_prob, v_max=float(db.grid.v_max))
    lattice_cpu_s = time.process_time() - c0
    lattice_s = ex.seconds
    opt = ex.cost
    print(f"lattice optimum {opt:.3f} in {lattice_s:.2f} s, CPU {lattice_cpu_s:.2f} s "
          f"({ex.iterations} expansions, {ex.evaluated} edges evaluated)", flush=True)

    pb_bin, _ = problem(False)
    rows = []
    for seed in range(args.seeds):
        pb_prob.edges.clear_cache()   # every run pays its own edge evaluations
        c0 = time.process_time()
        r = rrt_star(pb_prob, RUN_CAP, np.random.default_rng(seed), time_limit=args.budget)
        c1 = time.process_time()
        pb_bin.edges.clear_cache()
        rb = rrt_star(pb_bin, RUN_CAP, np.random.default_rng(seed), time_limit=args.budget)
        c2 = time.process_time()
        row = {
            "seed": seed, "it_per_s_prob": r.iterations / r.seconds,
            "pruned_frac_prob": r.pruned / max(r.iterations, 1),
            "edges_per_it_prob": r.evaluated / max(r.iterations, 1),
            "edges_per_it_binary": rb.evaluated / max(rb.iterations, 1),
            "it_per_s_binary": rb.iterations / rb.seconds,
            "it_per_cpu_s_prob": r.iterations / max(c1 - c0, 1e-9),
            "it_per_cpu_s_binary": rb.iterations / max(c2 - c1, 1e-9), "cost": r.cost,
            "iterations": r.iterations, "tree_nodes": r.tree_nodes,
            "first_solution_s": float(r.anytime[0, 1]) if r.anytime.shape[0] else None,
            "within_5pct_s": first_time_below(r.anytime, 1.05 * opt),
            "within_1pct_s": first_time_below(r.anytime, 1.01 * opt),
            "best_found_s_prob": best_found(r)[1], "best_found_s_binary": best_found(rb)[1],
            "it_per_s_until_best_prob": best_found(r)[0] / max(best_found(r)[1], 1e-9),
            "it_per_s_until_best_binary": best_found(rb)[0] / max(best_found(rb)[1], 1e-9),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)

    ompl = []
    ompl_crowd = []
    if not args.no_ompl:
        try:
            import ompl as _  # noqa: F401
        except ImportError:
            print("ompl not installed (pip install ompl): OMPL figures skipped", flush=True)
        else:
            radius = float(db.grid.v_max) / float(db.grid.w_max)
            for seed in range(args.seeds):
                o = run_ompl(world, layers, world.robot.vehicle, radius, args.budget, seed)
                ompl.append(o)
                print("ompl", json.dumps(o), flush=True)
            oc = run_ompl(world, layers, world.robot.vehicle, radius, args.budget, 0, gp.w_p)
            ompl_crowd.append(oc)
            print("ompl with crowd cost", json.dumps(oc), flush=True)

    # the thesis's tree over the whole map (no branch-and-bound pruning), one seed
    pb_prob.edges.clear_cache()
    c0 = time.process_time()
    rn = rrt_star(pb_prob, RUN_CAP, np.random.default_rng(0), time_limit=args.budget,
                  prune=False)
    unpruned = {"it_per_s": rn.iterations / rn.seconds,
                "it_per_cpu_s": rn.iterations / max(time.process_time() - c0, 1e-9),
                "cost": rn.cost, "tree_nodes": rn.tree_nodes,
                "within_1pct_s": first_time_below(rn.anytime, 1.01 * opt)}
    print("rrt* without pruning", json.dumps(unpruned), flush=True)
    full = None
    if args.full > 0:
        pb_prob.edges.clear_cache()
        c0 = time.process_time()
        rf = rrt_star(pb_prob, args.full, np.random.default_rng(0), time_limit=140.0)
        full = {"iterations": rf.iterations, "seconds": rf.seconds,
                "cpu_s": time.process_time() - c0, "cost": rf.cost,
                "gap_to_optimum": rf.cost / opt - 1.0, "tree_nodes": rf.tree_nodes,
                "pruned_frac": rf.pruned / max(rf.iterations, 1)}
        print(f"full run {args.full} iterations", json.dumps(full), flush=True)

    ipb = med([r["it_per_s_binary"] for r in rows])
    ipp = med([r["it_per_s_prob"] for r in rows])
    out = {
        "database": name, "primitives": int(db.table.n), "budget_s": args.budget,
        "seeds": args.seeds,
        "it_per_s_binary": ipb, "it_per_s_prob": ipp,
        "crowd_slowdown": (ipb / ipp) if ipb and ipp else None,
        "it_per_s_until_best_prob": med([r["it_per_s_until_best_prob"] for r in rows]),
        "it_per_s_until_best_binary": med([r["it_per_s_until_best_binary"] for r in rows]),
        "best_found_s_prob": med([r["best_found_s_prob"] for r in rows]),
        "best_found_s_binary": med([r["best_found_s_binary"] for r in rows]),
        "projected_700k_s": 700_000 / ipp if ipp else None,
        "first_solution_s": med([r["first_solution_s"] for r in rows]),
        "within_5pct_s": med([r["within_5pct_s"] for r in rows]),
        "within_1pct_s": med([r["within_1pct_s"] for r in rows]),
        "runs_within_1pct": sum(r["within_1pct_s"] is not None for r in rows),
        "lattice_s": lattice_s, "lattice_cpu_s": lattice_cpu_s, "lattice_cost": opt,
        "it_per_cpu_s_binary": med([r["it_per_cpu_s_binary"] for r in rows]),
        "it_per_cpu_s_prob": med([r["it_per_cpu_s_prob"] for r in rows]),
        "load_average_1min": os.getloadavg()[0],
        "rrt_cost": med([r["cost"] for r in rows]),
        "ompl_it_per_s": med([o["it_per_s"] for o in ompl]) if ompl else None,
        "ompl_cost": med([o["path_length_m"] / float(db.grid.v_max) for o in ompl])
        if ompl else None,
        "ompl_cost_note": "OMPL path length / v_max [s] (time at top speed, no crowd term)",
        "ompl_it_per_s_crowd": ompl_crowd[0]["it_per_s"] if ompl_crowd else None,
        "ompl_it_per_cpu_s": med([o["it_per_cpu_s"] for o in ompl]) if ompl else None,
        "pruned_frac_prob": med([r["pruned_frac_prob"] for r in rows]),
        "edges_per_it_prob": med([r["edges_per_it_prob"] for r in rows]),
        "edges_per_it_binary": med([r["edges_per_it_binary"] for r in rows]),
        "unpruned_it_per_s_prob": unpruned["it_per_s"],
        "unpruned_it_per_cpu_s_prob": unpruned["it_per_cpu_s"],
        "unpruned_within_1pct_s": unpruned["within_1pct_s"],
        "full_iterations": full["iterations"] if full else None,
        "full_run_s": full["seconds"] if full else None,
        "full_run_cpu_s": full["cpu_s"] if full else None,
        "full_run_gap": full["gap_to_optimum"] if full else None,
        "lattice_evaluated": ex.evaluated,
        "load_average_before": load_before[0],
        "swept_cells_s": t_swept, "problem_build_s": t_build,
        "problem_rebuild_s": t_rebuild,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
