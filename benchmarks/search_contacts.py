"""Why is the search-or-MPC chair struck? Its contacts on a blind suite, one by one (issue 15).

Runs a search-or-MPC planner (``oracle.receding.SEARCH_PLANNERS``, default
``search_mpc_strict``) on ``ethucy`` (or any blind suite) and, for each episode's first
contact with a person, records:

- who drove in the last ``LAST_S`` (the search: a motion clear of the grown
  prediction; else the MPC) and whether any searched motion was clear in that time;
- the chair's speed and the walker's speed, where it touched (front / side / rear) and
  the walker's approach: the angle between its velocity and the chair's heading
  (0 deg: from behind, 180 deg: head-on), 1 s before the contact;
- how far the walker's true position at the contact lies from the constant-velocity
  prediction made 1, 2 and 3 s before, against the search's allowance (margin +
  growth x time ahead);
- whether an escape existed, knowing the true future (the oracle's kernel over the
  recorded people, from the chair's state 1, 2 and 3 s before, to survive until
  ``SURVIVE_S`` after the contact): forward only (the receding search's lattice, which
  turns in place) and with reverse.

Then a class per contact (:func:`classify`) and the counts. The recorded future is
read only here, for the diagnosis. The last line is one JSON object.

    PYTHONPATH=. python benchmarks/search_contacts.py --seeds 96 --first-seed 0 \\
        [--planner search_mpc_strict] [--out DIR]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world, outcome_of
from hawheel_core.bench.scenes import make_scene
from hawheel_core.oracle import kernel
from hawheel_core.oracle.future import Future, people_future
from hawheel_core.oracle.receding import (
    CLEAR,
    SEARCH_PLANNERS,
    RecedingSpec,
    search_or_mpc_chair,
)
from hawheel_core.oracle.search import CONSERVATIVE, chair_tuple, lattice_tuple

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpc_contacts import contact_part  # noqa: E402
from predict_split import write_episodes  # noqa: E402

#: Look-back for who drove [s]; escapes must survive this long after the contact [s].
LAST_S = 2.0
SURVIVE_S = 3.0
#: Look-backs [s] of the prediction error and the escape searches.
BACK_S = (1.0, 2.0, 3.0)
ESCAPE_NODES = 30_000


def truth_escape(fut: Future, scene: Any, world: Any, pose: np.ndarray, speed: float,
                 k0: int, depth: int, reverse: bool) -> bool:
    """A lattice motion from (pose, speed) at step k0 clear of the recorded people for
    ``depth`` steps (the oracle's conservative contact test)."""
    spec = replace(CONSERVATIVE, reverse=reverse, max_nodes=ESCAPE_NODES, h_weight=1.5)
    K = fut.pos.shape[0]
    idx = np.minimum(np.arange(k0, k0 + depth + 1), K - 1)
    pos = np.ascontiguousarray(fut.pos[idx], dtype=float)
    spd = np.nan_to_num(np.hypot(*np.moveaxis(np.diff(pos, axis=0), 2, 0)) / fut.tau)
    walls = [np.asarray(w, float) for w in fut.walls]
    xy = np.concatenate(walls) if walls else np.zeros((0, 2))
    ptr = np.cumsum([0] + [len(w) for w in walls]).astype(np.int64)
    bodies = kernel.Bodies(pos, np.ascontiguousarray(xy), ptr, np.ascontiguousarray(spd))
    chair = chair_tuple(world.robot.vehicle, world.mpc, int(world.sim.substeps), spec,
                        np.asarray(scene.goal, float), float(scene.goal_radius))
    lat = lattice_tuple(world.mpc, world.robot.vehicle, spec, depth, horizon_goal=True)
    i0 = int(min(max(round(speed / lat.dv), lat.v_lo), lat.v_hi))
    out = kernel.astar(float(pose[0]), float(pose[1]), float(pose[2]), i0, bodies, chair,
                       lat)
    return int(out[0]) == kernel.FOUND


def contact_record(tr: Any, outcomes: list[int], fut: Future, scene: Any, world: Any,
                   spec: RecedingSpec) -> dict[str, Any]:
    """The diagnosis of ``tr``'s first contact (module docstring)."""
    c = tr.contacts[0]
    tau = float(world.mpc.tau)
    kc = max(0, int(np.searchsorted(tr.t, c.t, side="right")) - 1)
    kc = min(kc, len(outcomes) - 1)
    j = c.index
    n_last = int(round(LAST_S / tau))
    recent = outcomes[max(0, kc - n_last + 1):kc + 1]
    clear = [o in CLEAR for o in recent]
    k1 = max(0, kc - int(round(1.0 / tau)))
    hd = float(tr.pose[k1, 2])
    pv = tr.ped_vel[k1, j]
    approach = (math.degrees(abs(math.remainder(math.atan2(pv[1], pv[0]) - hd, 2 * math.pi)))
                if np.hypot(*pv) > 0.1 else math.nan)
    rec: dict[str, Any] = {
        "t": round(float(c.t), 2), "fault": str(c.fault), "person": c.name,
        "chair_v": round(float(abs(tr.speed[kc])), 2),
        "chair_v_1s": round(float(abs(tr.speed[k1])), 2),
        "walker_v": round(float(np.hypot(*tr.ped_vel[kc, j])), 2),
        "part": contact_part(tr.pose[kc], tr.ped_pos[kc, j], world.robot.vehicle),
        "approach_deg": round(approach, 0) if math.isfinite(approach) else None,
        "mpc_share": round(1.0 - float(np.mean(clear)), 2) if clear else 1.0,
        "search_last": bool(clear[-1]) if clear else False,
        "clear_any": bool(any(clear)),
        "handover_s": round(tau * (kc - max([k for k in range(kc + 1) if outcomes[k] in
                                             CLEAR], default=-1)), 2),
        "budget_share": round(float(np.mean([o == kernel.BUDGET for o in recent])), 2),
        "present_s": round(float(c.present_s), 2) if math.isfinite(c.present_s) else None}
    for b in BACK_S:
        m = int(round(b / tau))
        k0 = kc - m
        if k0 < 0 or not np.isfinite(tr.ped_pos[k0, j]).all():
            rec[f"dev_{b:g}s"] = None
            rec[f"esc_fwd_{b:g}s"] = rec[f"esc_rev_{b:g}s"] = None
            continue
        pred = tr.ped_pos[k0, j] + (float(c.t) - tr.t[k0]) * tr.ped_vel[k0, j]
        true = tr.ped_pos[kc, j] + (float(c.t) - tr.t[kc]) * tr.ped_vel[kc, j]
        rec[f"dev_{b:g}s"] = round(float(np.hypot(*(true - pred))), 2)
        rec[f"allow_{b:g}s"] = round(spec.margin + spec.growth * (float(c.t) - tr.t[k0]), 2)
        speed0 = float(tr.speed[k0 - 1]) if k0 > 0 else float(world.robot.speed)
        depth = m + int(round(SURVIVE_S / tau))
        rec[f"esc_fwd_{b:g}s"] = truth_escape(fut, scene, world, tr.pose[k0], speed0, k0,
                                              depth, False)
        rec[f"esc_rev_{b:g}s"] = truth_escape(fut, scene, world, tr.pose[k0], speed0, k0,
                                              depth, True)
    rec["class"] = classify(rec)
    return rec


def classify(r: dict[str, Any]) -> str:
    """One class per contact, the first that fits:

    - ``appeared``: the walker entered the world under 1 s before the contact;
    - ``no_escape_3s``: no escape forward or backward even from 3 s before, knowing the
      future (an earlier decision, or none);
    - ``reverse_only``: forward escapes none from 1 s or 2 s before, reverse would;
    - ``mispredicted``: the search drove at some step in the last 2 s and the walker
      left the grown prediction (deviation 1 s or 2 s before beyond the allowance);
    - ``mpc_late``: the MPC drove the whole last 2 s (no motion clear of the grown
      prediction) while a forward escape existed 2 s before;
    - ``search_late``: the search drove and a forward escape existed 2 s before;
    - ``other``.
    """
    if r["present_s"] is not None and r["present_s"] < BACK_S[0]:
        return "appeared"
    fwd = [r.get(f"esc_fwd_{b:g}s") for b in BACK_S]
    rev = [r.get(f"esc_rev_{b:g}s") for b in BACK_S]
    if not any(fwd) and not any(rev):
        return "no_escape_3s"
    if not fwd[0] and not fwd[1] and (rev[0] or rev[1]):
        return "reverse_only"
    dev = [(r.get(f"dev_{b:g}s"), r.get(f"allow_{b:g}s")) for b in BACK_S[:2]]
    if r["clear_any"] and any(d is not None and d > a for d, a in dev):
        return "mispredicted"
    if not r["clear_any"] and (fwd[1] or fwd[0]):
        return "mpc_late"
    if fwd[1] or fwd[0]:
        return "search_late"
    return "other"


def run_one(suite: str, seed: int, planner: str, spec: RecedingSpec | None = None
            ) -> dict[str, Any]:
    """One episode of ``planner`` (or ``spec``) and its contact's diagnosis."""
    scene = make_scene(suite, seed)
    world = episode_world(scene, "mpc")
    spec = spec or SEARCH_PLANNERS[planner]
    chair = search_or_mpc_chair(world, spec)
    t0 = time.process_time()
    tr = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
    outcome, end_t = outcome_of(tr, scene.time_limit)
    rec: dict[str, Any] = {"seed": seed, "label": scene.label, "outcome": outcome.value,
                           "end_t": round(end_t, 2),
                           "mpc_share": round(chair.mpc_steps / max(1, len(chair.outcomes)), 3)}
    if tr.contacts and str(tr.contacts[0].kind) == "pedestrian":
        rec.update(contact_record(tr, chair.outcomes, people_future(scene), scene, world,
                                  spec))
    elif tr.contacts:
        rec.update({"class": "wall", "fault": str(tr.contacts[0].fault)})
    rec["cpu_s"] = round(time.process_time() - t0, 2)
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="ethucy")
    ap.add_argument("--seeds", type=int, default=24)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--planner", default="search_mpc_strict", choices=sorted(SEARCH_PLANNERS))
    ap.add_argument("--out", type=Path, default=None, help="write episodes.jsonl here")
    a = ap.parse_args(argv)
    recs = []
    for i, seed in enumerate(range(a.first_seed, a.first_seed + a.seeds)):
        r = run_one(a.suite, seed, a.planner)
        recs.append(r)
        print(f"[{i + 1}/{a.seeds}] {seed} {r['label']}: {r['outcome']} {r.get('class', '')} "
              f"{ {k: v for k, v in r.items() if k not in ('seed', 'label', 'outcome')} }",
              file=sys.stderr)
    n = len(recs)
    res = {"suite": a.suite, "first_seed": a.first_seed, "seeds": n, "planner": a.planner,
           "success": round(sum(r["outcome"] == "success" for r in recs) / n, 3),
           "classes": dict(collections.Counter(r["class"] for r in recs if "class" in r)),
           "parts": dict(collections.Counter(r["part"] for r in recs if "part" in r))}
    write_episodes(a.out, recs)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
