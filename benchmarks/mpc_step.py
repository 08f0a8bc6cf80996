"""Benchmark of one MPC step (constraint building + update + solve).

A 1000-step closed loop of its own (no simulator needed): the chair circles the
corners of an 8 x 8 m square (intermediate waypoints, so it never stops) while 4,
then 10, constant-velocity pedestrians cross it (a pedestrian leaving the 16 x 16 m
area around it re-enters on the opposite side, out of the chair's way); then the
"50-person" case: the chair circles a 6 x 6 m square in the middle of the recorded
``univ`` scene's densest 200 s, among the replayed walkers (34-52 present at a time,
median reported as ``peds50_people_median``; they ignore the chair). Model
``unicycle`` (default: ``T^-1``, saturation, exact integration) or ``particle``
(P moves by u; the 4 and 10 cases only).

Prints median and p99 of the full step and of the solver alone [ms] (the solver: every
QP solve of the step summed, the passing candidates and fallbacks included); the last line
is one JSON object with keys peds4_median_ms, peds4_p99_ms, peds10_median_ms,
peds10_p99_ms, peds50_median_ms, peds50_p99_ms (each case also the keys below), worst_ms,
realtime_factor (0.2 s / median step, 10 pedestrians),
infeasible_frac (failed solves), violation_frac (L1 slack used), solver_share, the
process CPU time of a step (``*_cpu_*``: closer to an idle machine's wall time when
the machine is shared), the solver's p99 and its iterations per step (``*_iters_p99``,
``*_iters_max``: the load-independent cause of a slow step), the QP solves per step
(``*_solves_p99``), the solver's share of
the slowest 1% of steps (``*_solver_share_p99``), the controller setup time
(``*_setup_s``; the first includes loading or compiling the numba kernels) and the
load average. ``--deterministic`` lifts the QP wall-clock cap (``mpc.time_limit``, as
the bench does): the loops, iteration and solve counts are then the same under any
load (with the cap, a loaded machine hits it and the loop drives differently).

    python benchmarks/mpc_step.py [--steps 1000] [--model unicycle] [--backend osqp]
        [--budget 600] [--deterministic]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace

# Tiny matrices: BLAS threads only contend on a shared machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hawheel_core.bench.crossing import advance_pedestrians, crossing_loop  # noqa: E402
from hawheel_core.mpc.activeset import ActiveSetWorkspace  # noqa: E402
from hawheel_core.mpc.controller import (  # noqa: E402
    STATUS_FAILED,
    STATUS_VIOLATION,
    Obstacles,
    controller_step,
    make_controller,
    notify_applied,
)
from hawheel_core.mpc.solver import OsqpWorkspace  # noqa: E402
from hawheel_core.params import MpcParams, VehicleParams  # noqa: E402
from hawheel_core.vehicle import integrate_unicycle, point_p, saturate_command  # noqa: E402


class _QpMeter:
    """Every QP solve of a step (all passing candidates, not only the executed one):
    wall time [ms], iterations and count, summed since the last :meth:`reset`."""

    def __init__(self) -> None:
        self.reset()
        for cls in (OsqpWorkspace, ActiveSetWorkspace):
            self._wrap(cls)

    def reset(self) -> None:
        self.ms, self.iters, self.n = 0.0, 0, 0

    def _wrap(self, cls: type) -> None:
        solve, meter = cls.solve, self
        if getattr(solve, "_metered", False):
            return

        def metered(ws, *args):
            res = solve(ws, *args)
            meter.ms += res.solve_ms
            meter.iters += res.iters
            meter.n += 1
            return res

        metered._metered = True  # type: ignore[attr-defined]
        cls.solve = metered


_METER = _QpMeter()


def _timed_step(ws, pose: np.ndarray, ped: np.ndarray, vel: np.ndarray, k: int,
                rec: tuple[np.ndarray, ...]):
    """One controller step; its step, QP (all candidates) and CPU times [ms], QP
    iterations (all candidates) and QP count go to ``rec`` = (step_ms, qp_ms, cpu_ms,
    iters, solves) at index k."""
    _METER.reset()
    c0 = time.process_time()
    out = controller_step(ws, pose, 0.0, Obstacles(ped_pos=ped, ped_vel=vel))
    rec[2][k] = (time.process_time() - c0) * 1e3
    rec[0][k], rec[1][k], rec[3][k], rec[4][k] = out.solve_ms, _METER.ms, _METER.iters, _METER.n
    return out


def run(n_peds: int, steps: int, model: str, params: MpcParams, seed: int = 0,
        settings: dict | None = None) -> dict:
    """One closed loop; per-step timings and event counts."""
    rng = np.random.default_rng(seed)
    vp = VehicleParams()
    loop = crossing_loop(n_peds, rng)
    t_setup = time.perf_counter()
    ws = make_controller(params, vp, loop.waypoints, solver_settings=settings)
    setup_s = time.perf_counter() - t_setup  # the first one includes the JIT warm-up
    pose, ped, vel = loop.pose, loop.ped_pos, loop.ped_vel
    step_ms, qp_ms, cpu_ms = np.zeros(steps), np.zeros(steps), np.zeros(steps)
    iters, solves = np.zeros(steps, dtype=int), np.zeros(steps, dtype=int)
    failed = violation = 0
    tau = params.tau
    for k in range(steps):
        out = _timed_step(ws, pose, ped, vel, k, (step_ms, qp_ms, cpu_ms, iters, solves))
        failed += out.status == STATUS_FAILED
        violation += out.status == STATUS_VIOLATION
        if model == "particle":
            p_next = point_p(pose, params.eps) + tau * out.u
            pose = np.array([p_next[0] - params.eps, p_next[1], 0.0])
            notify_applied(ws, out.u[0], out.u[1] / params.eps, np.zeros(3))
        else:
            v, w = saturate_command(out.v, out.w, vp)
            notify_applied(ws, v, w, pose)
            pose = integrate_unicycle(pose, v, w, tau)
        ped = advance_pedestrians(ped, vel, tau)
    return {"step_ms": step_ms, "qp_ms": qp_ms, "cpu_ms": cpu_ms, "iters": iters,
            "solves": solves, "failed": failed,
            "violation": violation,
            "setups": ws.setups, "waypoint": ws.waypoint_index, "setup_s": setup_s}


def univ_frames(steps: int, tau: float, t_start: float | None = None
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Positions (m, 2) [m] and velocities (m, 2) [m/s] of the people present in recorded
    ``univ`` frames, every ``tau`` from ``t_start`` (default: the densest window's start)."""
    from hawheel_core import datasets

    sc = datasets.load_scene("univ")
    if t_start is None:
        t_start = datasets.densest_window(sc, steps * tau)
    tracks = datasets.tracks_in_window(sc, t_start, steps * tau + 2 * tau)
    frames = []
    for k in range(steps):
        t = k * tau
        pos, vel = [], []
        for tr in tracks:
            if tr.t[0] <= t and t + tau <= tr.t[-1]:
                p0 = np.array([np.interp(t, tr.t, tr.xy[:, 0]), np.interp(t, tr.t, tr.xy[:, 1])])
                p1 = np.array([np.interp(t + tau, tr.t, tr.xy[:, 0]),
                               np.interp(t + tau, tr.t, tr.xy[:, 1])])
                pos.append(p0)
                vel.append((p1 - p0) / tau)
        frames.append((np.array(pos).reshape(-1, 2), np.array(vel).reshape(-1, 2)))
    return frames


