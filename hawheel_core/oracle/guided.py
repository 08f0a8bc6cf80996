"""The search-guided chair: the receding search decides, the MPC drives (issue 15).

Every step (``search_every``: every few, the last clear motion kept in between while
clear) the receding search (``oracle.receding``, ``search_mpc_strict``'s spec) looks for
a motion clear of the grown constant-velocity prediction over its horizon. When it finds
one, that motion is the MPC's guide for the step (``PassingState.external``): P's
reference (positions, velocity feed-forward), the passing side of each person it passes
(``mpc.decide`` keeps them while feasible), and u(0)'s anchor on P's mean velocity along
its first steps (``chair_jerk_weight`` through ``PassingState.u_anchor``). The QP keeps
its hard constraints and costs, the evasion and guards act as always. Without a clear
motion the MPC drives alone, anchored to its own last plan (``plain_alone``: a second
MPC without the anchor, the bench MPC's own). With ``fade_s`` there is one MPC whose
anchor's share of the cost is ramped up while the search's motion is clear and down
while not (no switch between controllers). So the search decides the lane, the side
and how early; the executed command is the MPC's smooth one, not the lattice's steps.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from hawheel_core import sim
from hawheel_core.agents.chairs import ChairCommand, MpcChair, Seen
from hawheel_core.mpc import guide as mguide
from hawheel_core.oracle.receding import (
    CLEAR,
    KEPT,
    SEARCH_PLANNERS,
    RecedingSearchChair,
    RecedingSpec,
    predicted_bodies,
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
    anchor_jerk: float = param(0.0, unit="m/s^3", ge=0, le=100.0)
    """The anchor's speed (its component along C's heading) changes C's acceleration
    by at most this jerk from the last step's (the lattice's bang-bang speed steps made
    jerk-limited; 0: unbounded)."""
    turn_jerk: float = param(0.0, unit="m/s^3", ge=0, le=100.0)
    """The anchor's turn rate (its component across C's heading over ``eps``) changes
    C's centripetal acceleration v w by at most ``turn_jerk tau`` from the last step's
    (0: unbounded)."""
    brake_free: bool = False
    """With :attr:`anchor_jerk`, a slower anchor speed is not bounded (the search's
    braking is taken at once; only speeding up is jerk-limited)."""
    plain_alone: bool = False
    """When no search motion is clear the command is a second MPC's, the bench MPC's own
    (no u(0) anchor; stepped on those steps only, told every applied command), not
    the anchored one's."""
    fade_s: float = param(0.0, unit="s", ge=0, le=10.0)
    """One MPC, its anchor faded in and out (0: off, :attr:`plain_alone` decides): the
    share of :attr:`anchor_weight` in the MPC's cost (``PassingState.anchor_scale``)
    rises by ``tau / fade_s`` a step while the search's motion is clear, falls by
    ``tau /`` :attr:`fade_out_s` while not, and blends the guide's reference with the
    MPC's own (``Guide.blend``); no second MPC."""
    fade_out_s: float = param(0.4, unit="s", gt=0, le=10.0)
    """The fade's time [s] from the full anchor to none (:attr:`fade_s`)."""
    search_every: int = param(1, unit="steps", ge=1, le=10)
    """A search every this many steps; in between the last clear motion, one step on,
    is the guide while it stays clear of the new grown prediction (``spec.keep``'s
    test; else a search)."""


