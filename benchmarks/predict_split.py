"""Prediction or decision? The MPC on ETH/UCY with the replay's true future as its prediction.

Runs the benchmark's MPC episodes of ``ethucy`` (or any blind suite: the people's future
is fixed by the seed, ``oracle.future``) with a chosen people predictor handed to the
controller as ``Obstacles.ped_future`` (the QP's boxes, the passing decision, the
evasion and the reach filter take it; the short guards keep constant velocity):

- ``cv``: none, the MPC as the benchmark runs it (constant velocity);
- ``truth``: the recorded future over the whole horizon (a clairvoyant prediction);
- ``truthT`` (e.g. ``truth1``, ``truth2.4``): the recorded future for the first T s,
  then constant velocity at the recorded velocity of that moment;
- ``orca`` (``--chair search`` only): the seen people as an ORCA crowd among
  themselves, each keeping their current velocity as their preference.

If the clairvoyant MPC succeeds much more often, the work is the prediction; if not,
it is the MPC's decision. ``--chair search`` asks the same of the receding search
(``search_mpc_strict``: a space-time A* over the predicted bodies every step, the MPC's
command where no searched motion is clear; ``--growth`` its bodies' growth [m/s]): the
predictor's future of the people it sees is what it searches over (``cv``, ``orca``
or ``truth*``; the MPC under it keeps constant velocity). Per predictor: success /
collision / at fault / time-out overall and per scene, and the classes of the contacts
(:func:`contact_fields`). The future is read from the recording only here (never in the
default path). The last line is one JSON object.

    PYTHONPATH=. python benchmarks/predict_split.py --seeds 96 --first-seed 20000 \\
        --predictors cv,truth [--chair mpc|search] [--growth 0.2] [--workers 1] [--out DIR]
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import multiprocessing
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import sim
from hawheel_core.agents.chairs import ChairCommand, MpcChair, Seen
from hawheel_core.agents.orca import OrcaCrowd
from hawheel_core.bench.episode import episode_world, outcome_of
from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
from hawheel_core.bench.scenes import make_scene
from hawheel_core.bench.variants import parse_overrides
from hawheel_core.fileio import atomic_write
from hawheel_core.oracle import kernel
from hawheel_core.oracle.future import Future, people_future
from hawheel_core.oracle.receding import SEARCH_PLANNERS, SearchOrMpcChair, search_or_mpc_chair
from hawheel_core.params import BODY_RADIUS_M

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpc_contacts import contact_part  # noqa: E402

#: The contact fields look back this far [s]; C slower than this on average is ``slow``.
LAST_S = 2.0
SLOW_MPS = 0.2


def truth_paths(fut: Future, k: int, n: int, ok: np.ndarray, truth_steps: int) -> np.ndarray:
    """The seen people's (``ok`` (J,)) recorded centres (m, n+1, 2) at steps k..k+n, the
    recorded future for ``truth_steps`` steps, then constant velocity at the recorded
    velocity of that step (NaN where a track has ended: the controller keeps its own)."""
    K = fut.pos.shape[0]
    idx = np.minimum(np.arange(k, k + n + 1), K - 1)
    path = fut.pos[idx][:, ok].transpose(1, 0, 2).copy()  # (m, n+1, 2)
    if truth_steps < n:
        j = max(truth_steps, 1)
        v = (path[:, j] - path[:, j - 1]) / fut.tau
        steps = np.arange(n + 1 - j)[None, :, None]
        path[:, j:] = path[:, j:j + 1] + steps * fut.tau * v[:, None, :]
    return path


class FutureMpcChair(MpcChair):
    """The MPC with a predictor's future (module docstring)."""

    name = "mpc"

    def __init__(self, world: Any, fut: Future, predictor: str) -> None:
        mp = world.mpc
        if not world.sim.wall_clock_limits:
            mp = dataclasses.replace(mp, time_limit=sim.NO_TIME_LIMIT_S)
        super().__init__(mp, world.robot.vehicle, sim.waypoints_of(world, None))
        self.fut, self.k = fut, 0
        self.truth_steps = (mp.horizon if predictor == "truth" else
                            int(round(float(predictor[5:]) / mp.tau)))
        self.mismatch = 0

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        k, self.k = self.k, self.k + 1
        now = self.fut.pos[min(k, len(self.fut.pos) - 1)]
        ok = np.isfinite(now).all(axis=1)
        extra = {}
        if ok.sum() == len(seen.ped_pos) and np.allclose(now[ok], seen.ped_pos, atol=1e-6):
            extra["ped_future"] = truth_paths(self.fut, k, self.mp.horizon, ok,
                                              self.truth_steps)
        else:
            self.mismatch += 1
        out = self.backend.controller_step(self.ws, pose.copy(), speed,
                                           self.obstacles(seen, **extra))
        return ChairCommand(v=float(out.v), w=float(out.w), u=np.asarray(out.u, float),
                            predicted=np.asarray(out.predicted, float), status=sim.StepStatus(
                                int(out.status)), waypoint_index=int(out.waypoint_index),
                            done=bool(out.done), solve_ms=float(out.solve_ms),
                            guard=int(out.guard))


