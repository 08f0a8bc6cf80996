"""The MPC local planner as the simulator calls it (thesis ch. 4, SPEC 3).

One step (:func:`controller_step`): waypoints and final pose control (4.6, ``mpc.pose``),
P's reference (``mpc.reference``), P's predicted positions from the shifted previous
solution, obstacle slots (``mpc.slots``: people at constant velocity, fixed obstacles,
the nearest walls), half-planes (4.4, ``mpc.constraints``, built by ``mpc.rows``), the
QP (4.5, ``mpc.problem``), a warm solve (``mpc.qpsolve``), then
``(v, w) = T(theta, eps)^-1 u(0)`` (3.1.2). Always a command: every obstacle's rows
carry an exact penalty slack (positive = status ``violation``); a failed solve brakes
within ``a_max`` (status ``failed``). Beyond the thesis (footprint rows, reach filter,
guide, passing sides ``mpc.decide``, evasion and guards ``mpc.evade``, density speed,
the executed command's ramps):
the switches that give the thesis's formulation, exactness and the workspace (the only
state) are in docs/internals.md.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from hawheel_core import wall_select
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import decide as mdecide
from hawheel_core.mpc import density as mdensity
from hawheel_core.mpc import evade as mevade
from hawheel_core.mpc import guide as mguide
from hawheel_core.mpc import identity as mident
from hawheel_core.mpc import lane as mlane
from hawheel_core.mpc import pose as posectl
from hawheel_core.mpc import predict as mpredict
from hawheel_core.mpc import qpsolve as mqp
from hawheel_core.mpc import reaction as mreact
from hawheel_core.mpc import reference as mref
from hawheel_core.mpc import rows as mrows
from hawheel_core.mpc import rows_kernel as rk
from hawheel_core.mpc import shaper as mshaper
from hawheel_core.mpc import slots as mslots
from hawheel_core.mpc import sweep as msweep
from hawheel_core.mpc import turn_cost as mturn
from hawheel_core.mpc import workspace as mws
from hawheel_core.mpc.obstacles import Obstacles, _empty2, cov_growth
from hawheel_core.mpc.solver import QpResult
from hawheel_core.mpc.workspace import ControllerWorkspace
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from hawheel_core.vehicle import fl_matrix, fl_matrix_inv, point_p, saturate_command

__all__ = ["STATUS_NAMES", "ControlOutput", "ControllerWorkspace", "Obstacles",
           "command_from_u", "controller_step", "cov_growth", "make_controller",
           "notify_applied"]

STATUS_OK = 0
STATUS_SLACK = 1
STATUS_VIOLATION = 2
STATUS_FAILED = 3
STATUS_TURNING = 4
STATUS_DONE = 5
#: Names of the status codes of :class:`ControlOutput` (index = code).
STATUS_NAMES: tuple[str, ...] = ("ok", "slack", "violation", "failed", "turning", "done")

#: Slot kinds in :attr:`ControlOutput.slot_kind`.
KIND_UNUSED, KIND_PED, KIND_FIXED, KIND_WALL = (
    mrows.KIND_UNUSED, mrows.KIND_PED, mrows.KIND_FIXED, mrows.KIND_WALL)


@dataclass(frozen=True)
class ControlOutput:
    """One controller step."""

    v: float
    """Forward speed request [m/s] (before saturation)."""
    w: float
    """Turn rate request [rad/s] (before saturation)."""
    u: np.ndarray
    """Velocity (2,) [m/s] of P requested (u(0))."""
    predicted: np.ndarray
    """Predicted P positions (N+1, 2) [m] (xi(0..N))."""
    status: int
    """Code, see :data:`STATUS_NAMES`."""
    solve_ms: float
    """Wall time of the full step [ms] (constraints + update + solve)."""
    waypoint_index: int
    """Waypoint being regulated to."""
    done: bool
    """Last waypoint (and heading) reached."""
    qp_ms: float = 0.0
    """Wall time of the QP solve alone [ms]."""
    qp_iters: int = 0
    """Solver iterations."""
    qp_status: str = ""
    """Solver status string (``mpc.solver``), empty when no QP was solved."""
    reference: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    """P reference (2,) [m] of this step."""
    halfplane_h: np.ndarray = field(default_factory=_empty2)
    """Unit normals (K, 2) of the active position rows ``h' xi <= l``."""
    halfplane_l: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Limits (K,) [m] (the obstacle's line, before the tightening dl)."""
    halfplane_slot: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Slot (K,) of each row."""
    halfplane_step: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Horizon step i (K,) in 1..N of each row."""
    slot_kind: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(S,) kind per slot: -1 unused, 0 pedestrian, 1 fixed obstacle, 2 wall."""
    slot_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(S,) index into the corresponding :class:`Obstacles` array (or walls tuple)."""
    s_pos: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Position (tightening) slack (S,) in [0, 1]."""
    s_acc: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """Acceleration slack (2,) [m/s]."""
    l1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Exact-penalty slack (S,) [m] (positive = the thesis problem was infeasible)."""
    inside_now: bool = False
    """P is inside an obstacle's polygon at step 0 (a violation without a QP row)."""
    guard: int = 0
    """What the sweep guard changed in (v, w) (``mpc.sweep.GUARD_NAMES``; 0 nothing)."""


def make_controller(params: MpcParams, vehicle: VehicleParams, waypoints: np.ndarray,
                    max_obstacles: int = 4, obstacle_range: float = 10.0,
                    backend: str | None = None, wall_slots: int = 0,
                    solver_settings: dict | None = None,
                    midpoint: bool = False,
                    trajectory: np.ndarray | None = None) -> ControllerWorkspace:
    """A warm controller for ``waypoints`` (w, 3) (x, y [m] of C, heading [rad] or NaN).

    ``max_obstacles`` and ``wall_slots`` are the initial slot capacities; they grow
    when more obstacles are in range (each growth is one new solver setup, counted in
    ``ws.setups``), so the QP carries no more inactive rows than needed; a setup copies
    a template built once per process (``workspace.setup``), and the people capacities
    up to ``max_people`` are built here, so no step of a growing crowd factorises.
    ``trajectory``: the plan's samples (``Plan.samples``: t, x, y, heading, speed of C);
    with ``mpc.reference: trajectory`` the horizon tracks it (``mpc/reference.py``),
    else (or without it) the thesis's waypoint regulation.
    """
    if params.eps == 0.0:
        raise ValueError("the MPC needs eps != 0 (feedback linearisation)")
    if params.horizon < 2:
        raise ValueError("the MPC needs a horizon of at least 2 steps")
    if max_obstacles < 1:
        raise ValueError("max_obstacles must be at least 1")
    ws = ControllerWorkspace(params, vehicle, posectl.check_waypoints(waypoints),
                             int(max_obstacles), min(int(wall_slots), params.max_walls),
                             float(obstacle_range),
                             backend or params.backend, dict(solver_settings or {}),
                             bool(midpoint))
    ws.u_prev = np.zeros((params.horizon, 2))
    ws.people_history = mpredict.History(params.predict_history)
    ws.reactions = mreact.Reactions(params.react_window)
    ws.rows_cache = mrows.make_cache(params, vehicle)
    if trajectory is not None and params.reference in ("trajectory", "line"):
        _attach(ws, mref.trajectory_of(trajectory, params.eps, mws.speed_cap(params)))
    mws.setup(ws)
    cap = ws.max_obstacles
    while cap < params.max_people:  # the people capacities a crowd grows into, built now
        cap *= 2
        mws.prepare(ws, cap)
    mrows.warm_kernels(ws)
    wall_select.warm()
    return ws


def _attach(ws: ControllerWorkspace, traj: mref.Trajectory | None) -> None:
    """Track ``traj``: it and the plan time at which it passes each waypoint."""
    ws.traj = traj
    if traj is not None:
        d = np.hypot(traj.c[None, :, 0] - ws.waypoints[:, None, 0],
                     traj.c[None, :, 1] - ws.waypoints[:, None, 1])
        ws.wp_times = traj.t[np.argmin(d, axis=1)]


def _reference(ws: ControllerWorkspace, pose: np.ndarray, xi0: np.ndarray, idx: int
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """P's reference: the waypoint's (2,) (thesis), the line to it without a plan
    (``reference.line_reference``), or per horizon step (N+1, 2) with the
    velocity feed-forward (N, 2) from the plan, re-synchronised to the chair's progress
    and led by the previous prediction (``mpc/reference.py``); steps past the plan's end,
    and every step once C is within ``switch_radius`` of the goal, regulate to the final
    pose (``pose.p_reference``): near the end the plan's P (C ahead along the plan's
    heading) and the final pose's P (along the chair's) are up to 2 eps apart, and a
    chair that arrives across the plan's heading would settle between them. With a
    plan, ``ws.ref_front`` builds, on first call, the same reference led
    ``FRONT_LEAD_STEPS`` ahead."""
    p = ws.params
    ws.ref_front = None
    goal_ref = posectl.p_reference(ws.waypoints[idx, :2], pose, p.eps)
    if ws.traj is None and p.reference == "line":  # no plan: the line to the goal
        return mref.line_reference(ws.line, xi0, goal_ref, p.horizon, p.tau,
                                   mref.V_SHARE * mws.speed_cap(p),
                                   mref.LINE_ACCEL_SHARE * p.a_max, idx,
                                   mref.LINE_BRAKE_SHARE * p.a_max)
    if ws.traj is None:
        return goal_ref, None
    ws.progress = mref.synchronise(ws.traj, xi0, ws.progress, p.tau)
    # the previous solution's prediction from here (u_prev shifted one step)
    u_sh = ws.u_prev[mws.shift_index(p.horizon)[: p.horizon]]
    pred = xi0 + p.tau * np.vstack([np.zeros((1, 2)), np.cumsum(u_sh, axis=0)])
    past = ws.progress + p.tau * np.arange(p.horizon + 1) >= ws.traj.duration - 1e-9
    if idx == len(ws.waypoints) - 1 and math.hypot(
            *(pose[:2] - ws.waypoints[-1, :2])) <= p.switch_radius:
        past[:] = True  # at the goal: the final-pose control alone (4.6)
    final = posectl.p_reference(ws.waypoints[-1, :2], pose, p.eps)
    args = (ws.traj, ws.progress, p.horizon, p.tau, pred, past, final)
    # built only when a candidate passes in front of a walker (mpc.decide)
    ws.ref_front = functools.cache(functools.partial(_plan_reference, *args,
                                                     mref.FRONT_LEAD_STEPS))
    return _plan_reference(*args, mref.LEAD_STEPS)


def _plan_reference(traj: mref.Trajectory, progress: float, n: int, tau: float,
                    pred: np.ndarray, past: np.ndarray, final: np.ndarray, lead: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The plan's references of P (n+1, 2) [m] and velocities (n, 2) [m/s] led at most
    ``lead`` steps ahead of the prediction ``pred`` (``reference.horizon``); the steps
    ``past`` (n+1,) the plan's end (or at the goal) take the final pose's P ``final``
    (2,) and zero velocity."""
    ref, u_ref = mref.horizon(traj, progress, n, tau, pred, lead)
    if past.any():
        ref[past] = final
        u_ref[past[:-1] | past[1:]] = 0.0
    return ref, u_ref


def command_from_u(u: np.ndarray, theta: float, eps: float, tau: float, w_max: float,
                   midpoint: bool = False) -> np.ndarray:
    """(v, w) [m/s, rad/s] for P's velocity ``u`` (2,) [m/s] at heading ``theta``.

    ``T(theta)^-1 u`` makes u P's velocity at the start of the step; P then moves on
    an arc and its displacement over tau misses ``tau u`` by O(tau^2 |u| w). With
    ``midpoint`` T is evaluated at the mid-step heading ``theta + w tau / 2`` (two
    fixed-point passes, w clipped to ``w_max``), so u is P's mean velocity over the
    step to second order (the sample-time half-planes then hold for the real chair
    to within a millimetre instead of a centimetre).
    """
    vw = fl_matrix_inv(theta, eps) @ u
    if midpoint:
        for _ in range(2):
            w = min(max(float(vw[1]), -w_max), w_max)
            vw = fl_matrix_inv(theta + 0.5 * tau * w, eps) @ u
    return vw


def notify_applied(ws: ControllerWorkspace, v: float, w: float, pose: np.ndarray) -> None:
    """Record the command applied after saturation, at ``pose`` (3,) where it started.

    The acceleration rows then use P's (mean, if ``ws.midpoint``) velocity under it.
    """
    th = float(pose[2]) + (0.5 * ws.params.tau * float(w) if ws.midpoint else 0.0)
    ws.u_last = fl_matrix(th, ws.params.eps) @ np.array([v, w], dtype=float)
    ws.v_last, ws.w_last = float(v), float(w)
    ws.chair_vel[0] = mshaper.planar_velocity(float(v), float(pose[2]))


def _brake(u_last: np.ndarray, dv: float, steps: int) -> np.ndarray:
    """Braking inputs (steps, 2): |u| shrinks by dv per step towards 0."""
    sp = float(np.hypot(u_last[0], u_last[1]))
    if sp <= 0.0:
        return np.zeros((steps, 2))
    mag = np.maximum(sp - dv * np.arange(1, steps + 1), 0.0)
    return (mag / sp)[:, None] * u_last[None, :]


def _density_speed(ws: ControllerWorkspace, pose: np.ndarray, obs: Obstacles) -> float:
    """P's speed limit [m/s] for the local density (``mpc.density_speed``): ``v_max``
    less ``density_speed`` per person beyond the first within ``density_radius`` of C,
    at least ``density_v_min`` (the hard count; ``mpc.density`` with a band or look-ahead)."""
    p = ws.params
    if p.density_speed <= 0.0 or p.density_radius <= 0.0:
        return p.v_max
    pp = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    if len(pp) < 2:
        return p.v_max
    d = np.hypot(pp[:, 0] - pose[0], pp[:, 1] - pose[1])
    n = int(np.count_nonzero(d <= p.density_radius))
    if n < 2:
        return p.v_max
    return max(min(p.v_max, p.density_v_min), p.v_max - p.density_speed * (n - 1))


def _density_weight(ws: ControllerWorkspace) -> np.ndarray | None:
    """Each person's weight (m,) in the density count: ``react_density`` for those who
    give way (``mpc.reaction``), else 1; None: everyone 1."""
    if ws.react is None or ws.params.react_density >= 1.0 or not ws.react.any():
        return None
    return np.where(ws.react, ws.params.react_density, 1.0)


def _capped_speed_rows(ws: ControllerWorkspace, u_sh: np.ndarray, terminal: bool,
                       heading: float, v_cap: float | np.ndarray) -> tuple:
    """The speed rows with P's limit lowered to ``v_cap`` [m/s] (or (N,), per step),
    ramped down from the last command's speed by ``dv_max`` a step (the acceleration rows
    keep them feasible)."""
    p = ws.params
    coef, lo, hi = cons.speed_rows(p, u_sh, terminal, heading, ws.u_last)
    n = int(p.speed_polygon_sides)
    kk = n // 2 if n % 2 == 0 else n
    now = float(np.hypot(*ws.u_last))
    vlim = np.minimum(p.v_max, np.maximum(v_cap, now - p.dv_max * np.arange(1, p.horizon + 1)))
    fwd = mws.forward_row(p)
    bound = vlim[:, None] * (1.0 if fwd else math.cos(math.pi / n))
    hi, lo = hi.copy(), lo.copy()
    hi[:, :kk] = np.minimum(hi[:, :kk], bound)
    if n % 2 == 0:
        lo[:, :kk] = np.maximum(lo[:, :kk], -bound)
    if fwd:  # the forward row (the reverse column) at the capped speed too
        hi[:, -1] = np.minimum(hi[:, -1], vlim)
    return coef, lo, hi


def _evade(ws: ControllerWorkspace, pose: np.ndarray, obs: Obstacles, u_plan: np.ndarray,
           ref: np.ndarray) -> np.ndarray:
    """P's inputs (N, 2) to execute when the QP kept nothing clear (``mpc.evade``): braking
    to rest within ``dv_max`` a step when every sample touches soon (``evade.must_stop``)."""
    state = ws.passing
    ev = mevade.evade(ws.params, ws.vehicle, pose, ws.u_last, u_plan,
                      ref if ref.ndim == 1 else ref[-1], obs.ped_pos, obs.ped_vel,
                      mws.wall_segments(ws, obs.walls), state.evade_hold,
                      history=ws.people_history, future=obs.ped_future,
                      a_last=ws.struct.u_last - ws.struct.u_last2)
    state.evade = ev
    state.evade_hold = ev.choice if ev.choice > 0 else None
    if mevade.must_stop(ev):  # a contact soon whatever the chair does
        return _brake(ws.u_last, ws.params.dv_max, ws.params.horizon)
    return ev.u


def _blended_future(ws: ControllerWorkspace, obs: Obstacles) -> Obstacles:
    """``obs`` with the people's future at their blended velocity (``mpc.predict_blend``,
    ``predict.predict_people``) for the QP's boxes and the evasion, unless a predictor
    plug-in gave one; the guards keep the detector's velocity."""
    if obs.ped_future is not None or not len(obs.ped_pos):
        return obs
    pred = mpredict.predict_people(ws.params, obs.ped_pos, obs.ped_vel, ws.people_history)
    return dataclasses.replace(obs, ped_future=pred.centres)


def _idle_output(ws: ControllerWorkspace, pose: np.ndarray, w: float, status: int,
                 t0: float, done: bool) -> ControlOutput:
    p = ws.params
    u = fl_matrix(float(pose[2]), p.eps) @ np.array([0.0, w])
    ws.u_last, ws.v_last, ws.w_last = u, 0.0, float(w)
    mshaper.push(ws.chair_vel, np.zeros(2))
    ws.u_prev = np.zeros((p.horizon, 2))
    xi0 = point_p(pose, p.eps)
    pred = np.repeat(xi0[None, :], p.horizon + 1, axis=0)
    return ControlOutput(0.0, w, u, pred, status, (time.perf_counter() - t0) * 1e3,
                         ws.waypoint_index, done)


def _advance_phase(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles,
                   t0: float) -> ControlOutput | None:
    """Waypoint switching and the final pose phases (4.6): the idle output of a turn on
    the spot or of the end, else None (an MPC step follows)."""
    p, wp = ws.params, ws.waypoints
    last = len(wp) - 1
    if ws.phase == posectl.PHASE_MPC:
        if ws.traj is not None:  # waypoints the plan's progress has passed
            ws.waypoint_index = max(ws.waypoint_index, min(
                int(np.searchsorted(ws.wp_times, ws.progress, side="right")), last))
        ws.waypoint_index, reached = posectl.advance(
            wp, ws.waypoint_index, pose[:2], float(np.hypot(*ws.u_last)), p.switch_radius,
            p.goal_tolerance, p.dv_max)
        if reached:
            ws.phase = (posectl.PHASE_DONE if math.isnan(wp[last, 2])
                        else posectl.PHASE_TURNING)
    if ws.phase == posectl.PHASE_TURNING:
        err = float(np.abs(np.angle(np.exp(1j * (wp[last, 2] - pose[2])))))
        if err <= p.heading_tolerance:
            ws.phase = posectl.PHASE_DONE
        else:
            w = posectl.heading_rate(wp[last, 2], pose[2], p.k_theta, ws.vehicle.w_max)
            if not msweep.turn_is_free(ws, pose, w, obstacles):
                w = 0.0  # the swept footprint would touch something: wait
            return _idle_output(ws, pose, w, STATUS_TURNING, t0, False)
    if ws.phase == posectl.PHASE_DONE:
        return _idle_output(ws, pose, 0.0, STATUS_DONE, t0, True)
    return None


def _robot_prediction(ws: ControllerWorkspace, xi0: np.ndarray, fast: bool
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P's predicted positions (N+1, 2) and velocities (N+1, 2) from the previous
    solution shifted one step and re-anchored at ``xi0``, and the shifted inputs (N, 2)."""
    N, tau = ws.params.horizon, ws.params.tau
    robot = np.empty((N + 1, 2))
    if fast:
        rvel, u_sh = np.empty((N + 1, 2)), np.empty((N, 2))
        rk.robot_prediction(ws.u_prev, xi0, tau, robot, rvel, u_sh)
        return robot, rvel, u_sh
    shift = mws.shift_index(N)
    u_sh = ws.u_prev[shift[:N]]  # u_prev(1..N-1), u_prev(N-1)
    robot[0] = xi0
    np.cumsum(u_sh, axis=0, out=robot[1:])
    robot[1:] *= tau
    robot[1:] += xi0
    return robot, ws.u_prev[shift], u_sh  # velocity at steps 0..N


def _set_speed_rows(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles,
                    u_sh: np.ndarray, terminal: bool) -> tuple | None:
    """The speed rows of this step (4.5.1; capped by the local density): (coef, lo, hi)
    when rebuilt, None when the structure's rows stand."""
    p, st = ws.params, ws.struct
    theta = float(pose[2])
    v_cap: float | np.ndarray
    if p.density_speed > 0.0 and (p.density_band > 0.0 or p.density_lookahead > 0.0):
        v_cap = mdensity.speed_caps(p, pose, u_sh, obstacles.ped_pos, obstacles.ped_vel,
                                    _density_weight(ws))
    else:
        v_cap = _density_speed(ws, pose, obstacles)
    if np.min(v_cap) < p.v_max and p.speed_mode == "polygon":
        speed = _capped_speed_rows(ws, u_sh, terminal, theta, v_cap)
        st.set_speed_rows(*speed)
        ws._speed_key = None  # rebuilt once the cap is lifted
        return speed
    if p.speed_mode != "polygon":
        speed = cons.speed_rows(p, u_sh, terminal, theta, ws.u_last)
        st.set_speed_rows(*speed)
        return speed
    # The polygon rows depend on the terminal flag only, the reverse row on the
    # heading and the last command.
    key = (terminal,)
    if ws._speed_key != key:
        speed = cons.speed_rows(p, u_sh, terminal, theta, ws.u_last)
        st.set_speed_rows(*speed)
        ws._speed_key = key
        return speed
    if math.isfinite(p.reverse_speed):
        st.set_reverse_row(*cons.reverse_row(p, theta, ws.u_last))
    return None


def _read_solution(ws: ControllerWorkspace, res: QpResult, active: np.ndarray,
                   inside_now: bool) -> tuple[np.ndarray, int, tuple]:
    """P's inputs (N, 2) to execute, the status, and the slacks (s_pos, s_acc, l1); a
    failed solve brakes within ``dv_max`` a step and keeps a finite result as the next
    warm start."""
    p, lay = ws.params, ws.struct.layout
    N, S = p.horizon, lay.slots
    if not res.usable:
        # A capped solve still made progress (e.g. the active set built so far): keep
        # it as the next warm start; a broken one (NaN) restarts cold.
        good = bool(np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.y)))
        ws.x_prev, ws.y_prev = (res.x, res.y) if good else (None, None)
        ws.failed_steps += 1
        return (_brake(ws.u_last, p.dv_max, N), STATUS_FAILED,
                (np.zeros(S), np.zeros(2), np.zeros(S)))
    x = res.x
    s_pos, s_acc, l1 = np.empty(S), np.empty(2), np.empty(S)
    l1_max, sp_max, sa_max = rk.solution_parts(x, active, lay.i_spos, lay.i_sacc,
                                               lay.i_e, s_pos, s_acc, l1)
    if lay.first_slack:  # the executed step's own acceleration slack
        s_acc0 = np.maximum(x[lay.i_sacc0:lay.i_sacc0 + 2], 0.0)
        np.maximum(s_acc, s_acc0, out=s_acc)
        sa_max = max(sa_max, float(s_acc0.max()))
    ws.x_prev, ws.y_prev = x, res.y
    if inside_now or l1_max > mws.L1_TOL:
        status = STATUS_VIOLATION
        ws.violation_steps += 1
    elif sp_max > mws.SLACK_TOL or sa_max > mws.SLACK_TOL:
        status = STATUS_SLACK
        ws.slack_steps += 1
    else:
        status = STATUS_OK
    return x[: 2 * N].reshape(N, 2), status, (s_pos, s_acc, l1)


