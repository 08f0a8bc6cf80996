"""Compiled rollouts and footprint clearances of the evasion (``mpc.evade``, issue 15).

The same arithmetic, operation for operation, as ``evade.rollout`` and
``evade.clearance`` (their numpy references; tested equal bit for bit): P's velocity
moves towards the target by at most ``dv`` per axis and step, is capped at ``v_max``,
turned into (v, w) by ``T(theta)^-1`` and saturated as ``vehicle.saturate_command``
does, then C moves on the exact arc. The clearance is the footprint rectangle's
distance to each person's predicted body (its circumdisc bound beyond ``far``) and
to the wall points. People are given as predicted centres over the horizon, so any
prediction (not only constant velocity) can be checked. Named tuples:
:class:`Motion`, :class:`Footprint` (per controller), :class:`Bodies` (per step),
:class:`RolloutBuf`, :class:`ClearBuf` (outputs).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types

from hawheel_core.jit import entry_point, njit


class Motion(NamedTuple):
    """The loop's motion and the chair's limits (constant per controller)."""

    tau: float
    """Control period [s]."""
    eps: float
    """Distance of P ahead of C [m]."""
    dv: float
    """Largest change of P's velocity per step and axis [m/s]."""
    v_max: float
    """Cap on P's speed [m/s]."""
    reverse_speed: float
    """Largest backward speed [m/s]."""
    w_max: float
    """Largest turn rate [rad/s]."""
    half_track: float
    """Half the wheel track [m]."""
    wheel_radius: float
    """[m]."""
    wheel_speed_max: float
    """Largest wheel speed [rad/s]."""


class Footprint(NamedTuple):
    """The footprint rectangle about C (constant per controller)."""

    half_l: float
    """Half-length [m]."""
    half_w: float
    """Half-width [m]."""
    offset: float
    """Centre ahead of C [m]."""
    circumradius: float
    """Radius [m] of the smallest disc about C containing it."""
    far: float
    """Clearance [m] of the circumdisc bound beyond which it stands for the rectangle."""


class Bodies(NamedTuple):
    """What the check sees at one step."""

    centre: np.ndarray
    """(P, K, 2) [m] people's predicted centres at horizon steps 0..K-1."""
    radius: np.ndarray
    """(K,) [m] their body radius at each step (uncertainty growth included)."""
    wall: np.ndarray
    """(W, 2) [m] wall points."""


class GuardLimits(NamedTuple):
    """The braking guard's look-ahead and limits (``evade.guard``)."""

    steps: float
    """Look-ahead [steps] (a whole number)."""
    reach: float
    """People farther [m] (less their speed times the look-ahead) are left out."""
    decel: float
    """Braking deceleration [m/s^2]."""
    radius: float
    """People's body radius [m]."""
    gap: float
    """Clearance [m] under which a contact counts."""
    fault_speed: float
    """Closing speed [m/s] above which the chair drives into them."""


class FaultLimits(NamedTuple):
    """The fault guard's look-ahead and limits for one command (``evade.fault_guard``)."""

    reach: float
    """People farther [m] (less their speed times ``horizon``) are left out."""
    horizon: float
    """Look-ahead [s]."""
    radius: float
    """People's body radius [m] (with the look-ahead's growth)."""
    limit: float
    """Closing speed [m/s] above which a command drives into a person."""
    low: float
    """Forward speed [m/s] the speed scalings go towards."""
    eps: float
    """Weight [m] of the turn rate's change in the nearest command."""
    w_max: float
    """Largest turn rate [rad/s]."""


class FaultScales(NamedTuple):
    """The fault guard's replacement commands (``evade.FAULT_*_SCALES``, ``FAULT_TURNS``)."""

    v: np.ndarray
    """(a,) speed scalings [-] from ``low`` (0) to the request (1)."""
    w: np.ndarray
    """(b,) turn-rate scalings [-] of the request."""
    turns: np.ndarray
    """(c,) turn rates [w_max] that turn the footprint away."""


