"""Where a suite's time to goal goes: the chair's loss against the straight line at v_max.

Re-runs a suite's episodes (deterministic QPs, as ``hawheel bench`` does) for the MPC and
the ORCA chair and splits each episode's loss, ``end time - D / v_max`` (D: C's start
distance to the goal less the goal radius), step by step: a step's loss is
``tau (1 - progress rate / v_max)`` (progress: the decrease of C's distance to the goal),
itself ``accel`` (``tau (1 - v_r / v_max)``, v_r = min(v_max, a_max (t + tau)): the ramp
from rest at the whole acceleration limit, which no chair beats), ``speed`` (``tau (v_r -
|v|) / v_max``) and ``detour`` (the rest: heading off the goal's direction). Each step's
speed and detour go to the first class that applies:

- ``final``: C within ``FINAL_M`` of the goal (braking to rest on it);
- ``startup``: before C first reaches ``0.9 v_max`` with no passing threat;
- ``evade``: the evasion or a guard changed the command (``mpc.evade``, ``mpc.sweep``);
- ``wait``: the passing decision executed *wait*;
- ``density``: the density speed limit (``mpc.density_speed``) is below v_max and the
  plan's first speed is within 0.03 m/s of it;
- ``passing``: threats with passing sides (``mpc.decide``), split by C's speed: below
  ``0.9 v_max`` (``passing_slow``) or not (``passing_fast``);
- ``free``: no threat (the cruise cap, turning back).

The ORCA chair's steps take ``final``, ``startup`` or ``free``. The last line is one JSON
object: per planner the mean time, the mean accel loss, the mean loss per class (speed,
detour), the time below 0.9 v_max and the path length.

    PYTHONPATH=. python benchmarks/time_split.py --suite circle --seeds 100 \\
        --first-seed 20000 [--planners mpc,orca] [--set mpc.personal_gap_ramp=4]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

import numpy as np

from hawheel_core import sim
from hawheel_core.agents.chairs import ChairCommand, MpcChair, Seen
from hawheel_core.bench.episode import episode_world, outcome_of
from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
from hawheel_core.bench.scenes import make_scene
from hawheel_core.mpc import controller as ctl
from hawheel_core.trace import StepStatus

#: C within this distance [m] of the goal: the final approach.
FINAL_M = 1.2
CLASSES = ("final", "startup", "evade", "wait", "density", "passing_slow", "passing_fast",
           "free")


class RecordingMpcChair(MpcChair):
    """The MPC, recording each step's class inputs (module docstring)."""

    def __init__(self, world: Any) -> None:
        mp = dataclasses.replace(world.mpc, time_limit=sim.NO_TIME_LIMIT_S)
        super().__init__(mp, world.robot.vehicle, sim.waypoints_of(world, None))
        self.log: list[dict] = []

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        obs = self.obstacles(seen)
        out = ctl.controller_step(self.ws, pose.copy(), speed, obs)
        ws = self.ws
        cap = ctl._density_speed(ws, pose, obs)
        plan_v = float(np.hypot(*(out.predicted[1] - out.predicted[0]))) / ws.params.tau
        dec = ws.decision
        self.log.append({"threats": 0 if dec is None else len(dec.people),
                         "wait": bool(dec is not None and dec.wait),
                         "evade": ws.passing.evade is not None or int(out.guard) != 0,
                         "cap": cap, "plan_v": plan_v})
        return ChairCommand(
            v=float(out.v), w=float(out.w), u=np.asarray(out.u, float).reshape(2),
            predicted=np.asarray(out.predicted, float).reshape(-1, 2),
            status=StepStatus(int(out.status)), waypoint_index=int(out.waypoint_index),
            done=bool(out.done), solve_ms=float(out.solve_ms), guard=int(out.guard))


def classify(log: list[dict] | None, k: int, d: float, started: bool, v_max: float,
             v: float) -> str:
    """The class of step ``k`` (module docstring); ``log`` None: a baseline chair."""
    if d <= FINAL_M:
        return "final"
    rec = None if log is None or k >= len(log) else log[k]
    if not started and (rec is None or rec["threats"] == 0):
        return "startup"
    if rec is None:
        return "free"
    if rec["evade"]:
        return "evade"
    if rec["wait"]:
        return "wait"
    if rec["cap"] < v_max - 1e-9 and rec["plan_v"] >= rec["cap"] - 0.03:
        return "density"
    if rec["threats"]:
        return "passing_slow" if v < 0.9 * v_max else "passing_fast"
    return "free"


