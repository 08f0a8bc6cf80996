"""Where the MPC's jerk comes from: C's jerk² split by the controller stage that set each
executed command.

Runs the benchmark's MPC episodes (``hawheel bench``'s scenes, deterministic QPs) and
watches each controller step's stages without changing them (the controller's
functions are wrapped to record their results): the QP's plan (``_read_solution``), the
evasion (``_evade``), the braking guard (``evade.guard``), the sweep and fault guards,
the turn on the spot / end phases. Each step gets the label of the last stage that
changed its command; a QP step is further split by the passing decision (``mpc.decide``:
a side flip, a change of the threat set, threats on/off, *wait* toggled, or the same
decision held), a reference jump (the horizon's end moves over ``REF_JUMP_M``), or a
saturated turn rate. C's jerk ``J_k = (V_k - 2 V_{k-1} + V_{k-2}) / tau^2`` (V the
planar velocity of the applied command, as ``bench.metrics`` over the episode's full
steps) is charged to step k, whose command is the newest in it. Per label: share of the
sum of J², share of the steps, the longitudinal share of its J² (along the heading) and
the share at |v| < ``SLOW_MPS``; then the J² of QP steps right after a guard or evasion
step (its release). The last line is one JSON object.

    PYTHONPATH=. python benchmarks/jerk_split.py --suite square --seeds 100 \\
        --first-seed 20000 [--set chair_jerk_weight=0.3]
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import sys
import time
from typing import Any

import numpy as np

from hawheel_core.bench.episode import run_episode
from hawheel_core.bench.runner import Job, job_scene
from hawheel_core.bench.variants import parse_overrides
from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import evade as mevade

#: A QP step whose reference at the horizon's end moved farther than this [m] from the
#: last step's is a reference jump.
REF_JUMP_M = 0.3
#: Steps slower than this [m/s] count as turning on the spot.
SLOW_MPS = 0.2
GUARDS = ("idle", "fault_guard", "sweep_guard", "brake_guard", "evade", "failed")

_REC: list[dict[str, Any]] = []
_CUR: dict[str, Any] = {}


def wrap(mod: Any, name: str, post: Any) -> None:
    """Replace ``mod.name`` by a call that runs ``post(args, result)`` after it."""
    f = getattr(mod, name)

    def g(*a: Any, **k: Any) -> Any:
        r = f(*a, **k)
        post(a, r)
        return r

    setattr(mod, name, g)


def wrap_stages(cur: dict[str, Any]) -> None:
    """Record into ``cur``, each controller step, what its stages did: the QP's u(0)
    and status, the safeguarded u(0), the braking guard, the sweep and fault guards."""
    wrap(ctl, "_read_solution", lambda a, r: cur.update(qp_u0=r[0][0].copy(), status=r[1]))
    wrap(ctl, "_safeguard", lambda a, r: cur.update(safe_u0=r[0].copy()))
    wrap(mevade, "guard", lambda a, r: cur.update(brake=r is not None))
    wrap(ctl, "_sweep_guard", lambda a, r: cur.update(sweep=int(r[2])))
    wrap(ctl, "_fault_guard", lambda a, r: cur.update(
        fault=not np.allclose(np.asarray(a[4]), np.asarray(r[1]))))


def _install() -> None:
    """Wrap the controller's stages (recording only)."""
    wrap_stages(_CUR)
    step = ctl.controller_step

    def recorded(ws: Any, pose: np.ndarray, speed: float, obs: Any) -> Any:
        _CUR.clear()
        out = step(ws, pose, speed, obs)
        d = ws.decision
        _CUR.update(
            dec=None if d is None else (dict(zip(d.people, d.sides, strict=True)), bool(d.wait)),
            evade_on=ws.passing.evade is not None, ref=np.asarray(out.reference, float).copy(),
            w=float(out.w), w_max=ws.vehicle.w_max,
            idle=out.status in (ctl.STATUS_TURNING, ctl.STATUS_DONE))
        _REC.append(dict(_CUR))
        return out

    ctl.controller_step = recorded


def _decision_label(r: dict[str, Any], prev: dict[str, Any]) -> str | None:
    pd, cd = prev.get("dec"), r["dec"]
    if prev.get("idle") or pd == cd:
        return None
    if pd is None or cd is None:
        return "qp:threats on/off"
    if pd[1] != cd[1]:
        return "qp:wait toggled"
    if set(pd[0]) == set(cd[0]):
        return "qp:side flip"
    if all(pd[0][k] == cd[0][k] for k in set(pd[0]) & set(cd[0])):
        return "qp:threat set change"
    return "qp:threat set change + flip"


def guard_label(r: dict[str, Any]) -> str | None:
    """The guard that set step ``r``'s command (idle, fault, sweep, braking), or None."""
    if r.get("idle"):
        return "idle"
    if r.get("fault"):
        return "fault_guard"
    if r.get("sweep", 0):
        return "sweep_guard"
    if r.get("brake"):
        return "brake_guard"
    return None


def label(r: dict[str, Any], prev: dict[str, Any] | None) -> str:
    """The stage that set step ``r``'s command (module docstring); ``prev``: the step
    before (None at the first)."""
    guard = guard_label(r)
    if guard is not None:
        return guard
    if r.get("evade_on") and not np.allclose(r["safe_u0"], r["qp_u0"], atol=1e-9):
        return "evade"
    if r.get("status") == ctl.STATUS_FAILED:
        return "failed"
    if prev is not None:
        lab = _decision_label(r, prev)
        if lab is not None:
            return lab
        if (r["ref"].ndim == 2 and r["ref"].shape == prev["ref"].shape
                and math.dist(r["ref"][-1], prev["ref"][-1]) > REF_JUMP_M):
            return "qp:reference jump"
    if abs(r["w"]) > r["w_max"] + 1e-9:
        return "qp:saturated turn"
    return "qp:decision held" if r.get("dec") is not None else "qp:no threat"


