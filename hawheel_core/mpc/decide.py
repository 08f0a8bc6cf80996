"""The passing-side decision: one QP per side combination of the threats, plus wait
(beyond the thesis; ``mpc.passing`` builds the rows, de Groot et al. T-RO 2024).

The committed sides and one alternative are solved each step (round robin), each
warm-started from its own last solution and scored by the QP cost with the true
reference plus the personal-space cost; the choice has hysteresis. With a plan, a
candidate passing in front of a walker tracks a reference led farther
(``reference.FRONT_LEAD_STEPS``), so it keeps its pace. When the committed sides are
infeasible, the fallbacks until one is feasible: the alternative, the
controller's own rows, wait (P's reference at P); else the least violating one. The
candidates of a step share ``mpc.step_iter_budget`` QP iterations; once it is spent
the rest are skipped. With ``mpc.wait_not_turn`` a slow chair waits rather than turn on
the spot among walkers.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from hawheel_core import geometry
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import footprint as fp
from hawheel_core.mpc import guide as mguide
from hawheel_core.mpc import narrow as mnarrow
from hawheel_core.mpc import passing as mpass
from hawheel_core.mpc import passing_kernel as pk
from hawheel_core.mpc import rows as mrows
from hawheel_core.mpc import rows_kernel as rk
from hawheel_core.mpc.qpsolve import solve_qp
from hawheel_core.mpc.solver import QpResult
from hawheel_core.mpc.workspace import L1_TOL, ControllerWorkspace, shift_index, wall_segments
from hawheel_core.params import PERSONAL_M

KIND_PED = mrows.KIND_PED
#: A side passes in front of a walker when its normal is within acos(FRONT_COS) of the
#: walker's velocity (``in_front``), 0 .. 1.
FRONT_COS = 0.5
#: A plan turns the chair on the spot (``mpc.wait_not_turn``) when C is slower than
#: TURN_MPS [m/s] and the plan's heading turns by more than the limit within TURN_S [s].
TURN_MPS = 0.2
TURN_S = 1.0
#: Longest wait [s] in a row instead of a turn on the spot; then the turn is taken.
TURN_WAIT_S = 2.0


def turn_on_spot(u: np.ndarray, theta0: float, v_last: float, eps: float, tau: float,
                 w_max: float, steps: int) -> float:
    """The heading change [deg] of P's plan ``u`` (N, 2) [m/s] over its first ``steps``
    steps from ``theta0`` [rad] (``footprint.predicted_headings``) when C is slower than
    ``TURN_MPS`` (``v_last`` [m/s]); 0 when it is not."""
    if abs(v_last) >= TURN_MPS:
        return 0.0
    th = fp.predicted_headings(theta0, u[:steps], eps, tau, w_max)
    return float(np.degrees(abs(th[-1] - th[0])))


def score(ws: ControllerWorkspace, res: QpResult, q_true: np.ndarray, xi0: np.ndarray,
          centres: np.ndarray) -> tuple[float, bool]:
    """A candidate's score (the QP cost with the true reference plus the personal-space
    cost, ``mpc.passing``) and whether it is feasible (usable, no exact-penalty slack)."""
    if not res.usable:
        return math.inf, False
    p, lay, st = ws.params, ws.struct.layout, ws.struct
    x = res.x
    N, S = lay.horizon, lay.slots
    u = x[: 2 * N]
    if ws.compiled_rows and x.flags.c_contiguous and x.dtype == np.float64:
        idx = np.array([2 * N, lay.i_spos, S, lay.i_sacc, lay.i_e,
                        lay.i_sacc0 if lay.first_slack else -1], dtype=np.int64)
        cost, emax = pk.qp_cost_entry(x, 0.5 * u @ st.P_uu, q_true, idx, st.spos_price,
                                      float(p.s_a))
    else:  # the reference
        sp, sa, e = x[lay.i_spos:lay.i_spos + S], x[lay.i_sacc:lay.i_e], x[lay.i_e:]
        cost = (0.5 * u @ st.P_uu @ u + q_true[: 2 * N] @ u + (st.spos_price * sp) @ sp
                + p.s_a * sa @ sa + q_true[lay.i_e:] @ e + e @ e)
        if lay.first_slack:  # the executed step's own acceleration slack, priced linearly
            cost += q_true[lay.i_sacc0:lay.i_sacc0 + 2] @ x[lay.i_sacc0:lay.i_sacc0 + 2]
        emax = float(e.max(initial=0.0))
    reach = p.ped_radius + ws.vehicle.width / 2.0
    if (ws.compiled_rows and centres.flags.c_contiguous and centres.dtype == np.float64
            and centres.shape[0] * N <= pk.MAX_SUM):
        cost += p.proxemic_weight * pk.proxemic_cost_entry(
            np.ascontiguousarray(u.reshape(N, 2)), xi0, p.tau, centres, reach, PERSONAL_M)
    else:  # the reference
        pred = np.empty((N + 1, 2))
        rk.positions(np.ascontiguousarray(u.reshape(N, 2)), xi0, p.tau, pred)
        cost += p.proxemic_weight * mpass.proxemic_cost(pred, centres, reach)
    return float(cost), bool(emax <= L1_TOL)


def reset_slack_prices(ws: ControllerWorkspace) -> None:
    """Every slot's position-slack price back to the thesis's ``s_p``, undoing the
    passing slots' (``passing.gap_slack_price``)."""
    ws.struct.spos_price[:] = ws.params.s_p


