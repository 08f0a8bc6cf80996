"""Why is the MPC at rest or slow when a walker reaches it, and why does it stall? (issue 15)

Runs the benchmark's MPC episodes (``hawheel bench``'s scenes, deterministic QPs) and
records, without changing them, which controller stage set each executed command
(the controller's functions are wrapped, as ``jerk_split.py`` does):

- ``idle`` (turn on the spot / end), ``fault_guard``, ``sweep_guard``, ``brake_guard``;
- ``evade_stop``: every evasion sample touches within ``evade.STOP_STEPS`` and the chair
  brakes to rest (``evade.must_stop``);
- ``evade``: the evasion's sample replaced the QP's plan; ``evade_qp``: the QP kept
  nothing clear and the evasion kept its plan;
- ``failed``; ``wait``: the passing decision's *wait* candidate (P's reference at P);
- ``qp_capped``: a feasible plan while the crowd speed limit is below ``v_max``;
  ``qp``: a feasible plan, no cap.

For each episode's first contact with a person: the stage shares over the last
``LAST_S``, the stage of the steps the chair was slow (< ``SLOW_MPS``) in that time,
the speeds, the heading turned on the spot (< ``SPIN_MPS``) in that time, where it
touched (front / side / rear), and whether an escape existed
knowing the recorded future (``search_contacts.truth_escape``, from 1, 2, 3 s before,
forward and with reverse). For a time-out: the share of the episode at rest and the
stages of those steps. The last line is one JSON object.

    PYTHONPATH=. python benchmarks/mpc_struck.py --seeds 96 --first-seed 0 [--out DIR]
        [--set evade_near=3.0] [--no-escape]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core.bench.episode import episode_world, run_episode
from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import density as mdensity
from hawheel_core.mpc import evade as mevade
from hawheel_core.oracle.future import people_future

sys.path.insert(0, str(Path(__file__).resolve().parent))
from jerk_split import guard_label, mpc_scene, overrides, wrap, wrap_stages  # noqa: E402
from mpc_contacts import contact_part  # noqa: E402
from predict_split import write_episodes  # noqa: E402
from search_contacts import BACK_S, SURVIVE_S, truth_escape  # noqa: E402

#: Look-back [s] of the stage shares before a contact.
LAST_S = 3.0
#: The chair counts as slow below this speed [m/s], at rest below ``REST_MPS``.
SLOW_MPS = 0.15
REST_MPS = 0.05
#: Steps slower than this [m/s] count as turning on the spot; a contact after at least
#: ``SPIN_DEG`` [deg] of it in the last ``LAST_S`` counts as spinning.
SPIN_MPS = 0.2
SPIN_DEG = 45.0

_REC: list[dict[str, Any]] = []
_CUR: dict[str, Any] = {}


def _install() -> None:
    """Wrap the controller's stages (recording only): jerk_split's, the evasion's stop
    and the crowd speed limit."""
    wrap_stages(_CUR)
    wrap(mevade, "must_stop", lambda a, r: _CUR.update(stop=bool(r)))
    wrap(ctl, "_density_speed", lambda a, r: _CUR.update(cap=float(r)))
    wrap(mdensity, "speed_caps", lambda a, r: _CUR.update(cap=float(np.min(r))))
    step = ctl.controller_step

    def recorded(ws: Any, pose: np.ndarray, speed: float, obs: Any) -> Any:
        _CUR.clear()
        out = step(ws, pose, speed, obs)
        ev = ws.passing.evade
        _CUR.update(idle=out.status in (ctl.STATUS_TURNING, ctl.STATUS_DONE),
                    wait=bool(ws.passing.waiting) and ws.decision is not None,
                    evade_on=ev is not None, v=float(out.v), v_max=float(ws.params.v_max),
                    ttc=None if ev is None else int(ev.steps_to_contact))
        _REC.append(dict(_CUR))
        return out

    ctl.controller_step = recorded


def label(r: dict[str, Any]) -> str:
    """The stage that set a step's command (module docstring)."""
    guard = guard_label(r)
    if guard is not None:
        return guard
    if r.get("stop"):
        return "evade_stop"
    if r.get("evade_on"):
        moved = not np.allclose(r["safe_u0"], r["qp_u0"], atol=1e-9)
        return "evade" if moved else "evade_qp"
    if r.get("status") == ctl.STATUS_FAILED:
        return "failed"
    if r.get("wait"):
        return "wait"
    if r.get("cap", math.inf) < r.get("v_max", 0.0) - 1e-9:
        return "qp_capped"
    return "qp"


