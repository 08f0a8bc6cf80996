"""The oracle as a chair policy of the closed loop (issue 22).

:class:`OracleChair` replays the oracle's command sequence, one (v, w) per control step,
in ``sim.simulate`` -- the loop that runs every other planner -- so its contacts, goal
and metrics are judged exactly as theirs. The commands are feasible for the loop's
saturation (|w| <= w_max, P's speed <= v_max), so it applies them unchanged; at the
goal step (after the last one) the loop ends the episode. :func:`run_oracle` solves a
scene and replays the solution; :func:`verdict_fields` are the verdict's fields of the
benchmark's episode record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hawheel_core import sim
from hawheel_core.agents.chairs import ChairCommand, Seen
from hawheel_core.bench.episode import Episode, episode_world, outcome_of
from hawheel_core.bench.scenes import Scene
from hawheel_core.oracle.search import Verdict, solve
from hawheel_core.params import MpcParams
from hawheel_core.vehicle import fl_matrix, point_p


class OracleChair:
    """Replays ``verdict.commands`` step by step (module docstring)."""

    name = "oracle"

    def __init__(self, verdict: Verdict, mp: MpcParams) -> None:
        self.commands = np.asarray(verdict.commands, dtype=float).reshape(-1, 2)
        self.poses = np.asarray(verdict.poses, dtype=float).reshape(-1, 3)
        self.mp = mp
        self.k = 0

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        k, eps = self.k, float(self.mp.eps)
        self.k += 1
        # past the last command the chair is at the goal and the loop stops this step:
        # it keeps its speed (a stop would log a jump the chair never makes)
        v, w = (self.commands[min(k, len(self.commands) - 1)] if len(self.commands)
                else (0.0, 0.0))
        ahead = self.poses[k + 1: k + 1 + self.mp.horizon] if len(self.poses) else pose[None]
        pred = np.vstack([point_p(pose, eps)] + [point_p(q, eps) for q in ahead])
        return ChairCommand(v=float(v), w=float(w),
                            u=fl_matrix(float(pose[2]), eps) @ np.array([v, w]), predicted=pred)

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        return fl_matrix(float(pose[2]), float(self.mp.eps)) @ np.array([v, w])


@dataclass(frozen=True)
class OracleEpisode:
    """A scene's verdict and, when solved, its replay through the loop."""

    verdict: Verdict
    episode: Episode | None


def run_oracle(scene: Scene) -> OracleEpisode:
    """Solve ``scene`` and, when solved, replay the trajectory in ``sim.simulate``."""
    verdict = solve(scene)
    if verdict.status != "solved":
        return OracleEpisode(verdict, None)
    world = episode_world(scene, "straight")  # the loop's settings; the chair is ours
    chair = OracleChair(verdict, world.mpc)
    trace = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
    outcome, end_t = outcome_of(trace, scene.time_limit)
    return OracleEpisode(verdict, Episode(scene=scene, planner="oracle", outcome=outcome,
                                          trace=trace, end_t=end_t))


def verdict_fields(v: Verdict) -> dict[str, Any]:
    """The verdict's fields of an episode record (JSON-safe)."""
    return {"oracle_status": v.status, "oracle_optimal": bool(v.optimal),
            "oracle_arrival_s": v.arrival_s,
            "oracle_lower_bound_s": round(v.lower_bound_s, 6)
            if math.isfinite(v.lower_bound_s) else None,
            "oracle_states": list(v.nodes), "oracle_searches": list(v.outcomes),
            "oracle_s": round(v.seconds, 3), "oracle_cpu_s": round(v.cpu_s, 3),
            **_certificate_fields(v)}


def _certificate_fields(v: Verdict) -> dict[str, Any]:
    c = v.certificate
    if c is None:
        return {}
    return {"oracle_certified": bool(c.infeasible),
            "oracle_certified_lower_bound_s": round(c.lower_bound_s, 6)
            if math.isfinite(c.lower_bound_s) else None,
            "oracle_certificate_cpu_s": round(c.seconds, 3)}


#: Record fields of an unsolved seed (no episode is run: nothing the chair does counts).
UNSOLVED = {"success": 0.0, "collision": 0.0, "collision_at_fault": 0.0,
            "collision_struck": 0.0, "timeout": 0.0}