def in_front(sides: tuple[int, ...], frames: list, velocities: np.ndarray) -> bool:
    """Do ``sides`` (+1 / -1 in each threat's relative-motion frame ``frames`` (2,))
    pass in front of a walker (the side's normal within acos(``FRONT_COS``) of their
    velocity, ``velocities`` (K, 2) [m/s]) and behind none? Standing people (slower
    than ``passing.WALKING_MPS``) do not count."""
    front = False
    for side, e_l, v in zip(sides, frames, velocities, strict=True):
        sp = math.hypot(v[0], v[1])
        if sp < mpass.WALKING_MPS:
            continue
        if side * (e_l[0] * v[1] - e_l[1] * v[0]) / sp > FRONT_COS:
            front = True
        else:
            return False
    return front


def person_keys(ids: np.ndarray, skind: np.ndarray, sindex: np.ndarray) -> np.ndarray:
    """Each slot's person key (S,) (``ids`` (m,): this step's key of each person, their id
    or row, ``mpc.person_memory``; -1 for a slot that holds no person): the key of the
    passing state's memory of them."""
    ped = (skind == KIND_PED) & (sindex >= 0)
    out = np.full(len(sindex), -1, dtype=np.int64)
    out[ped] = np.asarray(ids, dtype=np.int64)[sindex[ped]]
    return out


def _threats(ws: ControllerWorkspace, walls: tuple[np.ndarray, ...], geom: cons.SlotGeometry,
             skind: np.ndarray, keys: np.ndarray, robot: np.ndarray, rvel: np.ndarray,
             xi0: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict, dict, list]:
    """The people slots in the QP, the threats among them with an open side and the
    people grouped with them (``passing.people_groups``), their (low-passed)
    relative frames (a group's threat's) and open sides (those open beside every member),
    and the groups as positions in the threats; forgets people who left. Only people
    :func:`_passable` are passed; ``keys``: each slot's person key (:func:`person_keys`)."""
    p, vp, state = ws.params, ws.vehicle, ws.passing
    ped = np.flatnonzero(geom.active & (skind == KIND_PED))
    present = set(keys[ped].tolist())
    for k in [k for k in state.side if k not in present]:
        del state.side[k]
        state.since.pop(k, None)
    state.frame = {k: e for k, e in state.frame.items() if k in present}
    state.stint = {k: v for k, v in state.stint.items() if k in present}
    top = ped[mpass.threats(geom.centre[ped], p.ped_radius + p.ped_margin, robot,
                            vp.width / 2.0, p.passing_range, p.passing_people)]
    top, kept = _kept_threats(ws, ped, keys, top)
    segs = wall_segments(ws, walls)
    if len(segs):
        near = geometry.distance_point_segment(xi0[None], segs[:, 0], segs[:, 1])
        segs = segs[near <= p.wall_range]
    in_qp = np.zeros(len(geom.centre), dtype=bool)
    in_qp[ped] = True

    @functools.cache
    def passable(s: int) -> bool:
        return bool(in_qp[s]) and _passable(ws, geom, s, robot, xi0, segs)

    top = np.array([s for s in top.tolist() if passable(s)], dtype=int)
    groups = mpass.people_groups(geom.centre[:, 0], geom.velocity, top,
                                 p.ped_radius + p.ped_margin, p.passing_group_gap, passable)
    frames, sides_ok = _frames_and_sides(ws, geom, keys, groups, rvel, xi0, segs, kept)
    groups = [g for g in groups if sides_ok[g[0]]]
    top = np.array([m for g in groups for m in g], dtype=int)
    at = {s: j for j, s in enumerate(top.tolist())}
    return ped, top, frames, sides_ok, [[at[m] for m in g] for g in groups]


