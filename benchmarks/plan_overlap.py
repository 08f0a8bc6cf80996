"""Does the MPC's accepted plan keep the whole chair out of people? (issue 15 item 1)

The QP holds P's positions against each person's polygon, moved in by the footprint's
support at headings linearised about the previous plan (``mpc.rows``). This script
checks every step's plan as the chair would drive it: the plan's inputs rolled out
with their own headings (``footprint.predicted_headings``; C = P - eps e), the
rectangle footprint at each horizon step against each person's body disc
(``BODY_RADIUS_M``) at constant velocity from what the controller saw, the clearance
the loop judges contacts by (``collision.disc_clearance``). Recording only: the
controller is wrapped, nothing it does changes.

A step is an **overlap** when its plan's clearance falls below ``-TOL_M`` at some
step 1..K (``--steps``, default ``NEAR_STEPS``: the next second, where a contact is
decided; the horizon's far end is replanned many times before it is driven). An
overlap the controller accepted (status ``ok`` or ``slack``: neither the evasion nor
the exact penalty reacted) is what the rows' linearisation and their cap let through.
Per run: its outcome, steps, overlaps by status, and whether an accepted overlap came
in the ``BEFORE_S`` before its first contact with a person.

    PYTHONPATH=. python benchmarks/plan_overlap.py --scenario scenarios/thesis/6_1_5b.yaml
        [--set horizon_jerk_weight=0.1] [--steps 10]
    PYTHONPATH=. python benchmarks/plan_overlap.py --suite circle_blind --seeds 50
        --first-seed 20000

The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import collision, sim
from hawheel_core.bench.episode import outcome_of, run_episode
from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import footprint as fp
from hawheel_core.params import BODY_RADIUS_M, VehicleParams
from hawheel_core.trace import ContactKind

sys.path.insert(0, str(Path(__file__).resolve().parent))
from jerk_split import mpc_scene, overrides  # noqa: E402

#: Clearance [m] below which a plan step counts as an overlap (QP accuracy, mm).
TOL_M = 0.005
#: Plan steps checked by default (1 s at tau 0.2 s).
NEAR_STEPS = 5
#: Look-back [s] before the first contact for an accepted overlap.
BEFORE_S = 2.0
#: Statuses under which the controller executes its plan unchanged by the evasion.
ACCEPTED = (ctl.STATUS_OK, ctl.STATUS_SLACK)


def plan_clearances(pose: np.ndarray, u: np.ndarray, p_pos: np.ndarray,
                    ped_pos: np.ndarray, ped_vel: np.ndarray, eps: float, tau: float,
                    vp: VehicleParams) -> np.ndarray:
    """Smallest footprint clearance (N+1,) [m] to any person at each plan step: the
    plan's P positions ``p_pos`` (N+1, 2) with headings rolled out from ``pose[2]``
    under P velocities ``u`` (N, 2); people (M, 2) at constant velocity from
    ``ped_pos``, ``ped_vel``; +inf without people."""
    n1 = len(p_pos)
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.nan_to_num(np.asarray(ped_vel, float).reshape(-1, 2))
    ok = np.isfinite(pp).all(axis=1)
    pp, pv = pp[ok], pv[ok]
    out = np.full(n1, math.inf)
    if not len(pp):
        return out
    th = fp.predicted_headings(float(pose[2]), np.asarray(u, float), eps, tau, vp.w_max)
    for k in range(n1):
        c = p_pos[k] - eps * np.array([math.cos(th[k]), math.sin(th[k])])
        q = np.array([c[0], c[1], th[k]])
        out[k] = float(collision.disc_clearance(q, vp, pp + k * tau * pv, BODY_RADIUS_M).min())
    return out


def first_overlap(clr: np.ndarray, steps: int) -> int | None:
    """The first plan step in 1..``steps`` whose clearance is below ``-TOL_M``, or None."""
    bad = np.flatnonzero(clr[1:steps + 1] < -TOL_M)
    return int(bad[0]) + 1 if len(bad) else None


def recorder(rec: list[dict[str, Any]], steps: int, step: Any = ctl.controller_step) -> Any:
    """A stand-in backend for ``sim.simulate``: the controller ``step``, each step's plan
    checked (:func:`plan_clearances`) into ``rec``."""

    def controller_step(ws: Any, pose: np.ndarray, speed: float, obs: Any) -> Any:
        out = step(ws, pose, speed, obs)
        p = ws.params
        clr = plan_clearances(pose, ws.u_prev, out.predicted, obs.ped_pos, obs.ped_vel,
                              p.eps, p.tau, ws.vehicle)
        k = first_overlap(clr, steps)
        rec.append({"status": int(out.status), "overlap_k": k,
                    "min_clr": float(np.min(clr[1:steps + 1]))})
        return out

    return type("Recorded", (), {
        "Obstacles": ctl.Obstacles, "make_controller": staticmethod(ctl.make_controller),
        "controller_step": staticmethod(controller_step),
        "notify_applied": staticmethod(ctl.notify_applied)})


def summarise(rec: list[dict[str, Any]], tau: float, contact_t: float | None) -> dict:
    """One episode's overlap counts by status and the accepted one before its contact."""
    over = [(i, r) for i, r in enumerate(rec) if r["overlap_k"] is not None]
    by = {ctl.STATUS_NAMES[s]: sum(r["status"] == s for _, r in over)
          for s in sorted({r["status"] for _, r in over})}
    acc = [i for i, r in over if r["status"] in ACCEPTED]
    before = (contact_t is not None
              and any(contact_t - BEFORE_S <= i * tau <= contact_t for i in acc))
    return {"steps": len(rec), "overlaps": by, "accepted_overlaps": len(acc),
            "first_accepted_t": round(acc[0] * tau, 2) if acc else None,
            "accepted_before_contact": bool(before)}