#: Where a searched body stands once its track has ended [m] (out of every search's reach).
FAR_M = 1e6


def path_bodies(ped: np.ndarray, tau: float, walls: kernel.Bodies) -> kernel.Bodies:
    """The search's bodies (``kernel.Bodies``) on the centres ``ped`` (n+1, m, 2) [m]
    (NaN: not known then, put far away with speed 0), each step's speed from the
    positions, with the walls of ``walls``."""
    known = np.isfinite(ped).all(axis=2)
    ped = np.where(known[..., None], ped, FAR_M)
    speed = np.hypot(*(np.diff(ped, axis=0) / tau).transpose(2, 0, 1))
    speed = np.where(known[1:] & known[:-1], speed, 0.0)
    return kernel.Bodies(np.ascontiguousarray(ped), walls.wall_xy, walls.wall_ptr,
                         np.ascontiguousarray(speed))


def truth_bodies(fut: Future, k: int, steps: int, ok: np.ndarray, truth_steps: int,
                 walls: kernel.Bodies) -> kernel.Bodies:
    """The search's bodies of the seen people ``ok`` (J,) at steps k..k+``steps`` from
    :func:`truth_paths` (an ended track far away, its speed 0; :func:`path_bodies`)."""
    ped = truth_paths(fut, k, steps, ok, truth_steps).transpose(1, 0, 2)  # (n+1, m, 2)
    return path_bodies(ped, fut.tau, walls)


def seen_people(seen: Seen) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The seen people with a finite position and velocity, as ``cv_bodies`` takes them:
    positions (m, 2) [m], velocities (m, 2) [m/s] and the mask (M,) of their rows."""
    pos = np.asarray(seen.ped_pos, float).reshape(-1, 2)
    vel = np.asarray(seen.ped_vel, float).reshape(-1, 2)
    ok = np.isfinite(pos).all(axis=1) & np.isfinite(vel).all(axis=1)
    return pos[ok], vel[ok], ok


class FutureSearchChair(SearchOrMpcChair):
    """``search_mpc_strict``'s chair searching over the recorded future of the people it
    sees (``truth*`` predictors, :meth:`tell`; module docstring)."""

    fut: Future
    truth_steps: int
    mismatch: int = 0

    def tell(self, fut: Future, predictor: str) -> FutureSearchChair:
        """Search over ``fut`` as ``predictor`` (``truth`` / ``truthT``) has it."""
        self.fut, self.mismatch = fut, 0
        self.truth_steps = (self.steps if predictor == "truth" else
                            int(round(float(predictor[5:]) / self.mp.tau)))
        return self

    def bodies(self, seen: Seen) -> kernel.Bodies:
        cv = super().bodies(seen)
        now = self.fut.pos[min(self.k, len(self.fut.pos) - 1)]
        ok = np.isfinite(now).all(axis=1)
        if ok.sum() != len(seen.ped_pos) or not np.allclose(now[ok], seen.ped_pos, atol=1e-6):
            self.mismatch += 1
            return cv
        return truth_bodies(self.fut, self.k, self.steps, ok, self.truth_steps, cv)


def orca_paths(seen: Seen, steps: int, tau: float) -> np.ndarray:
    """The seen people's centres (steps+1, m, 2) [m] as an ORCA crowd among themselves
    (RVO2 via ``agents.orca``, the chair left out): each keeps their current velocity
    as their preference (a goal 100 m along it, a standing person where they are) and
    yields to the others and the walls."""
    pos, vel, _ = seen_people(seen)
    out = np.empty((steps + 1, len(pos), 2))
    out[0] = pos
    if not len(pos):
        return out
    speed = np.hypot(vel[:, 0], vel[:, 1])
    crowd = OrcaCrowd(pos, vel, pos + 100.0 * vel, tau, walls=tuple(seen.walls),
                      see_robot=False, v_pref=np.maximum(speed, 1e-3),
                      agent_radius=BODY_RADIUS_M)
    far = np.array([1e6, 1e6])
    for k in range(1, steps + 1):
        out[k] = crowd.step(far, np.zeros(2))[0]
    return out


class OrcaSearchChair(SearchOrMpcChair):
    """``search_mpc_strict``'s chair searching over :func:`orca_paths` (predictor
    ``orca``: the people's interactions among themselves, from what is seen now)."""

    def bodies(self, seen: Seen) -> kernel.Bodies:
        cv = super().bodies(seen)
        if not len(cv.ped[0]):
            return cv
        return path_bodies(orca_paths(seen, self.steps, float(self.mp.tau)),
                           float(self.mp.tau), cv)