def _frames_and_sides(ws: ControllerWorkspace, geom: cons.SlotGeometry, keys: np.ndarray,
                      groups: list[list[int]], rvel: np.ndarray, xi0: np.ndarray,
                      segs: np.ndarray, kept: set) -> tuple[dict, dict]:
    """Each threat's (low-passed) frame and open sides (``passing``; a slow chair frames
    a standing one by its aim, ``mpc.passing_frame``); a group's members share its
    threat's frame, and its sides are those open beside every member."""
    p, vp, state = ws.params, ws.vehicle, ws.passing
    frames, sides_ok = {}, {}
    for group in groups:
        s = group[0]
        standing = math.hypot(*geom.velocity[s]) < mpass.WALKING_MPS
        frames[s] = mpass.smooth_frame(state, int(keys[s]), mpass.relative_frame(
            geom.centre[s], geom.velocity[s], rvel, xi0,
            ws.aim if p.passing_frame == "aim" and standing else None))
        ok = [mpass.LEFT, mpass.RIGHT]
        for m in group:
            frames[m] = frames[s]
            open_m = mpass.open_sides(
                geom.centre[m], frames[s], segs, p.ped_radius + vp.width + 0.1,
                vp.width / 2.0 + p.wall_margin, state.side.get(int(keys[s])))
            ok = [x for x in ok if x in open_m]
        if s in kept:  # a kept threat holds its side (or is let go)
            ok = [x for x in ok if x == state.side.get(int(keys[s]))]
        for m in group:
            sides_ok[m] = ok
    return frames, sides_ok


def _passable(ws: ControllerWorkspace, geom: cons.SlotGeometry, s: int, robot: np.ndarray,
              xi0: np.ndarray, segs: np.ndarray) -> bool:
    """May person slot ``s`` get a passing side? Not on the last leg a standing person
    beyond the goal, nor one a wall keeps apart from the plan ``robot``
    (``passing.walled_off``; docs/internals.md)."""
    p, vp = ws.params, ws.vehicle
    if (ws.waypoint_index == len(ws.waypoints) - 1
            and math.hypot(*geom.velocity[s]) < mpass.WALKING_MPS
            and math.dist(xi0, geom.centre[s, 0]) - p.ped_radius - vp.width / 2.0
            >= math.dist(xi0, ws.waypoints[-1, :2])):
        return False  # on the last leg a standing person beyond the goal is not passed
    return not (len(segs) and mpass.walled_off(geom.centre[s], robot, segs))


def _kept_threats(ws: ControllerWorkspace, ped: np.ndarray, keys: np.ndarray,
                  top: np.ndarray) -> tuple[np.ndarray, set]:
    """``top`` (the nearest threats) and, with ``mpc.passing_keep``, the people among
    ``ped`` who were among them within that many steps and have a side: they stay
    threats on that side only (``passing_people`` more at most, the latest), so a walker
    leaving the nearest two for a step keeps their passing rows; and the kept slots."""
    p, state = ws.params, ws.passing
    if p.passing_keep <= 0:
        return top, set()
    for s in top.tolist():
        state.threat_step[int(keys[s])] = ws.steps
    present = set(keys[ped].tolist())
    state.threat_step = {k: t for k, t in state.threat_step.items() if k in present}
    chosen = set(top.tolist())
    recent = [(t, s) for s in ped.tolist() if s not in chosen
              and (t := state.threat_step.get(int(keys[s]))) is not None
              and ws.steps - t <= p.passing_keep and int(keys[s]) in state.side]
    keep = [s for _, s in sorted(recent, reverse=True)[:p.passing_people]]
    return np.append(top, keep).astype(int), set(keep)