def episode(suite: str, seed: int, over: dict[str, float], escapes: bool) -> dict[str, Any]:
    """One MPC episode's stages and its contact's or time-out's diagnosis."""
    scene = mpc_scene(suite, seed, over)
    _REC.clear()
    ep = run_episode(scene, "mpc")
    tr = ep.trace
    tau = float(scene.world.mpc.tau)
    labels = [label(r) for r in _REC]
    k_all = min(len(tr.t), len(labels))
    rec: dict[str, Any] = {"seed": seed, "outcome": ep.outcome.value,
                           "end_t": round(float(ep.end_t), 2)}
    speed = np.abs(np.asarray(tr.speed[:k_all], float))
    rec["rest_share"] = round(float(np.mean(speed < REST_MPS)), 3) if k_all else 0.0
    rec["rest_stages"] = dict(collections.Counter(
        lab for lab, s in zip(labels[:k_all], speed, strict=True) if s < REST_MPS))
    rec["stages"] = dict(collections.Counter(labels[:k_all]))
    people = [c for c in tr.contacts if str(c.kind) == "pedestrian"]
    if not people:
        if tr.contacts:
            rec["class"] = "wall"
        return rec
    c = people[0]
    kc = min(max(0, int(np.searchsorted(tr.t, c.t, side="right")) - 1), k_all - 1)
    n = int(round(LAST_S / tau))
    last = labels[max(0, kc - n + 1):kc + 1]
    sp = speed[max(0, kc - n + 1):kc + 1]
    j = c.index
    k1 = max(0, kc - int(round(1.0 / tau)))
    pv = tr.ped_vel[k1, j]
    hd = float(tr.pose[k1, 2])
    appr = (math.degrees(abs(math.remainder(math.atan2(pv[1], pv[0]) - hd, 2 * math.pi)))
            if np.hypot(*pv) > 0.1 else math.nan)
    rec.update({
        "t": round(float(c.t), 2), "fault": str(c.fault), "person": c.name,
        "chair_v": round(float(speed[kc]), 2),
        "chair_v_1s": round(float(speed[k1]), 2),
        "walker_v": round(float(np.hypot(*tr.ped_vel[kc, j])), 2),
        "part": contact_part(tr.pose[kc], tr.ped_pos[kc, j], scene.world.robot.vehicle),
        "approach_deg": round(appr) if math.isfinite(appr) else None,
        "present_s": round(float(c.present_s), 2) if math.isfinite(c.present_s) else None,
        "at_rest": bool(speed[kc] < REST_MPS),
        "last_stages": dict(collections.Counter(last)),
        "slow_stages": dict(collections.Counter(
            lab for lab, s in zip(last, sp, strict=True) if s < SLOW_MPS)),
        "stage_at": labels[kc],
        "spin_deg": round(spin_deg(tr.pose[max(0, kc - n):kc + 1, 2],
                                   speed[max(0, kc - n):kc + 1])),
        "evade_share": round(float(np.mean([lab.startswith("evade") for lab in last])), 2)})
    if escapes:
        fut = people_future(scene)
        world = episode_world(scene, "mpc")
        for b in BACK_S:
            m = int(round(b / tau))
            k0 = kc - m
            if k0 < 0 or not np.isfinite(tr.ped_pos[k0, j]).all():
                rec[f"esc_fwd_{b:g}s"] = rec[f"esc_rev_{b:g}s"] = None
                continue
            v0 = float(tr.speed[k0 - 1]) if k0 > 0 else float(world.robot.speed)
            depth = m + int(round(SURVIVE_S / tau))
            for rev in (False, True):
                rec[f"esc_{'rev' if rev else 'fwd'}_{b:g}s"] = truth_escape(
                    fut, scene, world, tr.pose[k0], v0, k0, depth, rev)
    rec["class"] = classify(rec)
    return rec