class RolloutBuf(NamedTuple):
    """Rollout outputs (M samples, N steps)."""

    u: np.ndarray
    """(M, N, 2) P's applied velocities [m/s]."""
    pose: np.ndarray
    """(M, N+1, 3) poses of C: x, y [m], heading [rad] (unwrapped)."""
    speed: np.ndarray
    """(M, N) forward speeds [m/s]."""


class ClearBuf(NamedTuple):
    """Clearance outputs (M samples, K instants)."""

    people: np.ndarray
    """(M, K) [m] to the nearest predicted body (inf without people)."""
    walls: np.ndarray
    """(M, K) [m] to the nearest wall point (inf without any)."""
    closing: np.ndarray
    """(M, K) [m/s] the chair's closing speed on that person over the step before."""


# Explicit signatures (C-contiguous float64 arrays), so the callers can use the compiled
# entries below (``jit.entry_point``: no argument typing a call).
_f1, _f2, _f3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
MOTION_T = types.NamedUniTuple(types.float64, 9, Motion)
FOOTPRINT_T = types.NamedUniTuple(types.float64, 5, Footprint)
BODIES_T = types.NamedTuple((_f3, _f1, _f2), Bodies)
ROLLOUT_T = types.NamedTuple((_f3, _f3, _f2), RolloutBuf)
CLEAR_T = types.NamedUniTuple(_f2, 3, ClearBuf)
ROLLOUT_SIG = types.void(_f1, _f1, _f3, MOTION_T, ROLLOUT_T)
SHAPED_SIG = types.void(_f3, _f1, _f1, types.float64, types.float64, _f3)
CLEARANCE_SIG = types.void(_f3, types.float64, FOOTPRINT_T, BODIES_T, CLEAR_T)
GUARD_T = types.NamedUniTuple(types.float64, 6, GuardLimits)
GUARD_SIG = types.int64(_f1, _f1, _f2, MOTION_T, FOOTPRINT_T, _f2, _f2, GUARD_T, _f2)
FAULT_T = types.NamedUniTuple(types.float64, 7, FaultLimits)
SCALES_T = types.NamedUniTuple(_f1, 3, FaultScales)
FAULT_SIG = types.int64(_f1, _f1, FOOTPRINT_T, types.float64, _f2, _f2, FAULT_T, SCALES_T,
                        types.int64, types.int64, _f1)
CONTACTS_SIG = types.void(_f1, _f1, _f1, FOOTPRINT_T, types.float64, _f2, _f2, types.float64,
                          types.int64, types.int64, _f1, types.int64[::1])


@njit
def _sinc(x: float) -> float:
    """numpy's ``sinc``: sin(pi x) / (pi x), with numpy's guard at 0."""
    y = math.pi * x
    if y == 0.0:
        y = 2.220446049250313e-16
    return math.sin(y) / y


@njit(ROLLOUT_SIG)
def rollout(pose0: np.ndarray, u_last: np.ndarray, target: np.ndarray, mo: Motion,
            out: RolloutBuf) -> None:
    """Roll the chair out from ``pose0`` (3,) with P's last velocity ``u_last`` (2,)
    towards the per-step targets ``target`` (M, N, 2) [m/s] into ``out``."""
    M, N = target.shape[0], target.shape[1]
    for m in range(M):
        x, y, th = pose0[0], pose0[1], pose0[2]
        u0, u1 = u_last[0], u_last[1]
        out.pose[m, 0, 0], out.pose[m, 0, 1], out.pose[m, 0, 2] = x, y, th
        for k in range(N):
            u0 = u0 + min(max(target[m, k, 0] - u0, -mo.dv), mo.dv)
            u1 = u1 + min(max(target[m, k, 1] - u1, -mo.dv), mo.dv)
            sp = math.hypot(u0, u1)
            f = min(1.0, mo.v_max / max(sp, 1e-12))
            u0 *= f
            u1 *= f
            c, s = math.cos(th), math.sin(th)
            v = max(c * u0 + s * u1, -mo.reverse_speed)
            w = (-s * u0 + c * u1) / mo.eps
            k_sat = min(1.0, mo.w_max / max(abs(w), 1e-12))
            wheel = (abs(v) + abs(w) * mo.half_track) / mo.wheel_radius
            k_sat = min(k_sat, mo.wheel_speed_max / max(wheel, 1e-12))
            v, w = v * k_sat, w * k_sat
            u0 = c * v - mo.eps * s * w
            u1 = s * v + mo.eps * c * w
            out.u[m, k, 0], out.u[m, k, 1], out.speed[m, k] = u0, u1, v
            dth = w * mo.tau
            chord = v * mo.tau * _sinc(dth / (2.0 * math.pi))
            mid = th + 0.5 * dth
            x, y, th = x + chord * math.cos(mid), y + chord * math.sin(mid), th + dth
            out.pose[m, k + 1, 0], out.pose[m, k + 1, 1], out.pose[m, k + 1, 2] = x, y, th