def run_univ(steps: int, params: MpcParams, settings: dict | None = None) -> dict:
    """The chair circles a 6 x 6 m square in the middle of ``univ``'s densest minutes
    among the recorded walkers (34-52 present at a time; they ignore the chair)."""
    vp = VehicleParams()
    frames = univ_frames(steps, params.tau)
    c = np.array([7.5, 7.0])
    corners = c + 3.0 * np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float)
    wp = np.column_stack([np.tile(corners, (60, 1)), np.full(240, np.nan)])
    t_setup = time.perf_counter()
    ws = make_controller(params, vp, wp, solver_settings=settings)
    setup_s = time.perf_counter() - t_setup
    pose = np.array([corners[-1, 0], corners[-1, 1], 0.0])
    step_ms, qp_ms, cpu_ms = np.zeros(steps), np.zeros(steps), np.zeros(steps)
    iters, people = np.zeros(steps, dtype=int), np.zeros(steps, dtype=int)
    solves = np.zeros(steps, dtype=int)
    failed = violation = 0
    for k in range(steps):
        ped, vel = frames[k]
        people[k] = len(ped)
        out = _timed_step(ws, pose, ped, vel, k, (step_ms, qp_ms, cpu_ms, iters, solves))
        failed += out.status == STATUS_FAILED
        violation += out.status == STATUS_VIOLATION
        v, w = saturate_command(out.v, out.w, vp)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, params.tau)
    return {"step_ms": step_ms, "qp_ms": qp_ms, "cpu_ms": cpu_ms, "iters": iters,
            "solves": solves, "failed": failed, "violation": violation, "setups": ws.setups,
            "waypoint": ws.waypoint_index, "setup_s": setup_s, "people": people}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--model", choices=("unicycle", "particle"), default="unicycle")
    ap.add_argument("--backend", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--budget", type=int, default=None,
                    help="mpc.step_iter_budget (QP iterations the passing candidates of a "
                         "step share; default: the parameter's)")
    ap.add_argument("--deterministic", action="store_true",
                    help="no QP wall-clock cap: the same loops under any load")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="solver setting override (repeatable), e.g. --set eps_abs=1e-3")
    args = ap.parse_args(argv)
    settings = {}
    for kv in args.set:
        key, _, val = kv.partition("=")
        settings[key] = json.loads(val.lower()) if val.lower() in ("true", "false") \
            else (int(val) if val.lstrip("-").isdigit() else float(val))
    params = MpcParams()
    if args.backend:
        params = replace(params, backend=args.backend)
    if args.budget is not None:
        params = replace(params, step_iter_budget=args.budget)
    if args.deterministic:
        from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
        params = replace(params, time_limit=DETERMINISTIC_QP_TIME_S)
    result: dict = {"model": args.model, "backend": params.backend, "steps": args.steps,
                    "settings": settings, "step_iter_budget": params.step_iter_budget,
                    "qp_time_limit_s": params.time_limit}
    worst = 0.0
    fails = viols = total = 0
    for n in (4, 10, 50):
        if n == 50:
            r = run_univ(args.steps, params, settings)
            result["peds50_people_median"] = float(np.median(r["people"]))
            result["peds50_people_max"] = int(r["people"].max())
        else:
            r = run(n, args.steps, args.model, params, args.seed, settings)
        st, qp = r["step_ms"][1:], r["qp_ms"][1:]  # step 0 includes the cold start
        med, p99 = float(np.median(st)), float(np.percentile(st, 99))
        qmed, qp99 = float(np.median(qp)), float(np.percentile(qp, 99))
        print(f"{n:2d} peds: step median {med:.3f} ms  p99 {p99:.3f} ms  max {st.max():.3f} ms | "
              f"solver median {qmed:.3f} ms p99 {qp99:.3f} ms (share {qmed / med:.0%}) | "
              f"failed {r['failed']} violation {r['violation']} setups {r['setups']} "
              f"waypoints passed {r['waypoint']}", file=sys.stderr)
        result[f"peds{n}_median_ms"] = round(med, 4)
        result[f"peds{n}_p99_ms"] = round(p99, 4)
        result[f"peds{n}_solver_median_ms"] = round(qmed, 4)
        result[f"peds{n}_solver_share"] = round(qmed / med, 3)
        cpu = r["cpu_ms"][1:]
        result[f"peds{n}_cpu_median_ms"] = round(float(np.median(cpu)), 4)
        result[f"peds{n}_cpu_p99_ms"] = round(float(np.percentile(cpu, 99)), 4)
        result[f"peds{n}_solver_p99_ms"] = round(qp99, 4)
        it = r["iters"][1:]
        result[f"peds{n}_iters_p99"] = float(np.percentile(it, 99))
        result[f"peds{n}_iters_max"] = int(it.max())
        result[f"peds{n}_solves_p99"] = float(np.percentile(r["solves"][1:], 99))
        slow = st >= np.percentile(st, 99)  # the steps that make the p99
        result[f"peds{n}_solver_share_p99"] = round(float(qp[slow].sum() / st[slow].sum()), 3)
        print(f"        cpu median {np.median(cpu):.3f} ms  p99 {np.percentile(cpu, 99):.3f} ms | "
              f"solver iterations median {np.median(it):.0f} p99 {np.percentile(it, 99):.0f} "
              f"max {it.max()} | solver share of the slowest 1% of steps "
              f"{result[f'peds{n}_solver_share_p99']:.0%} | controller setup "
              f"{r['setup_s']:.2f} s", file=sys.stderr)
        result[f"peds{n}_setup_s"] = round(r["setup_s"], 3)
        worst = max(worst, float(r["step_ms"].max()))
        fails += r["failed"]
        viols += r["violation"]
        total += args.steps
    result["worst_ms"] = round(worst, 3)
    result["realtime_factor"] = round(params.tau * 1e3 / result["peds10_median_ms"], 1)
    result["infeasible_frac"] = round(fails / total, 4)
    result["violation_frac"] = round(viols / total, 4)
    result["load_average_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