#: The turn rate of ``ctrv`` is measured over this many control steps [-] (the replays'
#: annotations are 0.4 s apart: their velocity turns once per two 0.2 s steps) and
#: clipped to ``CTRV_MAX_W`` [rad/s].
CTRV_STEPS = 2
CTRV_MAX_W = 1.5


def ctrv_paths(pos: np.ndarray, vel: np.ndarray, omega: np.ndarray, steps: int,
               tau: float) -> np.ndarray:
    """Centres (steps+1, m, 2) [m] of people at ``pos`` (m, 2) [m] moving at ``vel``
    (m, 2) [m/s] whose velocity turns at ``omega`` (m,) [rad/s] at constant speed
    (constant turn rate and velocity), integrated exactly over each step."""
    t = tau * np.arange(steps + 1)[:, None]  # (n+1, 1)
    w = np.asarray(omega, float)[None, :]
    th0 = np.arctan2(vel[:, 1], vel[:, 0])[None, :]
    sp = np.hypot(vel[:, 0], vel[:, 1])[None, :]
    small = np.abs(w) < 1e-6
    ws = np.where(small, 1.0, w)
    dx = np.where(small, sp * t * np.cos(th0), sp / ws * (np.sin(th0 + ws * t) - np.sin(th0)))
    dy = np.where(small, sp * t * np.sin(th0), -sp / ws * (np.cos(th0 + ws * t) - np.cos(th0)))
    return np.stack([pos[None, :, 0] + dx, pos[None, :, 1] + dy], axis=-1)


class CtrvSearchChair(SearchOrMpcChair):
    """``search_mpc_strict``'s chair searching over :func:`ctrv_paths`: each seen
    person's turn rate from their velocity ``CTRV_STEPS`` steps ago (by ``Seen.ped_ids``;
    0 for someone new or standing)."""

    def bodies(self, seen: Seen) -> kernel.Bodies:
        cv = super().bodies(seen)
        tau = float(self.mp.tau)
        pos, vel, ok = seen_people(seen)
        ids = np.asarray(seen.ped_ids, int)[ok]
        hist = getattr(self, "history", [])
        self.history = (hist + [dict(zip(ids.tolist(), vel, strict=True))])[-(CTRV_STEPS + 1):]
        omega = np.zeros(len(ids))
        if len(self.history) > CTRV_STEPS:
            old = self.history[0]
            for j, i in enumerate(ids.tolist()):
                v0 = old.get(i)
                if v0 is None or min(np.hypot(*v0), np.hypot(*vel[j])) < 0.3:
                    continue
                d = math.atan2(v0[0] * vel[j, 1] - v0[1] * vel[j, 0], float(v0 @ vel[j]))
                omega[j] = np.clip(d / (CTRV_STEPS * tau), -CTRV_MAX_W, CTRV_MAX_W)
        ped = ctrv_paths(pos, vel, omega, self.steps, tau)
        speed = np.tile(np.hypot(vel[:, 0], vel[:, 1]), (self.steps, 1))
        return kernel.Bodies(np.ascontiguousarray(ped), cv.wall_xy, cv.wall_ptr,
                             np.ascontiguousarray(speed))


