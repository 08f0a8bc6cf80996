"""A receding-horizon search chair: the oracle's space-time A* over the *predicted* future.

Every ``replan`` control steps the chair searches (``oracle/kernel.py``, the oracle's own
kernel and lattice) over the people's constant-velocity future from the current
observation (thesis 3.2.1), each body growing by ``growth`` [m/s] with the time ahead,
for ``horizon_s``; a state at the horizon ends the search with cost = its time plus the
heuristic's time to the goal (``Lattice.horizon_goal``), so A* returns the motion that
stays clear of the prediction and leaves the chair nearest (in time) to the goal. The
chair executes its first ``replan`` commands, one per step, as :class:`OracleChair`
does. When no motion stays clear over the whole horizon it searches the bare prediction (no
growth or margin) and takes the deeper result, else the deepest clear motion (the
longest it survives the prediction; ``brake``: only its turn, slowing down); with none
at all, it brakes straight on.
Never the recorded future: only ``Seen`` enters.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from hawheel_core import sim
from hawheel_core.agents.chairs import ChairCommand, MpcChair, Seen
from hawheel_core.oracle import kernel
from hawheel_core.oracle.search import CONSERVATIVE, SearchSpec, chair_tuple, lattice_tuple
from hawheel_core.params import INTIMATE_M, MpcParams, VehicleParams
from hawheel_core.vehicle import fl_matrix, point_p
from hawheel_core.world import World


@dataclass(frozen=True)
class RecedingSpec:
    """The receding search's horizon, rate, prediction and budget."""

    horizon_s: float = 6.0
    """Search horizon [s]."""
    replan: int = 1
    """Control steps between searches (the plan's first ``replan`` commands run)."""
    growth: float = 0.1
    """Growth [m/s] of each predicted body's radius with the time ahead."""
    margin: float = 0.05
    """Extra clearance [m] of the footprint from a body."""
    max_nodes: int = 20_000
    """States per search."""
    h_weight: float = 1.5
    """Weight of the heuristic (> 1: weighted A*, found sooner)."""
    relax: bool = True
    """With no clear motion, search the bare prediction too (:meth:`search`)."""
    cell: float = CONSERVATIVE.cell
    """Pruning cell [m] (the oracle's by default)."""
    n_theta: int = CONSERVATIVE.n_theta
    """Pruning heading bins."""
    v_quanta: int = CONSERVATIVE.v_quanta
    """Speed quantum = a_max tau / v_quanta (``SearchSpec.v_quanta``)."""
    n_omega: int = CONSERVATIVE.n_omega
    """Turn rates evenly over [-w_max, w_max] (``SearchSpec.n_omega``)."""
    brake: bool = False
    """With no motion clear over the horizon even then, follow the deepest one's first
    turn rate but slow down by ``a_max tau`` (and search again next step)."""
    strict: bool = False
    """:class:`SearchOrMpcChair`: a motion clear of the bare prediction only (the
    relaxed search's) is not clear: the MPC drives."""
    lane_w: float = 0.0
    """Cost [s per s] of standing in a person's predicted lane (``kernel.lane_cost``; 0:
    the cost is the time alone)."""
    lane_s: float = 2.0
    """Length [s] of a person's predicted lane ahead of them."""
    lane_r: float = 0.5
    """Width [m] of the lane cost's ramp beyond contact."""
    near_w: float = 0.0
    """Cost [s per s] of a predicted body touching the footprint, falling to 0 at
    ``near_r`` (``kernel.near_cost``; 0: none)."""
    near_r: float = INTIMATE_M
    """Clearance [m] from which a predicted body costs."""
    fine_s: float = math.inf
    """Steps of one control period up to this time ahead [s]; beyond it a successor holds
    its turn rate for ``hold`` steps (``kernel.Lattice.hold``: a longer horizon for the
    same states)."""
    hold: int = 1
    """Control steps a successor spans beyond ``fine_s``."""
    keep: bool = False
    """When the search finds no clear motion, keep the rest of the last clear one
    (extended by its last command, else by a quantum slower, straight) if it is still
    clear of the new grown prediction over the horizon (``KEPT``)."""
    smooth: bool = False
    """Turn rate and acceleration change by at most one lattice quantum a step, from the
    command last applied on (``kernel.Lattice.w_step`` / ``a_step``): a jerk-limited
    motion instead of the lattice's jumps."""
    partial_s: float = math.inf
    """A search that spends its budget (``kernel.BUDGET``) with its deepest motion clear
    of the grown prediction for at least this long [s] counts as clear (``PARTIAL``): the
    chair drives it (inf: never)."""