def mpc_scene(suite: str, seed: int, over: dict[str, Any]) -> Any:
    """The bench scene of ``suite`` / ``seed`` for the MPC, its ``mpc`` fields ``over``."""
    scene = job_scene(Job(suite, seed, "mpc"))
    if not over:
        return scene
    w = scene.world
    return dataclasses.replace(scene, world=dataclasses.replace(
        w, mpc=dataclasses.replace(w.mpc, **over)))


def episode_split(suite: str, seed: int, over: dict[str, float]) -> dict[str, Any]:
    """One episode's per-step labels and jerk² (module docstring)."""
    scene = mpc_scene(suite, seed, over)
    _REC.clear()
    ep = run_episode(scene, "mpc")
    tr = ep.trace
    tau = float(scene.world.mpc.tau)
    k = min(len(tr.t), len(_REC))  # full steps (a contact ends the trace mid-step)
    th = tr.pose[:k, 2]
    vel = tr.speed[:k, None] * np.stack([np.cos(th), np.sin(th)], axis=1)
    v0 = float(scene.world.robot.speed) * np.array([math.cos(th[0]), math.sin(th[0])])
    acc = np.diff(np.vstack([v0, vel]), axis=0) / tau
    jerk = np.diff(acc, axis=0) / tau  # jerk[j] is charged to step j + 1
    labels = [label(_REC[i], _REC[i - 1] if i else None) for i in range(k)]
    j2 = np.sum(jerk**2, axis=1)
    lon = (jerk[:, 0] * np.cos(th[1:]) + jerk[:, 1] * np.sin(th[1:])) ** 2
    slow = np.abs(tr.speed[1:k]) < SLOW_MPS
    return {"seed": seed, "outcome": ep.outcome.value, "labels": labels[1:], "j2": j2,
            "lon": lon, "slow": slow, "prev": labels[:-1],
            "rms": float(np.sqrt(j2.mean())) if len(j2) else 0.0}


def split(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Shares per label over ``episodes`` (module docstring)."""
    tot = sum(float(e["j2"].sum()) for e in episodes) or 1.0
    n = sum(len(e["j2"]) for e in episodes) or 1
    acc: dict[str, list[float]] = collections.defaultdict(lambda: [0.0, 0, 0.0, 0.0])
    after: dict[str, float] = collections.Counter()
    for e in episodes:
        for lab, prev, j2, lon, slow in zip(e["labels"], e["prev"], e["j2"], e["lon"],
                                            e["slow"], strict=True):
            a = acc[lab]
            a[0] += j2
            a[1] += 1
            a[2] += lon
            a[3] += j2 * slow
            if lab.startswith("qp") and prev in GUARDS:
                after[prev] += j2
    rows = {lab: {"jerk2": a[0] / tot, "steps": a[1] / n,
                  "longitudinal": a[2] / a[0] if a[0] else 0.0,
                  "slow": a[3] / a[0] if a[0] else 0.0} for lab, a in acc.items()}
    return {"split": dict(sorted(rows.items(), key=lambda kv: -kv[1]["jerk2"])),
            "after": {k: v / tot for k, v in sorted(after.items(), key=lambda kv: -kv[1])},
            "steps": n, "rms_mean": float(np.mean([e["rms"] for e in episodes]))}


def overrides(pairs: list[str], ap: argparse.ArgumentParser) -> dict[str, Any]:
    """The ``--set KEY=VALUE`` pairs as checked ``mpc`` field overrides
    (``bench.variants.parse_overrides``, as ``hawheel bench --mpc``)."""
    try:
        return parse_overrides(pairs)
    except ValueError as exc:
        ap.error(f"--set: {exc}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suite", default="square")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=20000)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an mpc parameter for every episode (repeatable)")
    a = ap.parse_args(argv)
    over = overrides(a.set, ap)
    _install()
    t0 = time.time()
    eps = []
    for i, seed in enumerate(range(a.first_seed, a.first_seed + a.seeds)):
        eps.append(episode_split(a.suite, seed, over))
        print(f"[{i + 1}/{a.seeds}] {a.suite} {seed} {eps[-1]['outcome']} "
              f"RMS jerk {eps[-1]['rms']:.3f}", file=sys.stderr, flush=True)
    s = split(eps)
    print(f"{a.suite} {a.first_seed}-{a.first_seed + a.seeds - 1}: {s['steps']} steps, "
          f"mean RMS jerk of C {s['rms_mean']:.3f} m/s^3 (full steps)")
    print("| stage | share of J² | of steps | longitudinal | below SLOW_MPS |")
    print("|---|---|---|---|---|")
    for lab, r in s["split"].items():
        print(f"| {lab} | {100 * r['jerk2']:.1f} % | {100 * r['steps']:.1f} % | "
              f"{100 * r['longitudinal']:.0f} % | {100 * r['slow']:.0f} % |")
    for lab, v in s["after"].items():
        print(f"QP steps right after {lab}: {100 * v:.1f} % of J²")
    print(json.dumps({"suite": a.suite, "first_seed": a.first_seed, "seeds": a.seeds,
                      "set": over, **s, "wall_s": round(time.time() - t0)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
