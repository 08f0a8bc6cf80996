"""Why the MPC's benchmark episodes end in contact: class and reason of each one.

Re-runs the MPC episodes of a ``hawheel bench`` output that ended in a collision (they
are deterministic) and prints, per contact: the loop's label (``at_fault`` / ``unseen``
/ ``struck``, ``collision.fault_of``), how long the person had been in the world
(``present_s``, the loop's), where on the footprint the person touched (front / side / rear, from
the person's centre in the chair frame at the contact), both speeds along the line
between them, the person's speed, whether the person came from behind the chair's
heading and the MPC status of the last steps (violation = no plan kept clear of every
predicted box). The last line is one JSON object: counts per label, footprint part and
reason.

    python benchmarks/mpc_contacts.py bench_results/circle_blind [--max 40]

Reasons (first that applies): ``wall`` (a wall contact); ``appeared`` (labelled
``unseen``: the person entered the world less than the chair's stopping time before
the contact, a replayed track that begins beside the chair); ``unavoidable-struck`` (chair
at rest or moving away, the person walked into it, after a violation in the last 1 s:
no plan kept clear) or ``struck``; ``infeasible`` (at fault, after a violation in the
last 1 s); ``from-behind`` (the person came from behind the chair's heading, faster
than it); ``other``.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from hawheel_core.bench.episode import run_episode
from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
from hawheel_core.bench.scenes import make_scene
from hawheel_core.params import VehicleParams


def contact_part(pose: np.ndarray, person: np.ndarray, vp: VehicleParams) -> str:
    """``front``, ``rear`` or ``side``: where the person's centre lies about the footprint."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = person - pose[:2]
    lx = c * d[0] + s * d[1] - vp.footprint_offset
    if abs(lx) <= vp.length / 2.0:
        return "side"
    return "front" if lx > 0 else "rear"


def analyse(suite: str, seed: int) -> list[dict]:
    scene = make_scene(suite, seed)
    mpc = replace(scene.world.mpc, time_limit=DETERMINISTIC_QP_TIME_S)
    scene = replace(scene, world=replace(scene.world, mpc=mpc))
    ep = run_episode(scene, "mpc")
    tr = ep.trace
    vp = scene.world.robot.vehicle
    out = []
    for c in tr.contacts[:1]:
        k = max(0, int(np.searchsorted(tr.t, c.t, side="right")) - 1)
        pose = tr.pose[k]
        rec = {"suite": suite, "seed": seed, "t": round(float(c.t), 2), "kind": str(c.kind),
               "fault": str(c.fault), "chair_speed": round(float(c.chair_speed), 2),
               "other_speed": round(float(c.other_speed), 2)}
        recent = tr.status[max(0, k - 5):k + 1]
        names = list(ep.status_names)
        viol = names.index("violation") if "violation" in names else -1
        rec["violation_recent"] = bool(np.any(recent == viol))
        if str(c.kind) == "pedestrian":
            p = tr.ped_pos[k, c.index]
            v = tr.ped_vel[k, c.index]
            rec["part"] = contact_part(pose, p, vp)
            head = np.array([math.cos(pose[2]), math.sin(pose[2])])
            rel = p - pose[:2]
            rec["person_speed"] = round(float(np.hypot(*v)), 2)
            rec["from_behind"] = bool(rel @ head < 0 and v @ head > abs(tr.speed[k]))
            rec["present_s"] = (round(float(c.present_s), 2) if math.isfinite(c.present_s)
                                else None)
        else:
            rec["part"] = "wall"
        if rec["kind"] != "pedestrian":
            reason = "wall"
        elif rec["fault"] == "unseen":
            reason = "appeared"
        elif rec["fault"] == "struck":
            reason = "unavoidable-struck" if rec["violation_recent"] else "struck"
        elif rec["violation_recent"]:
            reason = "infeasible"
        elif rec.get("from_behind"):
            reason = "from-behind"
        else:
            reason = "other"
        rec["reason"] = reason
        out.append(rec)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a hawheel bench output directory")
    ap.add_argument("--max", type=int, default=40, help="at most this many episodes")
    args = ap.parse_args(argv)
    eps = [json.loads(line) for line in (args.run / "episodes.jsonl").read_text().splitlines()
           if line.strip()]
    hits = [e for e in eps if e["planner"] == "mpc" and e["outcome"] == "collision"]
    rows = []
    for e in hits[: args.max]:
        for r in analyse(e["suite"], int(e["seed"])):
            rows.append(r)
            print(json.dumps(r), file=sys.stderr)
    count = collections.Counter
    print(json.dumps({"episodes": len([e for e in eps if e["planner"] == "mpc"]),
                      "collisions": len(hits), "analysed": len(rows),
                      "fault": count(r["fault"] for r in rows),
                      "part": count(r["part"] for r in rows),
                      "reason": count(r["reason"] for r in rows),
                      "fault_reason": count(f"{r['fault']}/{r['reason']}" for r in rows),
                      "at_fault_seeds": sorted(r["seed"] for r in rows
                                               if r["fault"] == "at_fault")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