def spin_deg(heading: np.ndarray, speed: np.ndarray) -> float:
    """Heading turned [deg] over steps slower than ``SPIN_MPS`` (turning on the spot):
    headings (K,) [rad] and speeds (K,) [m/s] of consecutive steps."""
    if len(heading) < 2:
        return 0.0
    turn = np.abs(np.diff(np.unwrap(heading)))
    return float(np.degrees(turn[np.abs(speed[1:]) < SPIN_MPS].sum()))


def classify(r: dict[str, Any]) -> str:
    """One class per contact, the first that fits: ``appeared`` (the walker entered
    the world under 1 s before); ``rest_<stage>`` / ``slow_<stage>`` (at rest or slow at
    the contact: the stage that set most of the slow steps of the last ``LAST_S``);
    ``moving_<stage>`` (the stage at the contact)."""
    if r["present_s"] is not None and r["present_s"] < 1.0:
        return "appeared"
    if r["slow_stages"]:
        top = max(r["slow_stages"].items(), key=lambda kv: kv[1])[0]
        return ("rest_" if r["at_rest"] else "slow_") + top
    return "moving_" + r["stage_at"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suite", default="ethucy")
    ap.add_argument("--seeds", type=int, default=24)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an mpc parameter for every episode (repeatable)")
    ap.add_argument("--no-escape", action="store_true", help="skip the escape searches")
    ap.add_argument("--out", type=Path, default=None, help="write episodes.jsonl here")
    a = ap.parse_args(argv)
    over = overrides(a.set, ap)
    _install()
    t0 = time.time()
    recs = []
    for i, seed in enumerate(range(a.first_seed, a.first_seed + a.seeds)):
        r = episode(a.suite, seed, over, not a.no_escape)
        recs.append(r)
        show = {k: v for k, v in r.items() if k not in ("seed", "outcome", "stages")}
        print(f"[{i + 1}/{a.seeds}] {seed} {r['outcome']} {show}", file=sys.stderr, flush=True)
    n = len(recs)
    hit = [r for r in recs if "last_stages" in r]
    esc = collections.Counter()
    for r in hit:
        for b in BACK_S:
            for d in ("fwd", "rev"):
                if r.get(f"esc_{d}_{b:g}s"):
                    esc[f"{d}_{b:g}s"] += 1
    slow = collections.Counter()
    for r in hit:
        slow.update(r["slow_stages"])
    tout = [r for r in recs if r["outcome"] == "timeout"]
    trest = collections.Counter()
    for r in tout:
        trest.update(r["rest_stages"])
    res = {"suite": a.suite, "first_seed": a.first_seed, "seeds": n, "set": over,
           "success": round(sum(r["outcome"] == "success" for r in recs) / n, 3),
           "contacts": len(hit), "at_rest": sum(r["at_rest"] for r in hit),
           "spinning": sum(r["spin_deg"] >= SPIN_DEG for r in hit),
           "timeouts": len(tout),
           "classes": dict(collections.Counter(r["class"] for r in hit).most_common()),
           "slow_steps_by_stage": dict(slow.most_common()),
           "parts": dict(collections.Counter(r["part"] for r in hit)),
           "escapes": dict(esc),
           "timeout_rest_share": [r["rest_share"] for r in tout],
           "timeout_rest_stages": dict(trest.most_common()),
           "wall_s": round(time.time() - t0)}
    write_episodes(a.out, recs)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