@njit(SHAPED_SIG)
def shaped_targets(target: np.ndarray, u_last: np.ndarray, a_last: np.ndarray, dv: float,
                   da: float, out: np.ndarray) -> None:
    """``evade.shaped_targets`` into ``out`` (M, N, 2): each axis of each sample
    approaches its targets with its change per step moving by at most ``da``."""
    M, N = target.shape[0], target.shape[1]
    for m in range(M):
        for ax in range(2):
            u = u_last[ax]
            a = min(max(a_last[ax], -dv), dv)
            for k in range(N):
                e = target[m, k, ax] - u
                sg = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
                want = sg * 0.5 * (math.sqrt(da * da + 8.0 * da * abs(e)) - da)
                want = min(max(want, -dv), dv)
                if abs(e) <= abs(want):
                    want = e
                a = a + min(max(want - a, -da), da)
                u = u + a
                out[m, k, ax] = u


@njit
def rect_distance(x: float, y: float, c: float, s: float, px: float, py: float,
                  fp: Footprint) -> float:
    """Distance [m] from the point (px, py) to the footprint at the pose (x, y) with
    heading cosine and sine ``c``, ``s``."""
    dx, dy = px - x, py - y
    lx = c * dx + s * dy - fp.offset
    ly = -s * dx + c * dy
    return math.hypot(max(abs(lx) - fp.half_l, 0.0), max(abs(ly) - fp.half_w, 0.0))


@njit(CLEARANCE_SIG)
def clearance(pose: np.ndarray, tau: float, fp: Footprint, bo: Bodies, out: ClearBuf
              ) -> None:
    """Footprint clearances at the poses ``pose`` (M, K, 3) into ``out``
    (``evade.clearance``): the nearest body (first on ties), the chair's closing speed
    on it from the pose of step k-1 (0 at step 0), the nearest wall point."""
    M, K = pose.shape[0], pose.shape[1]
    P, W = bo.centre.shape[0], bo.wall.shape[0]
    d0 = np.empty(W)
    for m in range(M):
        xo, yo = pose[m, 0, 0], pose[m, 0, 1]
        ordered = True  # wall points by distance from the first pose: stop early
        for q in range(W):
            d0[q] = math.hypot(bo.wall[q, 0] - xo, bo.wall[q, 1] - yo)
            if q and d0[q] < d0[q - 1]:
                ordered = False
        for k in range(K):
            x, y, th = pose[m, k, 0], pose[m, k, 1], pose[m, k, 2]
            c, s = math.cos(th), math.sin(th)
            out.people[m, k] = np.inf
            out.closing[m, k] = 0.0
            if P:
                body = bo.radius[k]
                best, j = np.inf, 0
                for q in range(P):
                    cx, cy = bo.centre[q, k, 0], bo.centre[q, k, 1]
                    # |q - C| - circumradius - body bounds d from below (a 1 nm cushion
                    # against rounding): a body that cannot be nearer is skipped
                    lb = best + (fp.circumradius + body) + 1e-9
                    if q and lb > 0.0 and (cx - x) * (cx - x) + (cy - y) * (cy - y) > lb * lb:
                        continue
                    d = math.hypot(cx - x, cy - y) - (fp.circumradius + body)
                    if d < fp.far:
                        d = rect_distance(x, y, c, s, cx, cy, fp) - body
                    if d < best or q == 0:
                        best, j = d, q
                kp = k - 1 if k > 0 else 0
                tp = pose[m, kp, 2]
                dp = rect_distance(pose[m, kp, 0], pose[m, kp, 1], math.cos(tp), math.sin(tp),
                                   bo.centre[j, k, 0], bo.centre[j, k, 1], fp) - body
                out.people[m, k] = best
                out.closing[m, k] = (dp - best) / tau
            wbest = np.inf
            r = math.hypot(x - xo, y - yo)
            for q in range(W):
                # |q - C| - circumradius bounds the distance from below (a 1 nm cushion
                # against rounding), and |q - C| >= d0 - r: skip the points that cannot
                # be nearer, and once ordered ones cannot, all later ones
                lb = wbest + fp.circumradius + 1e-9
                if ordered and d0[q] - r > lb:
                    break
                dx, dy = bo.wall[q, 0] - x, bo.wall[q, 1] - y
                if dx * dx + dy * dy > lb * lb:
                    continue
                wbest = min(wbest, rect_distance(x, y, c, s, bo.wall[q, 0], bo.wall[q, 1], fp))
            out.walls[m, k] = wbest