class _Candidates:
    """The candidates of one step: their side rows, solves, scores and warm starts
    (``narrow``: P is between walls, the walkers' gap is not ramped, ``mpc.narrow``)."""

    def __init__(self, ws: ControllerWorkspace, speed: tuple | None, geom: cons.SlotGeometry,
                 sindex: np.ndarray, keys: np.ndarray, top: np.ndarray, frames: dict,
                 robot: np.ndarray, xi0: np.ndarray, theta0: float, u_sh: np.ndarray,
                 centres: np.ndarray, narrow: bool = False) -> None:
        p, vp, st = ws.params, ws.vehicle, ws.struct
        N, tau = p.horizon, p.tau
        self.ws, self.speed, self.geom, self.top, self.frames = ws, speed, geom, top, frames
        self.robot, self.xi0, self.theta0, self.centres = robot, xi0, theta0, centres
        self.front = ws.ref_front
        if ws.compiled_rows:  # the same intervals, compiled
            self.lo, self.hi = np.empty(N + 1), np.empty(N + 1)
            pk.intervals_entry(float(theta0), np.ascontiguousarray(u_sh, dtype=float),
                               float(p.eps), float(tau), float(vp.w_max), self.lo, self.hi)
        else:
            theta = fp.predicted_headings(theta0, u_sh, p.eps, tau, vp.w_max)
            self.lo, self.hi = fp.heading_intervals(theta, vp.w_max * tau)
        self.reach = mrows.escape(N + 1, tau, p.a_max)
        self.growth = p.ped_growth * mrows.step_times(N, tau)
        self.soft_gap = p.personal_gap if p.soft_position else 0.0
        self.walker_gap = mpass.soft_gaps(self.soft_gap, 0.0 if narrow else p.personal_gap_ramp,
                                          N, tau)
        self.react_gap = mpass.soft_gaps(self.soft_gap, 0.0 if narrow else p.react_gap_ramp,
                                         N, tau)
        """A walker who gives way's soft gaps (``mpc.reaction``, ``react_gap_ramp``)."""
        self.gap_price = mpass.gap_slack_price(p.s_p, p.personal_gap_weight)
        """The passing slots' position-slack price (``passing.gap_slack_price``)."""
        self.clearance = p.ped_radius + p.ped_margin + vp.width / 2.0
        self.corners = (ws.rows_cache.corners if p.footprint == "rectangle"
                        else np.zeros((1, 2)))  # point: P
        self.ids = tuple(int(keys[s]) for s in top)
        """The threats' person keys (``mpc.person_memory``): their memory's keys."""
        self.gap_share = self._gap_shares(ws)
        """Each threat's share [0, 1] of its walker's soft gap (``mpc.threat_gap_ramp``)."""
        react = ws.react
        self.reacts = tuple(bool(react is not None and i < len(react) and react[i])
                            for i in (int(sindex[s]) for s in top))
        """Does each threat give way (``mpc.reaction``)?"""
        self.warm_prev, self.warm_now = ws.passing.warm, {}
        self.rows: dict = {}
        self.q_true = st.q.copy()
        self.results: list[QpResult] = []
        self.scores: list[float] = []
        self.feas: list[bool] = []
        self.cands: list[tuple[int, ...] | None] = []
        self.left = (p.step_iter_budget if p.step_iter_budget > 0 and p.backend == "activeset"
                     else None)
        """QP iterations left of the step's budget (None: no budget)."""
        self.kernel = ws.compiled_rows
        """Side rows by ``mpc.passing_kernel`` (else the numpy functions, its reference)."""
        if self.kernel:
            self._kernel_inputs(top, geom, robot, xi0, theta0)
        self.own = {s: ((st.values[s * N * (N + 1):(s + 1) * N * (N + 1)].copy(),
                         st.values[st.o_spos + s * N:st.o_spos + (s + 1) * N].copy(),
                         st.values[st.o_e + s * N:st.o_e + (s + 1) * N].copy()),
                        st.u[s * N:(s + 1) * N].copy()) for s in top.tolist()}

    def _kernel_inputs(self, top: np.ndarray, geom: cons.SlotGeometry, robot: np.ndarray,
                       xi0: np.ndarray, theta0: float) -> None:
        """The step's :class:`passing_kernel.Threats` and ``Chair`` and the default guide."""
        p, vp = self.ws.params, self.ws.vehicle
        K, N = len(top), p.horizon
        walking = np.hypot(geom.velocity[top, 0], geom.velocity[top, 1]) >= mpass.WALKING_MPS
        growth = np.zeros((K, N + 1))
        soft = np.empty((K, N))
        for k in range(K):
            if walking[k]:
                growth[k], soft[k] = self._walker_rows(self.reacts[k], self.gap_share[k])
            else:
                soft[k] = min(self.soft_gap, mpass.STANDING_GAP_M)
        self.kthreats = pk.Threats(
            np.ascontiguousarray(geom.centre[top], dtype=float),
            np.ascontiguousarray(geom.offsets[top], dtype=float),
            np.array([self.frames[s] for s in top.tolist()], dtype=float).reshape(K, 2),
            growth, soft, np.ascontiguousarray(top, dtype=np.int64))
        self.kchair = pk.Chair(
            np.ascontiguousarray(self.corners, dtype=float),
            np.ascontiguousarray(self.reach, dtype=float), np.ascontiguousarray(xi0, dtype=float),
            np.array([self.clearance, p.tau, p.eps, vp.w_max, theta0], dtype=float))
        self.kguide = pk.Guide(np.ascontiguousarray(robot, dtype=float),
                               np.ascontiguousarray(self.lo, dtype=float),
                               np.ascontiguousarray(self.hi, dtype=float))
        self.krows: dict = {}

    def _gap_shares(self, ws: ControllerWorkspace) -> tuple[float, ...]:
        """The share of the soft gap each threat has grown to since their stint among
        the threats began (``mpc.threat_gap_ramp``, ``passing.stint_age``; the whole of
        it while a lane manoeuvre is held)."""
        ages = mpass.stint_age(ws.passing, self.ids, ws.steps)
        ramp = ws.params.threat_gap_ramp
        if ramp <= 0.0 or ws.passing.lane is not None:
            return tuple(1.0 for _ in ages)
        return tuple(min(1.0, a * ws.params.tau / ramp) for a in ages)

    def _walker_rows(self, reacts: bool, share: float) -> tuple[np.ndarray, np.ndarray]:
        """A walker's box growth (N+1,) [m] and soft gaps (N,) [m], ``share`` of them
        (:meth:`_gap_shares`): ``react_growth`` and ``react_gap_ramp`` for one who gives
        way (``mpc.reaction``)."""
        if reacts:
            return self.growth * self.ws.params.react_growth, share * self.react_gap
        return self.growth, share * self.walker_gap

    def _kernel_rows_of(self, combo: tuple[int, ...]) -> list:
        """:meth:`rows_of` by ``passing_kernel`` (the same rows, to the bit)."""
        ws = self.ws
        N = ws.params.horizon
        K = len(combo)
        gd = self.kguide
        warm = self.warm_prev.get((self.ids, combo))
        if warm is not None and len(warm[0]) == ws.struct.layout.n:
            gd = pk.Guide(np.empty((N + 1, 2)), np.empty(N + 1), np.empty(N + 1))
            x = warm[0]
            pk.guide_entry(x if x.flags.c_contiguous and x.dtype == np.float64
                           else np.ascontiguousarray(x, dtype=float), self.kchair, gd)
        out = pk.SideRows(np.empty((K, N + 1, 2)), np.empty((K, N + 1)), np.empty((K, N)))
        pk.side_rows_entry(self.kthreats, np.array(combo, dtype=np.int64), gd, self.kchair, out)
        self.krows[combo] = out
        rows = list(zip(out.h, out.lim, out.soft, strict=True))
        self.rows[combo] = rows
        return rows

    def rows_of(self, combo: tuple[int, ...]) -> list:
        """The side rows of ``combo``, linearised about that candidate's own previous
        solution (shifted, re-anchored; the controller's prediction if it has none)."""
        if combo in self.rows:
            return self.rows[combo]
        if self.kernel:
            return self._kernel_rows_of(combo)
        ws, geom, xi0 = self.ws, self.geom, self.xi0
        p, vp = ws.params, ws.vehicle
        N, tau = p.horizon, p.tau
        warm = self.warm_prev.get((self.ids, combo))
        g, glo, ghi = self.robot, self.lo, self.hi
        if warm is not None and len(warm[0]) == ws.struct.layout.n:
            u_c = warm[0][: 2 * N].reshape(N, 2)[shift_index(N)[:N]]
            g = np.empty((N + 1, 2))
            g[0] = xi0
            g[1:] = xi0 + tau * np.cumsum(u_c, axis=0)
            glo, ghi = fp.heading_intervals(
                fp.predicted_headings(self.theta0, u_c, p.eps, tau, vp.w_max), vp.w_max * tau)
        out = []
        for s, side, reacts, share in zip(self.top.tolist(), combo, self.reacts,
                                          self.gap_share, strict=True):
            h, lim = mpass.side_rows(geom.centre[s], geom.offsets[s], g, self.frames[s], side,
                                     self.clearance)
            # A standing person's position is certain and they are often where someone
            # must pass close (a goal beside them): no growth, the smaller gap.
            walking = math.hypot(*geom.velocity[s]) >= mpass.WALKING_MPS
            growth, gap = self._walker_rows(reacts, share)
            out.append((h, *mpass.hard_moves(
                h, lim, xi0, glo, ghi, self.corners, self.reach,
                growth if walking else 0.0 * self.growth,
                gap if walking else min(self.soft_gap, mpass.STANDING_GAP_M))))
        self.rows[combo] = out
        return out

    def apply(self, combo: tuple[int, ...] | None) -> None:
        """Write ``combo``'s side rows into the QP (None: the controller's own rows)."""
        st = self.ws.struct
        N, tau = self.ws.params.horizon, self.ws.params.tau
        if combo is None:
            reset_slack_prices(self.ws)
            for s, (vals, ub) in self.own.items():
                st.values[s * N * (N + 1):(s + 1) * N * (N + 1)] = vals[0]
                st.values[st.o_spos + s * N:st.o_spos + (s + 1) * N] = vals[1]
                st.values[st.o_e + s * N:st.o_e + (s + 1) * N] = vals[2]
                st.u[s * N:(s + 1) * N] = ub
            return
        if self.kernel:
            self.rows_of(combo)
            pk.write_rows_entry(self.kthreats.slot, self.krows[combo], self.kchair, st.values,
                                st.u, st.o_spos, st.o_e)
        else:
            for s, (h, lim, soft) in zip(self.top.tolist(), self.rows_of(combo), strict=True):
                mpass.write_slot_rows(st.values, st.u, st.o_spos, st.o_e, s, N, tau, self.xi0,
                                      h[1:], lim[1:], soft)
        st.spos_price[self.top] = self.gap_price
        if any(self.reacts):  # walkers who give way: ``react_gap_weight``
            st.spos_price[self.top[np.array(self.reacts)]] = mpass.gap_slack_price(
                self.ws.params.s_p, self.ws.params.react_gap_weight)

    def in_front(self, combo: tuple[int, ...]) -> bool:
        """Does ``combo`` pass in front of a walker and behind none (:func:`in_front`)?"""
        return in_front(combo, [self.frames[s] for s in self.top.tolist()],
                        self.geom.velocity[self.top])

    def _keep(self, combo: tuple[int, ...] | None, r: QpResult) -> bool:
        sc, ok = score(self.ws, r, self.q_true, self.xi0, self.centres)
        self.results.append(r)
        self.scores.append(sc)
        self.feas.append(ok)
        self.cands.append(combo)
        return ok

    def spent(self) -> bool:
        """Is the step's budget spent (the first candidate is always solved)?"""
        return self.left is not None and bool(self.results) and self.left <= 0

    def _solve(self, warm: tuple | None, fresh: QpResult | None) -> QpResult:
        """One solve within the budget: the first up to ``max_iter``, later ones what is
        left of it."""
        cap = None if self.left is None or not self.results else self.left
        r = solve_qp(self.ws, self.speed, warm, fresh, cap)
        if self.left is not None:
            self.left -= r.iters
        return r

    def solve(self, combo: tuple[int, ...], stop: bool = False) -> bool:
        """Solve ``combo`` (``stop``: P's reference at P), keep its result; feasible?
        False without a solve once the budget is spent."""
        if self.spent():
            return False
        st = self.ws.struct
        self.apply(combo)
        key = (self.ids, combo)
        if stop:
            st.set_cost(self.xi0, self.xi0)
        elif self.front is not None and self.in_front(combo):
            st.set_cost(self.xi0, *self.front())
        r = self._solve(None if stop else self.warm_prev.get(key), self.fresh(stop))
        st.q[:] = self.q_true
        ok = self._keep(combo, r)
        if r.usable and not stop:
            self.warm_now[key] = (r.x, r.y)
        return ok

    def solve_own(self) -> bool:
        """Solve the controller's own rows (one face per step from the previous plan);
        False without a solve once the budget is spent."""
        if self.spent():
            return False
        self.apply(None)
        return self._keep(None, self._solve(None, self.fresh(True)))

    def fresh(self, fallback: bool) -> QpResult | None:
        """The warm start from this step (the first usable candidate's solution, its
        active set) for a fallback, or for any candidate once the first one needed the
        exact penalty; else None (its own last solution, shifted). The answers are the
        same; the iterations fewer in a dense crowd and the same among a few people."""
        if not (fallback or (self.feas and not self.feas[0])):
            return None
        return next((r for r in self.results if r.usable), None)

    def keep_warm_starts(self) -> None:
        """Candidates not solved this step keep their last warm start."""
        for key, val in self.warm_prev.items():
            if key[0] == self.ids and key not in self.warm_now:
                self.warm_now[key] = val
        self.ws.passing.warm = self.warm_now


