"""The search-guided chair: the receding search decides, the MPC drives (issue 15).

Every step the receding search (``oracle.receding``, ``search_mpc_strict``'s spec: the
oracle's lattice over the people's constant-velocity future, bodies growing with the
time ahead) looks for a motion clear over its horizon. When it finds one, that motion
becomes the MPC's guide for the step (``mpc.guide``'s hook ``PassingState.external``):
P's reference over the horizon (positions and velocity feed-forward) and the passing
side of every person it passes (``mpc.decide`` keeps them while feasible), and u(0) is
anchored to P's mean velocity along its first steps (the QP's ``chair_jerk_weight``
term through ``PassingState.u_anchor``: the search's command, its steps averaged; when
the MPC drives alone, to its own last plan). The QP keeps its hard
constraints, personal-gap cost and smoothing terms, and the evasion and the guards act
on its command as always. Without a clear motion the MPC drives alone, as in
``search_mpc_strict``. So the search's decision (which lane, which side, how early) is
kept, and the executed command is the MPC's smooth one, not the lattice's steps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from hawheel_core import sim
from hawheel_core.agents.chairs import ChairCommand, MpcChair, Seen
from hawheel_core.mpc import guide as mguide
from hawheel_core.oracle.receding import (
    CLEAR,
    SEARCH_PLANNERS,
    RecedingSearchChair,
    RecedingSpec,
)
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.paramspec import ParamSet, param
from hawheel_core.world import World


@dataclass(frozen=True)
class GuidedParams(ParamSet):
    """How the search's motion guides the MPC."""

    reference: bool = True
    """The search's motion is P's reference over the horizon (False: it fixes the
    passing sides only, P keeps the controller's own reference)."""
    anchor_weight: float = param(3.0, unit="1/(m/s^3)^2", ge=0, le=1e3)
    """The guided MPC's ``chair_jerk_weight``: u(0) is held near the search's motion
    (:attr:`anchor_steps`), and (:attr:`plan_anchor`) near the MPC's own last plan when
    it drives alone; 0: no anchor."""
    plan_anchor: bool = True
    """When the MPC drives alone, u(0) is anchored to its last plan's (shifted a step;
    False: to C's own motion, ``mpc.shaper.anchor``, which at ``anchor_weight`` 3
    holds the chair back)."""
    anchor_steps: int = param(3, unit="steps", ge=1, le=20)
    """The anchor is P's mean velocity along the search's motion over its first
    ``anchor_steps`` steps (1: its first command; more: the lattice's steps averaged)."""


#: The bench planner ``search_guided``'s search spec (``search_mpc_strict``'s) and params.
SEARCH_GUIDED = SEARCH_PLANNERS["search_mpc_strict"]
GUIDED = GuidedParams()
#: The bench's search-guided planners: (search spec, guide params).
GUIDED_PLANNERS: dict[str, tuple[RecedingSpec, GuidedParams]] = {
    "search_guided": (SEARCH_GUIDED, GUIDED)}


class SearchGuidedChair(RecedingSearchChair):
    """The search-guided chair (module docstring); ``mpc``: an ``MpcChair``."""

    name = "search"

    def __init__(self, mpc: MpcChair, mp: MpcParams, vp: VehicleParams, goal: np.ndarray,
                 goal_radius: float, substeps: int, spec: RecedingSpec = SEARCH_GUIDED,
                 gp: GuidedParams = GUIDED) -> None:
        super().__init__(mp, vp, goal, goal_radius, substeps, spec)
        self.mpc, self.gp = mpc, gp
        self.replay_chair = mguide.lattice(mp, vp)[0]
        self.mpc_steps = 0
        """Steps the MPC drove without a guide."""
        self.u_anchor: np.ndarray | None = None
        """This step's anchor for u(0) (``PassingState.u_anchor``; None: the shaper's)."""

    def guide(self, pose: np.ndarray, speed: float, seen: Seen) -> mguide.Guide | None:
        """This step's guide: the search's motion when it is clear of the grown
        prediction over the horizon (``strict``; else None)."""
        cmd = self.search(pose, speed, seen)
        out = self.outcomes[-1]
        clear = out in CLEAR if self.spec.strict else out % 10 in CLEAR
        self.plan = cmd[1:] if clear else np.zeros((0, 2))  # its rest (``spec.keep``)
        if not clear or not len(cmd):
            return None
        g = mguide._guide(self.mp, pose, cmd, self.replay_chair, True, 0, 0,
                          self.gp.reference)
        if self.gp.anchor_weight <= 0.0:
            return g
        k = min(self.gp.anchor_steps, len(cmd))
        u_c = (g.p_ref[k] - g.p_ref[0]) / (k * self.mp.tau)
        self.u_anchor = u_c
        return g

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        """The MPC's command with the search's guide (``solve_ms``: the whole step's wall
        time, search and MPC)."""
        t0 = time.perf_counter()
        ws = self.mpc.ws
        self.u_anchor = ws.u_prev[1].copy() if self.gp.plan_anchor else None
        g = self.guide(pose, speed, seen)
        self.search_ms.append((time.perf_counter() - t0) * 1e3)
        self.mpc_steps += g is None
        ws.passing.external, ws.passing.u_anchor = g, self.u_anchor
        out = self.mpc.step(pose, speed, seen)
        return replace(out, solve_ms=(time.perf_counter() - t0) * 1e3)

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        return self.mpc.applied(v, w, pose)


def search_guided_chair(world: World, spec: RecedingSpec = SEARCH_GUIDED,
                        gp: GuidedParams = GUIDED) -> SearchGuidedChair:
    """The search-guided chair of ``world`` (as ``receding.search_or_mpc_chair``)."""
    mp = replace(world.mpc, chair_jerk_weight=gp.anchor_weight)
    if not world.sim.wall_clock_limits:
        mp = replace(mp, time_limit=sim.NO_TIME_LIMIT_S)
    vp = world.robot.vehicle
    mpc = MpcChair(mp, vp, sim.waypoints_of(world, None))
    return SearchGuidedChair(mpc, world.mpc, vp, np.asarray(world.goals[0], float),
                             float(world.sim.goal_radius), int(world.sim.substeps), spec, gp)