@njit(CONTACTS_SIG)
def first_contacts(pose: np.ndarray, v: np.ndarray, w: np.ndarray, fp: Footprint, tau: float,
                   pp: np.ndarray, pv: np.ndarray, radius: float, steps: int, samples: int,
                   closing: np.ndarray, first: np.ndarray) -> None:
    """``evade._first_contacts`` into ``closing`` (C,) [m/s] and ``first`` (C,): each
    command (v, w) held from ``pose`` (3,) for ``steps`` steps sampled ``samples`` times
    a step; the first sample at which the footprint touches a body (``radius``), and the
    largest of the chair's closing speeds on each person touched, at their own first
    touching sample (-inf and ``steps samples + 1``: none)."""
    n = steps * samples
    P = pp.shape[0]
    seen = np.zeros(P, dtype=np.bool_)
    for c in range(v.shape[0]):
        closing[c] = -np.inf
        first[c] = n + 1
        vc, wc = v[c], w[c]
        seen[:] = False
        left = P
        for k in range(n):
            t = tau * float(k + 1) / samples
            dth = wc * t
            chord = vc * t * _sinc(dth / (2.0 * math.pi))
            mid = pose[2] + 0.5 * dth
            x = pose[0] + chord * math.cos(mid)
            y = pose[1] + chord * math.sin(mid)
            th = pose[2] + dth
            cs, sn = math.cos(th), math.sin(th)
            for j in range(P):
                if seen[j]:
                    continue
                dx = (pp[j, 0] + t * pv[j, 0]) - x
                dy = (pp[j, 1] + t * pv[j, 1]) - y
                lx = cs * dx + sn * dy - fp.offset
                ly = -sn * dx + cs * dy
                qx = min(max(lx, -fp.half_l), fp.half_l)
                qy = min(max(ly, -fp.half_w), fp.half_w)
                if math.hypot(lx - qx, ly - qy) - radius < 0.0:
                    ex, ey = lx - qx, ly - qy
                    if math.hypot(ex, ey) < 1e-9:  # the centre inside: the line from C
                        ex, ey = lx + fp.offset, ly
                    norm = max(math.hypot(ex, ey), 1e-12)
                    rx, ry = qx + fp.offset, qy
                    closing[c] = max(closing[c], (vc * ex + wc * (-ry * ex + rx * ey)) / norm)
                    first[c] = min(first[c], k)
                    seen[j] = True
                    left -= 1
            if left == 0:
                break