def search_chair(world: Any, fut: Future | None, predictor: str, growth: float) -> Any:
    """``search_mpc_strict``'s chair of ``world`` with bodies growing by ``growth``
    [m/s], searching over ``predictor``'s future (``cv``: the bench planner's own)."""
    spec = dataclasses.replace(SEARCH_PLANNERS["search_mpc_strict"], growth=growth)
    if predictor == "cv":
        return search_or_mpc_chair(world, spec)
    if predictor == "orca":
        return search_or_mpc_chair(world, spec, OrcaSearchChair)
    if predictor == "ctrv":
        return search_or_mpc_chair(world, spec, CtrvSearchChair)
    if not predictor.startswith("truth") or fut is None:
        raise ValueError(f"--chair search takes the predictors cv, orca, ctrv and truth*, not "
                         f"{predictor!r}")
    return search_or_mpc_chair(world, spec, FutureSearchChair).tell(fut, predictor)


def known_predictor(name: str, chair: str) -> bool:
    """Is ``name`` a predictor of ``chair`` (module docstring)?"""
    if name == "cv" or name == "truth" or (name in ("orca", "ctrv") and chair == "search"):
        return True
    try:
        return name.startswith("truth") and float(name[5:]) > 0.0
    except ValueError:
        return False


def parse_sets(items: list[str]) -> dict[str, Any]:
    """``mpc.KEY=VALUE`` overrides (``--set``), checked and typed by the field
    (``bench.variants.parse_overrides``, as ``hawheel bench --mpc``)."""
    return parse_overrides(items)


def run_one(arg: tuple[str, int, str, dict[str, Any], str, float]) -> dict[str, Any]:
    """One episode: (suite, seed, predictor, MPC overrides, chair, search growth) -> its
    record."""
    suite, seed, predictor, sets, which, growth = arg
    scene = make_scene(suite, seed)
    mpc = dataclasses.replace(scene.world.mpc, time_limit=DETERMINISTIC_QP_TIME_S, **sets)
    scene = dataclasses.replace(scene, world=dataclasses.replace(scene.world, mpc=mpc))
    world = episode_world(scene, "mpc")
    chair = None
    fut = people_future(scene) if predictor.startswith("truth") else None
    if which == "search":
        chair = search_chair(world, fut, predictor, growth)
    elif fut is not None:
        chair = FutureMpcChair(world, fut, predictor)
    t0 = time.process_time()
    tr = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
    outcome, end_t = outcome_of(tr, scene.time_limit)
    fault = str(tr.contacts[0].fault) if tr.contacts else ""
    ms = np.asarray(tr.solve_ms, float)
    ms = ms[np.isfinite(ms)]
    v = np.abs(np.asarray(tr.speed, float))
    names = list(sim.STATUS_NAMES)
    left = float(np.hypot(*(tr.pose[-1, :2] - np.asarray(scene.goal, float)[:2])))
    rec = {"suite": suite, "seed": seed, "label": scene.label, "predictor": predictor,
            "chair": which,
            "outcome": outcome.value, "fault": fault, "end_t": round(end_t, 2),
            "cpu_s": round(time.process_time() - t0, 2),
            "mismatch": getattr(chair, "mismatch", 0), "mean_speed": round(float(v.mean()), 3),
            "slow_share": round(float(np.mean(v < 0.1)), 3), "goal_left_m": round(left, 2),
            "violation_share": round(float(np.mean(np.asarray(tr.status) == names.index(
                "violation"))), 3),
            "step_p99_ms": round(float(np.percentile(ms, 99)), 2) if len(ms) else math.nan}
    if tr.contacts:
        rec.update(contact_fields(tr, world.robot.vehicle))
    return rec


def contact_fields(tr: Any, vp: Any) -> dict[str, Any]:
    """The first contact's class: ``appeared`` (the loop's label ``unseen``: the person
    entered the world less than the chair's stopping time before), ``slow`` (C's mean
    speed under ``SLOW_MPS`` over the last ``LAST_S``) or ``moving``; where it touched
    (``mpc_contacts.contact_part``), C's mean speed and the share of violation steps over
    the last ``LAST_S``."""
    c = tr.contacts[0]
    k = max(0, int(np.searchsorted(tr.t, c.t, side="right")) - 1)
    last = slice(max(0, k - int(round(LAST_S / (tr.t[1] - tr.t[0])))), k + 1)
    v = float(np.mean(np.abs(tr.speed[last])))
    out: dict[str, Any] = {"contact_v_mps": round(v, 2), "contact_violation_share": round(
        float(np.mean(tr.status[last] == sim.STATUS_NAMES.index("violation"))), 2)}
    if str(c.kind) != "pedestrian":
        return {**out, "contact_class": "wall", "contact_part": "wall"}
    cls = "appeared" if c.fault == "unseen" else "slow" if v < SLOW_MPS else "moving"
    return {**out, "contact_class": cls,
            "contact_part": contact_part(tr.pose[k], tr.ped_pos[k, c.index], vp)}