def _committed_and_combos(ws: ControllerWorkspace, geom: cons.SlotGeometry, keys: np.ndarray,
                          top: np.ndarray, frames: dict, sides_ok: dict, robot: np.ndarray,
                          groups: list[list[int]]
                          ) -> tuple[tuple[int, ...], list[tuple[int, ...]], bool]:
    """The committed sides (the guide's, ``mpc.guide``; else the last ones, the natural
    side for a new threat, a group's over all its members; a group's members its
    threat's), all open combinations (one side per group), and whether the guide gave a
    side."""
    state = ws.passing
    guided = [0] * len(top) if state.guide is None else [  # the guide's homotopy
        mguide.side(state.guide, geom.centre[s], frames[s]) for s in top]
    members = {g[0]: top[g] for g in groups}
    committed = [g or state.side.get(int(keys[s])) or
                 mpass.natural_group_side(geom.centre[members.get(j, [s])], robot, frames[s])
                 for j, (g, s) in enumerate(zip(guided, top.tolist(), strict=True))]
    committed = [c if c in sides_ok[s] else sides_ok[s][0]
                 for s, c in zip(top.tolist(), committed, strict=True)]
    for group in groups:
        for j in group[1:]:
            committed[j] = committed[group[0]]
    combos = [c for c in mpass.unit_combinations(groups, len(top))
              if all(x in sides_ok[s] for s, x in zip(top.tolist(), c, strict=True))]
    return tuple(committed), combos, any(guided)