def _lane_retry(ws: ControllerWorkspace, speed_rows: tuple | None, res: QpResult,
                rows_in: tuple, fast: bool, hp_h: np.ndarray, hp_l: np.ndarray
                ) -> tuple[QpResult, np.ndarray, np.ndarray]:
    """When the controller's own rows needed the exact penalty, the same QP with lane
    lines (``mpc.side_rows``, ``footprint.lane_rows``), warm from this solution: the
    result (and rows h, l) of the one with the smaller penalty."""
    st, lay = ws.struct, ws.struct.layout
    geom, skind, robot, rvel, xi0, theta0, u_sh, act = rows_in
    e = slice(lay.i_e, lay.i_e + lay.slots)

    def worst(r: QpResult) -> float:
        return float(np.max(r.x[e] * geom.active)) if r.usable else math.inf

    w0 = worst(res)
    if w0 <= mws.L1_TOL:
        return res, hp_h, hp_l
    saved = st.values.copy(), st.u.copy()
    if fast:
        h, lim, _, _ = mrows.compiled_rows(ws, geom, skind, robot, rvel, xi0, theta0, u_sh,
                                           st.values, st.u, lanes=True)
    else:
        hp = mrows.numpy_rows(ws, geom, skind, robot, rvel, xi0, theta0, u_sh, act, lanes=True)
        h, lim = hp.h, hp.l
    lane = mqp.solve_qp(ws, speed_rows, fresh=res)
    if worst(lane) < w0:
        return lane, h, lim
    st.values[:], st.u[:] = saved
    return res, hp_h, hp_l