#: The bench planner ``search_mpc``'s search (``SearchOrMpcChair``): a 4 s horizon,
#: searched every step over bodies growing by 0.2 m/s, 500 states a search.
SEARCH_MPC = RecedingSpec(horizon_s=4.0, replan=1, growth=0.2, max_nodes=500)
#: The bench's search-or-MPC planners and their specs (``search_mpc_strict``: ``strict``,
#: without the bare re-search, which no longer decides a step then;
#: ``search_mpc_smooth``: the same on the ``smooth`` lattice).
SEARCH_PLANNERS = {"search_mpc": SEARCH_MPC,
                   "search_mpc_strict": replace(SEARCH_MPC, strict=True, relax=False),
                   "search_mpc_smooth": replace(SEARCH_MPC, strict=True, relax=False,
                                                smooth=True)}


#: Outcome of a search that spent its budget with a motion clear for ``partial_s``.
PARTIAL = 3
#: Outcome of a search whose motion is the last clear one's rest (``keep``).
KEPT = 4
#: The outcomes whose motion is clear of the grown prediction.
CLEAR = (kernel.FOUND, PARTIAL, KEPT)


def predicted_bodies(seen: Seen, steps: int, tau: float) -> kernel.Bodies:
    """The seen people's constant-velocity centres at steps 0..``steps`` and the walls."""
    walls = [np.asarray(w, float) for w in seen.walls]
    xy = np.concatenate(walls) if walls else np.zeros((0, 2))
    ptr = np.cumsum([0] + [len(w) for w in walls]).astype(np.int64)
    return cv_bodies(seen.ped_pos, seen.ped_vel, xy, ptr, steps, tau)


def cv_bodies(ped_pos: np.ndarray, ped_vel: np.ndarray, wall_xy: np.ndarray,
              wall_ptr: np.ndarray, steps: int, tau: float) -> kernel.Bodies:
    """People at ``ped_pos`` (m, 2) [m] moving on at ``ped_vel`` (m, 2) [m/s] (thesis
    3.2.1), at steps 0..``steps``, and the convex wall polygons ``wall_xy``/``wall_ptr``."""
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    ok = np.isfinite(pp).all(axis=1) & np.isfinite(pv).all(axis=1)
    pp, pv = pp[ok], pv[ok]
    t = tau * np.arange(steps + 1)
    ped = np.ascontiguousarray(pp[None, :, :] + t[:, None, None] * pv[None, :, :])
    speed = np.ascontiguousarray(np.tile(np.hypot(pv[:, 0], pv[:, 1]), (steps, 1)))
    return kernel.Bodies(ped, np.ascontiguousarray(wall_xy, dtype=float),
                         np.asarray(wall_ptr, np.int64), speed)


