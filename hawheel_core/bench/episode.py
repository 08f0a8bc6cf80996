"""One benchmark episode: a scene's world run through the closed loop (``sim.simulate``).

``episode_world`` writes the episode's settings into the scene's world: the chair
policy (``sim.chair``), the goal (``goals``), the CrowdNav ending (``sim.goal_radius``,
``sim.stop_on_collision``, ``sim.duration`` = the time limit), the human model of
the reactive people (``orca`` / ``social_force``, seeing the chair or not, their goals
and desired speeds), no lidar, a noise-free detector of the true velocities, and the
MPC's ``BENCH_REFERENCE`` (the line to the goal with a stall escape; ``waypoints``: the
thesis's regulation to the goal).
That world is exactly what ``hawheel bench --save-scenes`` writes as a scenario
file, so ``hawheel run`` of the file gives the episode's trace.

Outcome (CrowdNav, Chen et al. 2019): ``collision`` at the first contact (the loop
stops there; each contact labelled at fault, unseen or struck), ``success`` when C comes
within ``goal_radius`` of the goal, else ``timeout`` at the time limit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from hawheel_core import sim
from hawheel_core.bench.scenes import Scene
from hawheel_core.trace import Trace
from hawheel_core.world import World

PLANNERS = sim.CHAIRS
_BEHAVIOUR = {"orca": "orca", "sf": "social_force"}
#: The MPC's reference in an episode (no global plan): ``line``, the straight line to the
#: goal at a ramped speed, regulating to the goal itself when people standing across the
#: way stall it (``reference.line_reference``); ``waypoints``, the thesis's regulation to
#: the goal throughout (a jerkier ride, docs/benchmark.md).
BENCH_REFERENCE = "line"


class Outcome(StrEnum):
    """How an episode ended."""

    SUCCESS = "success"
    COLLISION = "collision"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class Episode:
    """An episode's outcome and record."""

    scene: Scene
    planner: str
    outcome: Outcome
    trace: Trace
    end_t: float
    """Time [s] the episode ended (contact instant, goal or limit)."""
    status_names: tuple[str, ...] = sim.STATUS_NAMES


def episode_world(scene: Scene, planner: str, perception: bool = False) -> World:
    """The scene's world with the episode's settings (module docstring); ``perception``:
    the chair drives on the lidar-perceived people and walls (``sim.perception``)."""
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; expected one of {', '.join(PLANNERS)}")
    w = scene.world
    peds = []
    for i, p in enumerate(w.pedestrians):
        if p.behaviour != "replay" and scene.humans in _BEHAVIOUR:
            goal = scene.human_goals[i] if i < len(scene.human_goals) else p.goal
            v = scene.human_v_pref[i] if i < len(scene.human_v_pref) else p.v_pref
            p = replace(p, behaviour=_BEHAVIOUR[scene.humans], sees_chair=scene.see_robot,
                        goal=None if goal is None else np.asarray(goal, float),
                        v_pref=None if v is None else float(v))
        peds.append(p)
    simp = replace(w.sim, duration=float(scene.time_limit), lidar=False, perception=perception,
                   detector_noise=0.0, detector_velocity="true", stop_on_collision=True,
                   goal_radius=float(scene.goal_radius), chair=planner)
    mpc = replace(w.mpc, reference=BENCH_REFERENCE)
    return replace(w, pedestrians=tuple(peds), goals=(np.asarray(scene.goal, float),),
                   global_planner=None, sim=simp, mpc=mpc)


def outcome_of(trace: Trace, time_limit: float) -> tuple[Outcome, float]:
    """(outcome, end time [s]) of an episode's trace."""
    if trace.contacts:
        return Outcome.COLLISION, float(trace.contacts[0].t)
    if trace.reached:
        return Outcome.SUCCESS, float(trace.t[-1])
    return Outcome.TIMEOUT, float(time_limit)


def run_episode(scene: Scene, planner: str, perception: bool = False) -> Episode:
    """Run ``planner`` (one of ``PLANNERS``) on ``scene`` through ``sim.simulate``."""
    world = episode_world(scene, planner, perception)
    trace = sim.simulate(world, np.random.default_rng(world.seed))
    outcome, end_t = outcome_of(trace, scene.time_limit)
    return Episode(scene=scene, planner=planner, outcome=outcome, trace=trace, end_t=end_t)


__all__ = ["PLANNERS", "Episode", "Outcome", "episode_world", "outcome_of", "run_episode"]