def split(trace: Any, log: list[dict] | None, goal: np.ndarray, goal_radius: float,
          v_max: float, a_max: float, tau: float, end_t: float) -> dict:
    """One episode's loss per class (speed, detour) [s] and its figures."""
    pos = trace.pose[:, :2]
    d = np.hypot(*(pos - goal).T)
    D = d[0] - goal_radius
    out = {c: [0.0, 0.0] for c in CLASSES}
    accel = 0.0
    started = False
    slow = 0.0
    n = len(trace.t) - 1
    for k in range(n):
        v = abs(float(trace.speed[k]))
        started = started or v >= 0.9 * v_max
        prog = (d[k] - d[k + 1]) / tau
        c = classify(log, k, d[k], started, v_max, v)
        v_r = min(v_max, a_max * (float(trace.t[k]) + tau))
        accel += tau * (1.0 - v_r / v_max)
        sp = tau * (v_r - v) / v_max
        out[c][0] += sp
        out[c][1] += tau * (1.0 - prog / v_max) - sp - tau * (1.0 - v_r / v_max)
        slow += tau * (v < 0.9 * v_max)
    path = float(np.sum(np.hypot(*np.diff(pos, axis=0).T)))
    return {"time": end_t, "loss": end_t - D / v_max, "accel": accel, "classes": out,
            "slow_s": slow,
            "path_m": path}


def run(suite: str, seed: int, planner: str, overrides: dict) -> dict:
    scene = make_scene(suite, seed)
    mpc = dataclasses.replace(scene.world.mpc, time_limit=DETERMINISTIC_QP_TIME_S,
                              **overrides)
    scene = dataclasses.replace(scene, world=dataclasses.replace(scene.world, mpc=mpc))
    world = episode_world(scene, planner)
    chair = RecordingMpcChair(world) if planner == "mpc" else None
    trace = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
    outcome, end_t = outcome_of(trace, scene.time_limit)
    rec = split(trace, None if chair is None else chair.log, np.asarray(scene.goal, float),
                float(scene.goal_radius), float(world.mpc.v_max), float(world.mpc.a_max),
                float(world.mpc.tau), end_t)
    rec.update(seed=seed, planner=planner, outcome=str(outcome))
    return rec


def summary(recs: list[dict]) -> dict:
    n = len(recs)
    cls = {c: [round(sum(r["classes"][c][j] for r in recs) / n, 3) for j in (0, 1)]
           for c in CLASSES}
    return {"n": n, "success": sum(r["outcome"] == "success" for r in recs) / n,
            "time": round(sum(r["time"] for r in recs) / n, 3),
            "loss": round(sum(r["loss"] for r in recs) / n, 3),
            "accel": round(sum(r["accel"] for r in recs) / n, 3),
            "slow_s": round(sum(r["slow_s"] for r in recs) / n, 3),
            "path_m": round(sum(r["path_m"] for r in recs) / n, 3), "classes": cls}


def _value(s: str) -> Any:
    try:
        return json.loads(s)
    except json.JSONDecodeError:
        return s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="circle")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=20000)
    ap.add_argument("--planners", default="mpc,orca")
    ap.add_argument("--set", action="append", default=[],
                    help="mpc.NAME=VALUE, an MPC parameter for the run")
    ap.add_argument("--episodes", action="store_true", help="print each episode's split")
    a = ap.parse_args(argv)
    over = {}
    for s in a.set:
        k, v = s.split("=", 1)
        over[k.removeprefix("mpc.")] = _value(v)
    res: dict[str, Any] = {"suite": a.suite, "first_seed": a.first_seed, "set": over}
    for planner in a.planners.split(","):
        recs = []
        for seed in range(a.first_seed, a.first_seed + a.seeds):
            r = run(a.suite, seed, planner, over if planner == "mpc" else {})
            recs.append(r)
            if a.episodes:
                print(json.dumps({"seed": seed, "planner": planner, "time": r["time"],
                                  "outcome": r["outcome"], "slow_s": round(r["slow_s"], 2),
                                  "path_m": round(r["path_m"], 2),
                                  **{c: round(sum(v), 2) for c, v in r["classes"].items()
                                     if sum(v) != 0.0}}), file=sys.stderr)
        res[planner] = summary(recs)
        res[planner]["seeds"] = [r["seed"] for r in recs]
        res[planner]["times"] = [round(r["time"], 2) for r in recs]
        s = res[planner]
        print(f"{planner}: time {s['time']:.2f} s, loss {s['loss']:.2f} s (accel "
              f"{s['accel']:.2f} s), below 0.9 v_max {s['slow_s']:.2f} s, path "
              f"{s['path_m']:.2f} m", file=sys.stderr)
        for c, (sp, de) in s["classes"].items():
            if sp or de:
                print(f"  {c:13s} speed {sp:5.2f} s  detour {de:5.2f} s", file=sys.stderr)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