def _pick(ws: ControllerWorkspace, cand: _Candidates, committed: tuple[int, ...],
          combos: list[tuple[int, ...]], guided: bool = False) -> tuple[int, bool]:
    """Solve the committed sides; feasible: also one alternative (round robin: with K
    people each is visited every 2^K - 1 steps), chosen with hysteresis (``guided``: the
    guide's sides are left only when infeasible); else the fallbacks until one is
    feasible: the alternative (a side switch), own rows, wait (``docs/performance.md``),
    else the least violating; (pick, waiting)."""
    p = ws.params
    ci = combos.index(committed)
    alts = [i for i in range(len(combos)) if i != ci]
    alt = combos[alts[ws.steps % len(alts)]] if alts else None
    if cand.solve(committed):
        if alt is not None:
            cand.solve(alt)
        return mpass.choose(cand.scores, cand.feas, 0, p.passing_hysteresis,
                            math.inf if guided else p.passing_hysteresis_abs), False
    if (alt is not None and cand.solve(alt)) or cand.solve_own():
        return len(cand.cands) - 1, False
    if cand.solve(committed, stop=True):
        return len(cand.cands) - 1, True
    return int(np.argmin(cand.scores)), False


def _wait_not_turn(ws: ControllerWorkspace, cand: _Candidates, committed: tuple, pick: int,
                   waiting: bool, geom: cons.SlotGeometry, top: np.ndarray,
                   theta0: float) -> tuple[int, bool]:
    """With ``mpc.wait_not_turn``: *wait* instead of the picked candidate when it turns a
    slow chair on the spot among walking threats (:func:`turn_on_spot`), for at most
    ``TURN_WAIT_S`` in a row; the (pick, waiting) executed."""
    p, state, res = ws.params, ws.passing, cand.results[pick]
    turning = (p.wait_not_turn > 0.0 and not waiting and cand.feas[pick]
               and bool(np.any(np.hypot(geom.velocity[top, 0], geom.velocity[top, 1])
                               >= mpass.WALKING_MPS))  # a threat walks
               and turn_on_spot(res.x[: 2 * p.horizon].reshape(-1, 2), theta0, ws.v_last,
                                p.eps, p.tau, ws.vehicle.w_max, int(round(TURN_S / p.tau)))
               > p.wait_not_turn)
    if turning and state.turn_wait * p.tau < TURN_WAIT_S and cand.solve(committed, stop=True):
        state.turn_wait += 1
        return len(cand.cands) - 1, True  # stand rather than turn on the spot
    if not turning:
        state.turn_wait = 0  # after TURN_WAIT_S the turn is taken until it is done
    return pick, waiting