def summary(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """success / collision / at fault / time-out shares and per scene successes."""
    n = len(recs)
    c = collections.Counter(r["outcome"] for r in recs)
    scenes: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0])
    for r in recs:
        s = scenes[r["label"].split()[0]]
        s[0] += r["outcome"] == "success"
        s[1] += 1
    return {"n": n, "success": round(c["success"] / n, 3),
            "collision": round(c["collision"] / n, 3),
            "at_fault": round(sum(r["fault"] == "at_fault" for r in recs) / n, 3),
            "timeout": round(c["timeout"] / n, 3),
            "scenes": {k: f"{v[0]}/{v[1]}" for k, v in sorted(scenes.items())},
            "contact_class": dict(collections.Counter(
                r["contact_class"] for r in recs if "contact_class" in r)),
            "contact_part": dict(collections.Counter(
                r["contact_part"] for r in recs if "contact_part" in r)),
            "success_seeds": sorted(r["seed"] for r in recs if r["outcome"] == "success")}


def write_episodes(out: Path | None, recs: list[dict[str, Any]]) -> None:
    """``recs`` as ``out/episodes.jsonl``, one JSON object a line, written atomically
    (``fileio.atomic_write``: no half-written file); ``out`` None: nothing."""
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write(out / "episodes.jsonl", "".join(json.dumps(r) + "\n" for r in recs))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="ethucy")
    ap.add_argument("--seeds", type=int, default=24)
    ap.add_argument("--first-seed", type=int, default=20000)
    ap.add_argument("--predictors", default="cv,truth")
    ap.add_argument("--chair", choices=("mpc", "search"), default="mpc",
                    help="the MPC, or search_mpc_strict's receding search over the prediction")
    ap.add_argument("--growth", type=float, default=SEARCH_PLANNERS["search_mpc_strict"].growth,
                    help="--chair search: its bodies' growth [m/s]")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="write episodes.jsonl here")
    ap.add_argument("--set", action="append", default=[], metavar="mpc.KEY=VALUE",
                    help="an MPC parameter for every predictor (repeatable)")
    a = ap.parse_args(argv)
    preds = [s.strip() for s in a.predictors.split(",") if s.strip()]
    bad = [pr for pr in preds if not known_predictor(pr, a.chair)]
    if bad:
        ap.error(f"--predictors: {', '.join(bad)} unknown for --chair {a.chair} (cv, truth, "
                 f"truthT{', orca, ctrv' if a.chair == 'search' else ''})")
    try:
        sets = parse_sets(a.set)
    except ValueError as exc:
        ap.error(f"--set: {exc}")
    jobs = [(a.suite, s, pr, sets, a.chair, a.growth) for pr in preds
            for s in range(a.first_seed, a.first_seed + a.seeds)]
    if a.workers > 1:
        with multiprocessing.get_context("spawn").Pool(a.workers) as pool:
            recs = list(pool.imap(run_one, jobs))
    else:
        recs = []
        for i, j in enumerate(jobs):
            recs.append(run_one(j))
            print(f"[{i + 1}/{len(jobs)}] {json.dumps(recs[-1])}", file=sys.stderr)
    write_episodes(a.out, recs)
    res = {"suite": a.suite, "first_seed": a.first_seed, "seeds": a.seeds, "set": sets,
           "chair": a.chair, "growth": a.growth if a.chair == "search" else None,
           "predictors": {pr: summary([r for r in recs if r["predictor"] == pr])
                          for pr in preds}}
    for pr, s in res["predictors"].items():
        print(f"{pr:>10}: success {s['success']:.3f} collision {s['collision']:.3f} "
              f"at fault {s['at_fault']:.3f} time-out {s['timeout']:.3f}  {s['scenes']}")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