class RecedingSearchChair:
    """The receding-horizon search chair (module docstring)."""

    name = "search"

    def __init__(self, mp: MpcParams, vp: VehicleParams, goal: np.ndarray, goal_radius: float,
                 substeps: int, spec: RecedingSpec = RecedingSpec()) -> None:
        self.mp, self.spec = mp, spec
        self.steps = max(1, int(round(spec.horizon_s / mp.tau)))
        sspec: SearchSpec = replace(CONSERVATIVE, margin=spec.margin,
                                    max_nodes=spec.max_nodes, h_weight=spec.h_weight,
                                    cell=spec.cell, n_theta=spec.n_theta,
                                    v_quanta=spec.v_quanta, n_omega=spec.n_omega)
        self.chair = chair_tuple(vp, mp, substeps, sspec, np.asarray(goal, float),
                                 goal_radius, spec.growth)._replace(
            lane_w=float(spec.lane_w), lane_s=float(spec.lane_s), lane_r=float(spec.lane_r),
            near_w=float(spec.near_w), near_r=float(spec.near_r))
        self.lat = lattice_tuple(mp, vp, sspec, self.steps, horizon_goal=True)
        if spec.hold > 1 and math.isfinite(spec.fine_s):
            self.lat = self.lat._replace(hold_from=int(round(spec.fine_s / mp.tau)),
                                         hold=int(spec.hold))
        if spec.smooth:
            self.lat = self.lat._replace(w_step=1, a_step=1)
        self.bare = self.chair._replace(growth=0.0, margin=1e-6)
        self.applied_vw = (math.nan, math.nan, math.nan)
        """(v, w) last applied and the speed applied before [m/s, rad/s, m/s]."""
        self.plan = np.zeros((0, 2))
        self.k = 0
        self.search_ms: list[float] = []
        self.outcomes: list[int] = []

    def search(self, pose: np.ndarray, speed: float, seen: Seen) -> np.ndarray:
        """The commands (n, 2) of one search from ``pose`` at ``speed``: with bodies
        growing by ``growth``; when no motion stays clear of them over the horizon, again
        with the bare prediction (no growth, no margin), and the deeper of the two."""
        bodies = self.bodies(seen)
        i0 = int(min(max(round(speed / self.lat.dv), self.lat.v_lo), self.lat.v_hi))
        start = (float(pose[0]), float(pose[1]), float(pose[2]), i0)
        if self.spec.smooth:
            self.lat = self._continuing(self.lat)
        out, cmd = self._astar(start, bodies, self.chair)
        if out == kernel.BUDGET and len(cmd) * float(self.mp.tau) >= self.spec.partial_s - 1e-9:
            out = PARTIAL
        if out not in CLEAR and self.spec.keep and len(self.plan):
            kept = self._kept(pose, speed, bodies)
            if kept is not None:
                out, cmd = KEPT, kept
        loose = self.chair.growth or self.chair.margin
        if out not in CLEAR and self.spec.relax and loose:
            out2, cmd2 = self._astar(start, bodies, self.bare)
            if out2 == kernel.FOUND or len(cmd2) > len(cmd):
                out, cmd = out2 + 10, cmd2
        self.outcomes.append(int(out))
        if self.spec.brake and out % 10 not in CLEAR:
            v = max(0.0, speed - float(self.mp.a_max * self.mp.tau))
            return np.array([[min(v, cmd[0, 0]) if len(cmd) else v,
                              cmd[0, 1] if len(cmd) else 0.0]])
        return cmd

    def _continuing(self, lat: kernel.Lattice) -> kernel.Lattice:
        """``lat`` continuing from the command last applied (``smooth``): the turn-rate
        and speed-change indices nearest to it (-1 before the first)."""
        v, w, v_before = self.applied_vw
        if not math.isfinite(w):
            return lat._replace(w0=-1, a0=-1)
        w0 = int(np.argmin(np.abs(lat.omegas - w)))
        a0 = -1
        if math.isfinite(v_before):
            a0 = int(np.argmin(np.abs(lat.dvi * lat.dv - (v - v_before))))
        return lat._replace(w0=w0, a0=a0)

    def remember(self, v: float, w: float) -> None:
        """Keep the applied command (v [m/s], w [rad/s]) for :meth:`_continuing`."""
        self.applied_vw = (float(v), float(w), self.applied_vw[0])

    def bodies(self, seen: Seen) -> kernel.Bodies:
        """The people the search avoids over its horizon: the seen people at constant
        velocity (:func:`predicted_bodies`); a subclass may predict otherwise."""
        return predicted_bodies(seen, self.steps, float(self.mp.tau))

    def _kept(self, pose: np.ndarray, speed: float, bodies: kernel.Bodies
              ) -> np.ndarray | None:
        """The last clear motion's rest (``self.plan``) extended to the horizon, if its
        first command is within a speed quantum of ``speed`` and it touches no grown
        body at any step (the kernel's contact test); else None."""
        rest, dv = self.plan, self.lat.dv
        if abs(rest[0, 0] - speed) > dv + 1e-9:
            return None
        v, w = rest[-1]
        for tail in ((v, w), (max(0.0, v - dv), 0.0)):
            cmd = np.vstack([rest] + [np.array([tail])] * (self.steps - len(rest)))
            if self._clear(pose, cmd, bodies):
                return cmd
        return None

    def _clear(self, pose: np.ndarray, cmd: np.ndarray, bodies: kernel.Bodies) -> bool:
        """``cmd`` from ``pose`` touches no grown body (``kernel.step_free``)."""
        lat, chair = self.lat, self.chair
        v_top = max(abs(lat.v_lo), abs(lat.v_hi)) * lat.dv
        w_top = float(np.max(np.abs(lat.omegas)))
        near = np.empty(bodies.ped.shape[1], np.int64)
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        for k, (v, w) in enumerate(cmd):
            m = kernel.near_people(x, y, k, v_top, w_top, chair, bodies, near)
            ok, x, y, th = kernel.step_free(x, y, th, float(v), float(w), k, chair, bodies,
                                            near, m)
            if not ok:
                return False
        return True

    def _astar(self, start: tuple[float, float, float, int], bodies: kernel.Bodies,
               chair: kernel.Chair) -> tuple[int, np.ndarray]:
        out, node, _, _, parent, vidx, widx = kernel.astar(*start, bodies, chair, self.lat)
        return int(out), kernel.commands(node, parent, vidx, widx, self.lat.dv,
                                         self.lat.omegas, self.lat)

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        t0 = time.perf_counter()
        ms = 0.0
        if self.k % self.spec.replan == 0 or not len(self.plan):
            self.plan = self.search(pose, speed, seen)
            ms = (time.perf_counter() - t0) * 1e3
            self.search_ms.append(ms)
        self.k += 1
        if len(self.plan):
            (v, w), self.plan = self.plan[0], self.plan[1:]
        else:  # no clear first step at all: brake straight on
            v, w = max(0.0, speed - self.mp.a_max * self.mp.tau), 0.0
        eps = float(self.mp.eps)
        pred = np.vstack([point_p(pose, eps)] * (self.mp.horizon + 1))
        return ChairCommand(v=float(v), w=float(w),
                            u=fl_matrix(float(pose[2]), eps) @ np.array([v, w]),
                            predicted=pred, solve_ms=ms)

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        self.remember(v, w)
        return fl_matrix(float(pose[2]), float(self.mp.eps)) @ np.array([v, w])