#: The fade's share is a multiple of 1 / FADE_LEVELS (each level's QP factor is kept).
FADE_LEVELS = 20
#: The bench planner ``search_guided``'s search spec (``search_mpc_strict``'s) and params.
SEARCH_GUIDED = SEARCH_PLANNERS["search_mpc_strict"]
GUIDED = GuidedParams(plain_alone=True, search_every=2)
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
        self.plain = (MpcChair(replace(mp, time_limit=mpc.ws.params.time_limit), vp,
                               mpc.ws.waypoints.copy())
                      if gp.plain_alone and gp.fade_s <= 0.0 else None)
        """The MPC of the steps without a clear motion (:attr:`GuidedParams.plain_alone`)."""
        self.replay_chair = mguide.lattice(mp, vp)[0]
        self.mpc_steps = 0
        """Steps the MPC drove without a guide."""
        self.u_anchor: np.ndarray | None = None
        """This step's anchor for u(0) (``PassingState.u_anchor``; None: the shaper's)."""
        self.v_hist = [0.0, 0.0]
        """C's commanded speed [m/s] one and two steps ago (:attr:`GuidedParams.anchor_jerk`)."""
        self.w_last = 0.0
        """C's commanded turn rate [rad/s] a step ago (:attr:`GuidedParams.turn_jerk`)."""
        self.since = 0
        """Steps since the last search (:attr:`GuidedParams.search_every`)."""
        self.share = 0.0
        """The anchor's faded share [0, 1] (:attr:`GuidedParams.fade_s`)."""

    def guide(self, pose: np.ndarray, speed: float, seen: Seen) -> mguide.Guide | None:
        """This step's guide: the search's motion when it is clear of the grown
        prediction over the horizon (``strict``; else None)."""
        cmd = self._kept_motion(pose, speed, seen)
        if cmd is None:
            cmd = self.search(pose, speed, seen)
            self.since = 1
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
        self.u_anchor = self._jerk_limited(u_c, float(pose[2]))
        return g

    def _kept_motion(self, pose: np.ndarray, speed: float, seen: Seen) -> np.ndarray | None:
        """Between searches (:attr:`GuidedParams.search_every`): the last clear motion one
        step on while it stays clear (``RecedingSearchChair._kept``; outcome ``KEPT``),
        else None (search)."""
        if self.since >= self.gp.search_every or not len(self.plan):
            return None
        bodies = predicted_bodies(seen, self.steps, float(self.mp.tau))
        kept = self._kept(pose, speed, bodies)
        if kept is None:
            return None
        self.since += 1
        self.outcomes.append(KEPT)
        return kept

    def _jerk_limited(self, u_c: np.ndarray, th: float) -> np.ndarray:
        """``u_c`` (2,) [m/s] with its speed along heading ``th`` moved so that C's
        acceleration changes by at most ``anchor_jerk tau`` (``brake_free``: only
        upwards) from the last step's (:attr:`GuidedParams.anchor_jerk`)."""
        jmax, jturn = self.gp.anchor_jerk, self.gp.turn_jerk
        if jmax <= 0.0 and jturn <= 0.0:
            return u_c
        tau, eps = float(self.mp.tau), float(self.mp.eps)
        c, s = math.cos(th), math.sin(th)
        along = c * u_c[0] + s * u_c[1]
        w = (-s * u_c[0] + c * u_c[1]) / eps
        v1, v2 = self.v_hist
        if jmax > 0.0:
            a_prev = (v1 - v2) / tau
            lo = -math.inf if self.gp.brake_free else a_prev - jmax * tau
            along = v1 + min(max((along - v1) / tau, lo), a_prev + jmax * tau) * tau
        if jturn > 0.0 and abs(along) > 1e-3:
            c1 = v1 * self.w_last
            w = min(max(along * w, c1 - jturn * tau), c1 + jturn * tau) / along
        return along * np.array([c, s]) + eps * w * np.array([-s, c])

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        """The MPC's command with the search's guide (``solve_ms``: the whole step's wall
        time, search and MPC)."""
        t0 = time.perf_counter()
        ws = self.mpc.ws
        self.v_hist = [float(ws.v_last), self.v_hist[0]]
        self.w_last = float(ws.w_last)
        self.u_anchor = ws.u_prev[1].copy() if self.gp.plan_anchor else None
        g = self.guide(pose, speed, seen)
        self.search_ms.append((time.perf_counter() - t0) * 1e3)
        self.mpc_steps += g is None
        if self.gp.fade_s > 0.0:
            g = self._faded(g)
        if g is None and self.plain is not None:
            out = self.plain.step(pose, speed, seen)
        else:
            ws.passing.external, ws.passing.u_anchor = g, self.u_anchor
            out = self.mpc.step(pose, speed, seen)
        return replace(out, solve_ms=(time.perf_counter() - t0) * 1e3)

    def _faded(self, g: mguide.Guide | None) -> mguide.Guide | None:
        """The anchor's share one step on (:attr:`GuidedParams.fade_s`), set as the MPC's
        ``anchor_scale``; ``g`` with its reference blended by it."""
        tau = float(self.mp.tau)
        if g is None:
            self.share = max(0.0, self.share - tau / self.gp.fade_out_s)
        else:
            self.share = min(1.0, self.share + tau / self.gp.fade_s)
        self.share = round(self.share * FADE_LEVELS) / FADE_LEVELS
        self.mpc.ws.passing.anchor_scale = self.share
        return None if g is None else replace(g, blend=self.share)

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        self.remember(v, w)  # a smooth spec's search continues from it
        if self.plain is not None:
            self.plain.applied(v, w, pose)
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
