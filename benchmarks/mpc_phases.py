"""Per-phase split of one MPC step, compiled rows against the numpy rows, in one process.

Two controllers run benchmarks/mpc_step.py's loop (the chair round an 8 x 8 m square,
crossing constant-velocity pedestrians) in lockstep: ``compiled`` (the default,
``mpc.rows_kernel``) and ``numpy`` (``ws.compiled_rows = False``, the numpy functions
the kernels must equal). Both see the same poses and obstacles, the order alternates
every step, and their QP inputs (A values, l, u, q) are compared to the bit at every
step (``qp_input_mismatch`` must be 0). Phases (median wall time per step [ms], each
exclusive of the others it calls): slots (``slots.select_slots``), rows (position rows
into the QP: ``rows.compiled_rows`` or ``rows.numpy_rows``), speed_cost (speed rows,
last command, gradient), passing (``decide.decide_passing``: threats, side rows,
scores), qp_update (values and warm start into the solver), solve (every QP of the
step), evade, guard (``evade.guard``, ``sweep.guard_step``), rest (waypoints,
prediction, slacks, output). ``--univ`` adds mpc_step.py's 50-person ``univ`` loop
(compiled rows only): each phase's median and its mean over the slowest 1 % of steps
(where the p99 goes), and the QPs solved per step.

    python benchmarks/mpc_phases.py [--steps 1000] [--univ]

The last line is one JSON object: ``peds{4,10}_{compiled,numpy}_{phase}_ms``, the
totals, the CPU-time medians, ``qp_input_mismatch`` and with ``--univ``
``peds50_{phase}_{median,slow1}_ms``, ``peds50_qps_{median,slow1}``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hawheel_core.bench.crossing import advance_pedestrians, crossing_loop  # noqa: E402
from hawheel_core.mpc import controller as ctl  # noqa: E402
from hawheel_core.mpc import decide as mdecide  # noqa: E402
from hawheel_core.mpc import problem, solver  # noqa: E402
from hawheel_core.mpc import rows as mrows  # noqa: E402
from hawheel_core.mpc import slots as mslots  # noqa: E402
from hawheel_core.params import MpcParams, VehicleParams  # noqa: E402
from hawheel_core.vehicle import integrate_unicycle, saturate_command  # noqa: E402

PHASES = ("slots", "rows", "speed_cost", "passing", "qp_update", "solve", "evade", "guard",
          "rest")

_acc: dict[str, float] = defaultdict(float)
_stack: list[float] = []  # time spent in nested timed calls, per open call


def _timed(obj: object, name: str, phase: str) -> None:
    """Time ``obj.name`` into ``phase``, exclusive of the timed calls it makes."""
    f = getattr(obj, name)

    def g(*a, **k):
        t = time.perf_counter()
        _stack.append(0.0)
        try:
            return f(*a, **k)
        finally:
            dt = time.perf_counter() - t
            inner = _stack.pop()
            _acc[phase] += dt - inner
            if _stack:
                _stack[-1] += dt

    setattr(obj, name, g)


def _instrument() -> None:
    _timed(mslots, "select_slots", "slots")
    _timed(mrows, "compiled_rows", "rows")
    _timed(mrows, "numpy_rows", "rows")
    for m in ("set_speed_rows", "set_reverse_row", "set_last_command", "set_cost"):
        _timed(problem.QpStructure, m, "speed_cost")
    _timed(ctl.cons, "reverse_row", "speed_cost")
    _timed(ctl.cons, "speed_rows", "speed_cost")
    _timed(mdecide, "decide_passing", "passing")
    backend = solver.make_workspace(MpcParams().backend, 10, 1.0).__class__
    _timed(backend, "update", "qp_update")
    _timed(backend, "warm_start", "qp_update")
    _timed(backend, "solve", "solve")
    _timed(ctl, "_evade", "evade")
    _timed(ctl.mevade, "guard", "guard")
    _timed(ctl.msweep, "guard_step", "guard")


def run(n_peds: int, steps: int, seed: int = 0) -> tuple[dict, int]:
    params, vp = MpcParams(), VehicleParams()
    rng = np.random.default_rng(seed)
    loop = crossing_loop(n_peds, rng)
    wss = {"compiled": ctl.make_controller(params, vp, loop.waypoints),
           "numpy": ctl.make_controller(params, vp, loop.waypoints)}
    wss["numpy"].compiled_rows = False
    pose, ped, vel = loop.pose, loop.ped_pos, loop.ped_vel
    rec: dict[str, list] = defaultdict(list)
    mismatch = 0
    for k in range(steps):
        obs = ctl.Obstacles(ped_pos=ped, ped_vel=vel)
        names = ("compiled", "numpy") if k % 2 == 0 else ("numpy", "compiled")
        outs = {}
        for name in names:
            _acc.clear()
            c0, t0 = time.process_time(), time.perf_counter()
            outs[name] = ctl.controller_step(wss[name], pose.copy(), 0.0, obs)
            total = time.perf_counter() - t0
            rec[f"{name}_cpu"].append(time.process_time() - c0)
            rec[f"{name}_total"].append(total)
            for ph in PHASES[:-1]:
                rec[f"{name}_{ph}"].append(_acc.get(ph, 0.0))
            rec[f"{name}_rest"].append(total - sum(_acc.values()))
        a, b = wss["compiled"].struct, wss["numpy"].struct
        mismatch += any(not np.array_equal(getattr(a, f).view(np.int64),
                                           getattr(b, f).view(np.int64))
                        for f in ("values", "l", "u", "q"))
        out = outs["numpy"]
        v, w = saturate_command(out.v, out.w, vp)
        for ws in wss.values():
            ctl.notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, params.tau)
        ped = advance_pedestrians(ped, vel, params.tau)
    med = {key: float(np.median(np.array(val[1:]))) * 1e3 for key, val in rec.items()}
    return med, mismatch


def run_univ(steps: int) -> dict:
    """The compiled controller in ``benchmarks/mpc_step.py``'s 50-person ``univ`` loop:
    per phase the median and the mean over the slowest 1 % of steps [ms], QPs per step."""
    from mpc_step import univ_frames  # the benchmark beside this one

    params, vp = MpcParams(), VehicleParams()
    frames = univ_frames(steps, params.tau)
    c = np.array([7.5, 7.0]) + 3.0 * np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float)
    ws = ctl.make_controller(params, vp, np.column_stack([np.tile(c, (60, 1)),
                                                          np.full(240, np.nan)]))
    pose = np.array([c[-1, 0], c[-1, 1], 0.0])
    rec: dict[str, list] = defaultdict(list)
    for ped, vel in frames:
        _acc.clear()
        t0 = time.perf_counter()
        out = ctl.controller_step(ws, pose, 0.0, ctl.Obstacles(ped_pos=ped, ped_vel=vel))
        total = time.perf_counter() - t0
        rec["total"].append(total)
        for ph in PHASES[:-1]:
            rec[ph].append(_acc.get(ph, 0.0))
        rec["rest"].append(total - sum(_acc.values()))
        rec["qps"].append(0 if ws.decision is None else ws.decision.n_qp)
        v, w = saturate_command(out.v, out.w, vp)
        ctl.notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, params.tau)
    arr = {k: np.array(v[1:]) for k, v in rec.items()}
    slow = arr["total"] >= np.percentile(arr["total"], 99)
    out_: dict = {}
    for key in ("total", *PHASES):
        out_[f"{key}_median"] = float(np.median(arr[key])) * 1e3
        out_[f"{key}_slow1"] = float(arr[key][slow].mean()) * 1e3
    out_["qps_slow1"] = float(arr["qps"][slow].mean())
    out_["qps_median"] = float(np.median(arr["qps"]))
    return out_


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--univ", action="store_true",
                    help="also the 50-person univ loop (compiled rows only)")
    args = ap.parse_args(argv)
    _instrument()
    result: dict = {"steps": args.steps, "load_average_1min_start": round(os.getloadavg()[0], 2)}
    mismatch = 0
    for n in (4, 10):
        med, mm = run(n, args.steps)
        mismatch += mm
        for name in ("compiled", "numpy"):
            parts = "  ".join(f"{ph} {med[f'{name}_{ph}']:.3f}" for ph in PHASES)
            print(f"{n:2d} peds {name:8s}: total {med[f'{name}_total']:.3f} ms "
                  f"(cpu {med[f'{name}_cpu']:.3f}) | {parts}", file=sys.stderr)
            for key in ("total", "cpu", *PHASES):
                result[f"peds{n}_{name}_{key}_ms"] = round(med[f"{name}_{key}"], 4)
        result[f"peds{n}_speedup"] = round(med["numpy_total"] / med["compiled_total"], 2)
    result["qp_input_mismatch"] = mismatch
    if args.univ:
        u = run_univ(args.steps)
        for tag in ("median", "slow1"):
            parts = "  ".join(f"{ph} {u[f'{ph}_{tag}']:.3f}" for ph in PHASES)
            print(f"50 peds {tag:8s}: total {u[f'total_{tag}']:.3f} ms | {parts} | "
                  f"QPs {u[f'qps_{tag}']:.1f}", file=sys.stderr)
        result.update({f"peds50_{k}" + ("" if k.startswith("qps") else "_ms"): round(v, 4)
                       for k, v in u.items()})
    result["load_average_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