class SearchOrMpcChair(RecedingSearchChair):
    """The search chair whose motion is the MPC's (``mpc``: an ``MpcChair``, stepped
    every step so its warm state follows the chair) when no search motion is clear of
    the prediction over the horizon (the MPC's evasion and fault guard then act;
    ``strict``: also when one is clear of the bare prediction only)."""

    name = "search"

    def __init__(self, mpc: object, *args: object, **kw: object) -> None:
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self.mpc = mpc
        self.mpc_steps = 0

    def step(self, pose: np.ndarray, speed: float, seen: Seen) -> ChairCommand:
        """The search's command, else the MPC's; ``solve_ms``: the whole step's wall time
        (the MPC's step and the search together)."""
        t0 = time.perf_counter()
        out = self.mpc.step(pose, speed, seen)  # type: ignore[attr-defined]
        own = super().step(pose, speed, seen)
        last = self.outcomes[-1] if self.outcomes else kernel.BUDGET
        clear = last in CLEAR if self.spec.strict else last % 10 in CLEAR
        if not clear:
            self.plan = np.zeros((0, 2))  # search again next step
            self.mpc_steps += 1
            own = out
        return replace(own, solve_ms=(time.perf_counter() - t0) * 1e3)

    def applied(self, v: float, w: float, pose: np.ndarray) -> np.ndarray:
        self.remember(v, w)
        return self.mpc.applied(v, w, pose)  # type: ignore[attr-defined]


def search_or_mpc_chair(world: World, spec: RecedingSpec = SEARCH_MPC,
                        cls: type[SearchOrMpcChair] = SearchOrMpcChair) -> SearchOrMpcChair:
    """The search-or-MPC chair of ``world`` (its MPC, vehicle, first goal, goal radius and
    sub-steps; the QP's wall-clock cap only with ``sim.wall_clock_limits``, as
    ``sim.make_chair``) as a ``cls`` (e.g. one that predicts otherwise: its
    :meth:`~RecedingSearchChair.bodies`)."""
    mp = world.mpc
    if not world.sim.wall_clock_limits:
        mp = replace(mp, time_limit=sim.NO_TIME_LIMIT_S)
    vp = world.robot.vehicle
    mpc = MpcChair(mp, vp, sim.waypoints_of(world, None))
    return cls(mpc, world.mpc, vp, np.asarray(world.goals[0], float),
               float(world.sim.goal_radius), int(world.sim.substeps), spec)


def step_stats(ms: list[float]) -> dict[str, float]:
    """Median, p99 and max [ms] of the search times."""
    a = np.asarray(ms, float)
    if not len(a):
        return {"median_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(a.max())}