def _safeguard(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles,
               U: np.ndarray, ref: np.ndarray, status: int) -> np.ndarray:
    """Evasion when the QP kept nothing clear, then the braking guard (``mpc.evade``)."""
    p = ws.params
    if p.evade == "always" or (p.evade == "violation"
                               and status in (STATUS_VIOLATION, STATUS_FAILED)):
        U = _evade(ws, pose, obstacles, U, ref)
    else:
        ws.passing.evade = ws.passing.evade_hold = None
    if p.guard_decel > 0.0 and status != STATUS_FAILED:
        stop = mevade.guard(p, ws.vehicle, pose, ws.u_last, U, obstacles.ped_pos,
                            obstacles.ped_vel)
        U = U if stop is None else stop
    return U


#: Speed [m/s] below which ``turn_jerk`` bounds the turn rate's change as at this speed.
TURN_JERK_V_MIN = 0.05


def _speed_ramp(ws: ControllerWorkspace, pose: np.ndarray, u0: np.ndarray,
                vw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u0, (v, w)) with C's forward speed magnitude rising by at most ``speed_ramp``
    tau from the last applied command's and the turn rate changing by at most
    ``turn_jerk tau / |v|`` (``mpc.speed_ramp``, ``mpc.turn_jerk``; not while evading:
    the evasion's command stands)."""
    p = ws.params
    th = float(pose[2])
    v_now, v = ws.v_last, float(vw[0])
    cap = p.speed_ramp * p.tau + (abs(v_now) if (v >= 0.0) == (v_now >= 0.0) else 0.0)
    if p.speed_ramp > 0.0 and abs(v) > cap:
        v = math.copysign(cap, v)
    w = float(vw[1])
    if p.turn_jerk > 0.0:
        dw = p.turn_jerk * p.tau / max(abs(v), TURN_JERK_V_MIN)
        w = min(max(w, ws.w_last - dw), ws.w_last + dw)
    if v == float(vw[0]) and w == float(vw[1]):
        return u0, vw
    vw = np.array([v, w])
    th += 0.5 * p.tau * float(vw[1]) if ws.midpoint else 0.0
    return fl_matrix(th, p.eps) @ vw, vw


def _sweep_guard(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles,
                 u0: np.ndarray, vw: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """(u0, (v, w), guard code) after the footprint-sweep guard (``mpc.sweep``)."""
    g = msweep.guard_step(ws, pose, float(vw[0]), float(vw[1]), obstacles)
    if g.code == msweep.GUARD_NONE:
        return u0, vw, g.code
    ws.guard_steps += 1
    th = float(pose[2]) + (0.5 * ws.params.tau * g.w if ws.midpoint else 0.0)
    vw = np.array([g.v, g.w])
    return fl_matrix(th, ws.params.eps) @ vw, vw, g.code


def _fault_guard(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles,
                 u0: np.ndarray, vw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u0, (v, w)) after the fault guard (``mpc.evade.fault_guard``)."""
    p = ws.params
    v, w = saturate_command(float(vw[0]), float(vw[1]), ws.vehicle)
    th = float(pose[2])
    v_now = abs(math.cos(th) * ws.u_last[0] + math.sin(th) * ws.u_last[1])
    v_floor = max(0.0, v_now - max(p.guard_decel, p.a_max) * p.tau)
    g = mevade.fault_guard(p, ws.vehicle, pose, v, w, v_floor, obstacles.ped_pos,
                           obstacles.ped_vel)
    if g is None:
        return u0, vw
    ws.fault_steps += 1
    th += 0.5 * p.tau * g[1] if ws.midpoint else 0.0
    vw = np.array(g)
    return fl_matrix(th, p.eps) @ vw, vw


def _observe_people(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles
                    ) -> Obstacles:
    """The step's people: their memory keys (``mpc.person_memory``), with
    ``predict_blend`` the observed history and the blended future, with ``react_share``
    who gives way (``mpc.reaction``, from C's applied velocity); the obstacles the
    controller plans against."""
    p = ws.params
    tau = p.tau
    if p.person_memory == "id":
        ws.person_ids = mident.person_ids(ws.identities, obstacles.ped_pos, obstacles.ped_vel,
                                          obstacles.ped_ids, tau)
    else:  # the row is the key (mpc.person_memory)
        ws.person_ids = np.arange(len(np.asarray(obstacles.ped_pos).reshape(-1, 2)))
    if p.predict_blend > 0.0:  # observed positions for the people's prediction
        ws.people_history.observe(ws.steps * tau, obstacles.ped_pos)
        obstacles = _blended_future(ws, obstacles)
    if p.react_share > 0.0:
        ws.reactions.observe(p, ws.steps * tau, obstacles.ped_pos, obstacles.ped_vel,
                             pose[:2], ws.chair_vel[0])
        if p.react_prior:  # everyone gives way until confidently seen not to
            share, conf = ws.reactions.evidence(p)
            ws.react = mreact.reacts(p, share, len(ws.reactions.pos), conf)
        else:
            ws.react = mreact.reacts(p, ws.reactions.share(p), len(ws.reactions.pos))
    return obstacles


def _set_costs(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles,
               xi0: np.ndarray, ref: np.ndarray, u_ref: np.ndarray, u_sh: np.ndarray) -> None:
    """The QP's step-dependent rows and costs besides the collision rows: the turn row,
    the last command, the first step's slack price, u(0)'s anchor
    (``chair_jerk_weight``), the heading cost (``mpc.turn_cost``) and the tracking cost
    of P's reference ``ref`` / ``u_ref``; P's aim."""
    p, st = ws.params, ws.struct
    if p.turn_row:
        st.set_turn_row(cons.turn_column(p), *cons.turn_row(p, float(pose[2]), ws.u_last,
                                                             ws.vehicle.w_max))
    st.set_last_command(ws.u_last)
    if st.layout.first_slack:
        st.set_first_slack_price(ws.v_last)
    if p.chair_jerk_weight > 0.0:
        u_c, ws.passing.u_anchor = ws.passing.u_anchor, None
        st.set_anchor_scale(ws.passing.anchor_scale)
        st.set_anchor(u_c if u_c is not None else
                      mshaper.anchor(float(pose[2]), p.eps, ws.chair_vel, ws.v_last,
                                     ws.w_last, ws.vehicle.w_max))
    if p.turn_rate_weight > 0.0 or p.horizon_jerk_weight > 0.0:  # mpc.turn_cost
        share = mturn.jerk_fade(p, pose[:2], ws.chair_vel[0], ws.v_last,
                                obstacles.ped_pos, obstacles.ped_vel,
                                ws.vehicle.circumradius + BODY_RADIUS_M
                                ) if p.horizon_jerk_weight > 0.0 else 1.0
        st.set_heading_cost(*mturn.plan_cost(p, float(pose[2]), u_sh, ws.v_last, ws.w_last,
                                             ws.chair_vel, ws.vehicle.w_max, share))
    st.set_cost(xi0, ref, u_ref)
    ws.aim = np.array(ref if ref.ndim == 1 else ref[-1], dtype=float)


def _command(ws: ControllerWorkspace, pose: np.ndarray, obstacles: Obstacles,
             U: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The executed command from the plan ``U`` (N, 2): u(0) as (v, w)
    (:func:`command_from_u`), the speed ramp, the sweep and fault guards; stored as the
    last command. Returns u0 (2,) [m/s], (v [m/s], w [rad/s]) and the sweep guard's code."""
    p = ws.params
    u0 = U[0].copy()
    vw = command_from_u(u0, float(pose[2]), p.eps, p.tau, ws.vehicle.w_max, ws.midpoint)
    if (p.speed_ramp > 0.0 or p.turn_jerk > 0.0) and ws.passing.evade is None:
        u0, vw = _speed_ramp(ws, pose, u0, vw)
    guard = msweep.GUARD_NONE
    if p.sweep_guard:
        u0, vw, guard = _sweep_guard(ws, pose, obstacles, u0, vw)
    if p.fault_guard:
        u0, vw = _fault_guard(ws, pose, obstacles, u0, vw)
    ws.u_prev = U
    ws.u_last = u0
    ws.v_last, ws.w_last = float(vw[0]), float(vw[1])
    mshaper.push(ws.chair_vel, mshaper.planar_velocity(ws.v_last, float(pose[2])))
    return u0, vw, guard


def controller_step(ws: ControllerWorkspace, pose: np.ndarray, speed: float,
                    obstacles: Obstacles) -> ControlOutput:
    """One MPC step at ``pose`` (3,) (x, y [m] of C, theta [rad]); ``speed`` [m/s] is
    informational (the acceleration rows use the last applied command)."""
    t0 = time.perf_counter()
    p = ws.params
    N, tau = p.horizon, p.tau
    pose = np.asarray(pose, dtype=float)
    ws.steps += 1
    obstacles = _observe_people(ws, pose, obstacles)
    idle = _advance_phase(ws, pose, obstacles, t0)
    if idle is not None:
        return idle
    idx = ws.waypoint_index
    xi0 = point_p(pose, p.eps)
    ws.heading = float(pose[2])
    ref, u_ref = _reference(ws, pose, xi0, idx)
    ref, u_ref = mguide.steer(ws, pose, obstacles, ref, u_ref)
    if p.lane_leave > 0.0:
        ref, u_ref = mlane.steer(ws, pose, obstacles, ref, u_ref)
    if ws.passing.guide is not None:
        ws.ref_front = None
    terminal = idx == len(ws.waypoints) - 1
    fast = p.footprint == "rectangle" and ws.compiled_rows
    robot, rvel, u_sh = _robot_prediction(ws, xi0, fast)
    geom, skind, sindex = mslots.select_slots(ws, xi0, obstacles)
    st = ws.struct
    act, rows, row_slot, row_step, row_cell = mrows.active_rows(ws, geom.active)
    if fast:
        hp_h, hp_l, hp_inside, n_inside = mrows.compiled_rows(
            ws, geom, skind, robot, rvel, xi0, float(pose[2]), u_sh, st.values, st.u)
        inside_now = n_inside > 0
    else:
        hp = mrows.numpy_rows(ws, geom, skind, robot, rvel, xi0, float(pose[2]), u_sh, act)
        hp_h, hp_l = hp.h, hp.l
        inside_now = bool((hp.inside[:, 0] & geom.active).any())
    speed_rows = _set_speed_rows(ws, pose, obstacles, u_sh, terminal)
    _set_costs(ws, pose, obstacles, xi0, ref, u_ref, u_sh)
    if speed_rows is None and (ws.x_prev is None or ws.y_prev is None):
        speed_rows = cons.speed_rows(p, u_sh, terminal, float(pose[2]), ws.u_last)
    ws.decision = None
    res: QpResult | None = None
    if p.passing_people > 0:
        res = mdecide.decide_passing(ws, speed_rows, obstacles.walls, geom, skind, sindex,
                                     robot, rvel, xi0, float(pose[2]), u_sh, hp_h, hp_l)
    if res is None:
        res = mqp.solve_qp(ws, speed_rows)
        if p.side_rows and p.footprint == "rectangle" and not inside_now:
            res, hp_h, hp_l = _lane_retry(ws, speed_rows, res, (geom, skind, robot, rvel, xi0,
                                          float(pose[2]), u_sh, act), fast, hp_h, hp_l)
    U, status, (s_pos, s_acc, l1) = _read_solution(ws, res, geom.active, inside_now)
    U = _safeguard(ws, pose, obstacles, U, ref, status)
    u0, vw, guard = _command(ws, pose, obstacles, U)
    pred = np.empty((N + 1, 2))
    rk.positions(np.ascontiguousarray(U), xi0, tau, pred)
    hh = hp_h.reshape(-1, 2)[row_cell]  # hp_h[:, 1:] and hp_l[:, 1:] of the active rows
    ll = hp_l.reshape(-1)[row_cell]
    return ControlOutput(
        float(vw[0]), float(vw[1]), u0, pred, status, (time.perf_counter() - t0) * 1e3,
        idx, False, res.solve_ms, res.iters, res.status, ref, hh, ll, row_slot.copy(),
        row_step.copy(), skind, sindex, s_pos, s_acc, l1, inside_now, guard)