def _person_contact(trace: Any) -> float | None:
    ts = [c.t for c in trace.contacts if c.kind == ContactKind.PEDESTRIAN]
    return min(ts) if ts else None


def run_scenario(path: Path, over: dict[str, Any], steps: int) -> dict[str, Any]:
    """The scenario file's run (lidar off: the controller sees the people)."""
    from hawheel_core.scenario import load_world

    w = load_world(path)
    w = dataclasses.replace(w, sim=dataclasses.replace(w.sim, lidar=False),
                            mpc=dataclasses.replace(w.mpc, **over))
    rec: list[dict[str, Any]] = []
    tr = sim.simulate(w, np.random.default_rng(w.seed), controller=recorder(rec, steps))
    outcome, _ = outcome_of(tr, float(w.sim.duration))
    ct = _person_contact(tr)
    return {"name": path.stem, "outcome": outcome.value, "contact_t": ct,
            **summarise(rec, float(w.mpc.tau), ct)}


def run_bench(suite: str, seed: int, over: dict[str, Any], steps: int) -> dict[str, Any]:
    """One benchmark MPC episode (``hawheel bench``'s scene, deterministic QPs)."""
    scene = mpc_scene(suite, seed, over)
    rec: list[dict[str, Any]] = []
    step = ctl.controller_step
    ctl.controller_step = recorder(rec, steps, step).controller_step  # what run_episode calls
    try:
        ep = run_episode(scene, "mpc")
    finally:
        ctl.controller_step = step
    ct = _person_contact(ep.trace)
    return {"name": f"{suite} {seed}", "outcome": ep.outcome.value, "contact_t": ct,
            **summarise(rec, float(scene.world.mpc.tau), ct)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", type=Path, action="append", default=[],
                    help="a scenario file (repeatable); else the benchmark suite")
    ap.add_argument("--suite", default="circle_blind")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=NEAR_STEPS,
                    help=f"plan steps checked (default {NEAR_STEPS})")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an mpc parameter for every run (repeatable)")
    a = ap.parse_args(argv)
    over = overrides(a.set, ap)
    steps = a.steps
    t0 = time.time()
    jobs = ([("scenario", p) for p in a.scenario] if a.scenario else
            [("bench", s) for s in range(a.first_seed, a.first_seed + a.seeds)])
    recs = []
    for i, (kind, x) in enumerate(jobs):
        r = (run_scenario(x, over, steps) if kind == "scenario"
             else run_bench(a.suite, x, over, steps))
        recs.append(r)
        print(f"[{i + 1}/{len(jobs)}] {json.dumps(r)}", file=sys.stderr, flush=True)
    hit = [r for r in recs if r["contact_t"] is not None]
    res = {"suite": None if a.scenario else a.suite,
           "first_seed": None if a.scenario else a.first_seed, "runs": len(recs),
           "set": over, "steps": a.steps, "tol_m": TOL_M,
           "plan_steps": sum(r["steps"] for r in recs),
           "accepted_overlap_steps": sum(r["accepted_overlaps"] for r in recs),
           "runs_with_accepted_overlap": sum(r["accepted_overlaps"] > 0 for r in recs),
           "person_contacts": len(hit),
           "contacts_after_accepted_overlap": sum(r["accepted_before_contact"] for r in hit),
           "wall_s": round(time.time() - t0, 1)}
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