@njit(GUARD_SIG)
def guard_brake(pose0: np.ndarray, u_last: np.ndarray, u_plan: np.ndarray, mo: Motion,
                fp: Footprint, pp: np.ndarray, pv: np.ndarray, lim: GuardLimits,
                u_out: np.ndarray) -> int:
    """``evade.guard``: the people (``pp``, ``pv`` (m, 2); non-finite ones left out) who
    can come near over ``lim.steps`` steps, the plan's first inputs ``u_plan`` (N, 2) and
    braking at ``lim.decel`` rolled out (:func:`rollout`) and their clearances to those
    people at constant velocity; 1 and the braking inputs (N, 2) in ``u_out`` when the plan
    comes within ``lim.gap`` closing faster than ``lim.fault_speed`` and braking closes on
    them less, else 0 (the plan stands)."""
    m, N = pp.shape[0], u_plan.shape[0]
    steps = int(lim.steps)
    near = np.empty(m, dtype=np.int64)
    P = 0
    for q in range(m):
        if not (math.isfinite(pp[q, 0]) and math.isfinite(pp[q, 1])
                and math.isfinite(pv[q, 0]) and math.isfinite(pv[q, 1])):
            continue
        d = (math.hypot(pp[q, 0] - pose0[0], pp[q, 1] - pose0[1])
             - math.hypot(pv[q, 0], pv[q, 1]) * steps * mo.tau)
        if d <= lim.reach:
            near[P] = q
            P += 1
    if P == 0:
        return 0
    sp = math.hypot(u_last[0], u_last[1])
    brake = np.empty((N, 2))
    for i in range(N):
        mag = max(sp - lim.decel * mo.tau * float(i + 1), 0.0)
        brake[i, 0] = (mag / max(sp, 1e-12)) * u_last[0]
        brake[i, 1] = (mag / max(sp, 1e-12)) * u_last[1]
    n = min(steps, N)
    target = np.empty((2, n, 2))
    target[0] = u_plan[:n]
    target[1] = brake[:n]
    ro = RolloutBuf(np.empty((2, n, 2)), np.empty((2, n + 1, 3)), np.empty((2, n)))
    rollout(pose0, u_last, target, mo, ro)
    K = n + 1
    centres = np.empty((P, K, 2))
    for j in range(P):
        q = near[j]
        for k in range(K):
            t = mo.tau * float(k)
            centres[j, k, 0] = pp[q, 0] + t * pv[q, 0]
            centres[j, k, 1] = pp[q, 1] + t * pv[q, 1]
    out = ClearBuf(np.empty((2, K)), np.empty((2, K)), np.empty((2, K)))
    clearance(ro.pose, mo.tau, fp, Bodies(centres, np.full(K, lim.radius), np.empty((0, 2))),
              out)
    first = 0
    for k in range(1, K):
        if out.people[0, k] < lim.gap and out.closing[0, k] > lim.fault_speed:
            first = k
            break
    if first == 0:
        return 0
    plan_max, brake_max = -np.inf, -np.inf
    for k in range(1, first + 1):
        plan_max = max(plan_max, out.closing[0, k])
        brake_max = max(brake_max, out.closing[1, k])
    if brake_max >= plan_max:
        return 0
    u_out[:n] = ro.u[1]
    u_out[n:] = brake[n:]
    return 1

@njit
def _nan_to_num(x: float) -> float:
    """numpy's ``nan_to_num`` of one float: NaN 0, infinities the largest finite ones."""
    if math.isnan(x):
        return 0.0
    if math.isinf(x):
        return 1.7976931348623157e308 if x > 0.0 else -1.7976931348623157e308
    return x


@njit
def _nearest_good(v: np.ndarray, w: np.ndarray, closing: np.ndarray, lo: int, hi: int,
                  cmd: np.ndarray, lim: FaultLimits) -> int:
    """Among the commands ``lo:hi`` that close at most ``lim.limit``, the nearest to the
    request ``cmd`` (speed first, then ``eps`` times the turn rate; first on ties), or -1."""
    best, i = np.inf, -1
    for k in range(lo, hi):
        if closing[k] <= lim.limit:
            cost = abs(v[k] - cmd[0]) + lim.eps * abs(w[k] - cmd[1])
            if i < 0 or cost < best:
                best, i = cost, k
    return i