def decide_passing(ws: ControllerWorkspace, speed: tuple | None,
                   walls: tuple[np.ndarray, ...], geom: cons.SlotGeometry,
                   skind: np.ndarray, sindex: np.ndarray,
                   robot: np.ndarray, rvel: np.ndarray, xi0: np.ndarray,
                   theta0: float, u_sh: np.ndarray, hp_h: np.ndarray, hp_l: np.ndarray
                   ) -> QpResult | None:
    """Passing-side candidates: solve one QP per side combination of the threats plus
    *wait* and return the chosen one's result (its rows stay in the QP and in ``hp_h``,
    ``hp_l``); None without a threat (the controller's rows stand)."""
    state = ws.passing
    reset_slack_prices(ws)
    keys = person_keys(ws.person_ids, skind, sindex)
    ped, top, frames, sides_ok, groups = _threats(ws, walls, geom, skind, keys, robot,
                                                  rvel, xi0)
    if not len(top):
        state.waiting = False
        return None
    ramp = ws.params.personal_gap_ramp > 0.0 or (ws.react is not None and bool(ws.react.any()))
    narrow = ramp and mnarrow.between_walls(
        xi0, wall_segments(ws, walls), ws.params.narrow_passage)
    cand = _Candidates(ws, speed, geom, sindex, keys, top, frames, robot, xi0, theta0, u_sh,
                       geom.centre[ped], narrow)
    committed, combos, guided = _committed_and_combos(ws, geom, keys, top, frames,
                                                      sides_ok, robot, groups)
    pick, waiting = _pick(ws, cand, committed, combos, guided)
    pick, waiting = _wait_not_turn(ws, cand, committed, pick, waiting, geom, top, theta0)
    cand.keep_warm_starts()
    chosen = cand.cands[pick]
    cand.apply(chosen)
    if chosen is None:  # the controller's own rows: the sides stay as committed
        chosen = committed
    else:
        for s, side, (h, lim, _) in zip(top.tolist(), chosen, cand.rows_of(chosen), strict=True):
            key = int(keys[s])
            if state.side.get(key) != side:
                state.since[key] = ws.steps
            state.side[key] = side
            hp_h[s], hp_l[s] = h, lim
    state.waiting = waiting
    ws.decision = mpass.Decision(cand.ids, tuple(chosen), state.waiting, tuple(cand.scores),
                                 len(cand.cands))
    return cand.results[pick]