@njit(FAULT_SIG)
def fault_command(pose: np.ndarray, cmd: np.ndarray, fp: Footprint, tau: float,
                  ped_pos: np.ndarray, ped_vel: np.ndarray, lim: FaultLimits,
                  sc: FaultScales, steps: int, samples: int, out: np.ndarray) -> int:
    """``evade.fault_guard`` for the command ``cmd`` (2,) (v, w): the people (``ped_pos``
    finite, ``ped_vel`` through ``nan_to_num``) within ``lim.reach``, the request's first
    contact (:func:`first_contacts`); 0 when it stands, else 1 and the replacement (v, w)
    in ``out`` (2,): the nearest of the scaled-down commands that does not drive into
    anyone, else of the turning ones, else the one closing slowest."""
    m = ped_pos.shape[0]
    keep = np.empty(m, dtype=np.int64)
    P = 0
    for q in range(m):
        if not (math.isfinite(ped_pos[q, 0]) and math.isfinite(ped_pos[q, 1])):
            continue
        vx, vy = _nan_to_num(ped_vel[q, 0]), _nan_to_num(ped_vel[q, 1])
        d = (math.hypot(ped_pos[q, 0] - pose[0], ped_pos[q, 1] - pose[1])
             - math.hypot(vx, vy) * lim.horizon)
        if d <= lim.reach:
            keep[P] = q
            P += 1
    if P == 0:
        return 0
    pp, pv = np.empty((P, 2)), np.empty((P, 2))
    for j in range(P):
        q = keep[j]
        pp[j, 0], pp[j, 1] = ped_pos[q, 0], ped_pos[q, 1]
        pv[j, 0], pv[j, 1] = _nan_to_num(ped_vel[q, 0]), _nan_to_num(ped_vel[q, 1])
    one, first = np.empty(1), np.empty(1, dtype=np.int64)
    first_contacts(pose, cmd[:1].copy(), cmd[1:].copy(), fp, tau, pp, pv, lim.radius, steps,
                   samples, one, first)
    if one[0] <= lim.limit:
        return 0
    v, w = cmd[0], cmd[1]
    na, nb, nc = sc.v.shape[0], sc.w.shape[0], sc.turns.shape[0]
    n_less = na * nb
    cv, cw = np.empty(n_less + na * nc), np.empty(n_less + na * nc)
    k = 0
    for a in range(na):
        for b in range(nb):
            cv[k], cw[k] = lim.low + sc.v[a] * (v - lim.low), w * sc.w[b]
            k += 1
    for a in range(na):
        for b in range(nc):
            cv[k], cw[k] = lim.low + sc.v[a] * (v - lim.low), lim.w_max * sc.turns[b]
            k += 1
    closing, first = np.empty(k), np.empty(k, dtype=np.int64)
    first_contacts(pose, cv, cw, fp, tau, pp, pv, lim.radius, steps, samples, closing, first)
    i = _nearest_good(cv, cw, closing, 0, n_less, cmd, lim)
    if i < 0:
        i = _nearest_good(cv, cw, closing, n_less, k, cmd, lim)
    if i < 0:
        i = 0
        for j in range(1, k):
            if closing[j] < closing[i]:
                i = j
    out[0], out[1] = cv[i], cw[i]
    return 1


#: The kernels (``evade.rollout_and_clearance(..., python=True)`` runs their ``py_func``).
KERNELS = ("_sinc", "rect_distance", "rollout", "clearance", "first_contacts")

#: Compiled entries (``jit.entry_point``: no argument typing; the callers in ``mpc.evade``
#: pass exactly the signatures' types).
rollout_entry = entry_point(rollout)
shaped_targets_entry = entry_point(shaped_targets)
clearance_entry = entry_point(clearance)
first_contacts_entry = entry_point(first_contacts)
guard_brake_entry = entry_point(guard_brake)
fault_command_entry = entry_point(fault_command)
