"""Leaving a walker's lane at speed, seconds ahead (issue 15, beyond the thesis).

A walker's *lane*: their body swept along the constant-velocity prediction over
``mpc.lane_leave`` seconds, growing by ``GROWTH_MPS``. While the chair's route (head for
P's reference end at cruise speed) enters a lane, a few manoeuvres rolled out with the
unicycle's limits (:func:`rollout`: turn rate within ``|v| / R_MIN_M``, so no turn on the
spot) are scored (:func:`choose`): curve out ``TURNS_DEG`` either side at cruise or
``SLOW_SHARE`` of it, hold the heading (cross ahead), slow to rest, back out. The one
clear of every lane and wall, cheapest in progress and personal space, is P's reference
and fixes the passing sides (as a ``mpc.guide.Guide``), held with hysteresis
(:class:`Lane`; a wait at rest for at most ``WAIT_STEPS``; none between walls,
``mpc.narrow``); the hard rows, the evasion and the guards stay. ``lane_leave: 0`` is
off. Rules: ``docs/internals.md`` (Lane leaving).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from hawheel_core.mpc import evade as mevade
from hawheel_core.mpc import guide as mguide
from hawheel_core.mpc import narrow as mnarrow
from hawheel_core.mpc import workspace as mws
from hawheel_core.params import BODY_RADIUS_M, INTIMATE_M, MpcParams, VehicleParams

#: Growth [m/s] of a walker's body radius along their lane.
GROWTH_MPS = 0.1
#: A motion touches a lane (or a wall) below this clearance [m].
MARGIN_M = 0.05
#: Heading offsets [deg] of the curve-out manoeuvres from the route's direction (each
#: side), and the share of cruise speed of the slower set.
TURNS_DEG = (20.0, 40.0, 65.0, 90.0)
SLOW_SHARE = 0.5
#: The turn rate [rad/s] is at most ``max(W_SPOT, |v| / R_MIN_M)`` (no turn on the
#: spot), changes by at most ``DW_MAX`` [rad/s^2], and steers the heading at ``K_HEAD``
#: [1/s] to its target.
W_SPOT = 0.25
R_MIN_M = 0.6
DW_MAX = 1.5
K_HEAD = 2.0
#: Cost weights: the end's distance to the route's end over the cruise distance [-],
#: and the personal space [1/m^2, mean over the steps] below ``INTIMATE_M``.
GAP_WEIGHT = 4.0
#: Progress cost: 0, the end's distance to the route's end; else minus the progress
#: along the route plus this weight times the lateral offset, both over the cruise
#: distance [-].
LATERAL_WEIGHT = 0.3
#: The held manoeuvre is left only for one cheaper by this [-].
HOLD_COST = 0.1
#: Steps the manoeuvre stays on after the route was last in a lane.
HOLD_STEPS = 5
#: Steps in a row the chair may hold a manoeuvre at rest or reversing (waiting for a
#: walker to pass); then only moving ones are taken until the lane decision ends.
WAIT_STEPS = 10
#: 1: the chosen manoeuvre also fixes the passing sides (as a guide); 0: P's reference only.
SIDES = 1


@dataclass(frozen=True)
class Lane:
    """The held manoeuvre."""

    heading: float
    """Heading target [rad] (world frame)."""
    speed: float
    """Speed target [m/s] (negative: reverse)."""
    until: int
    """Controller step up to which it stays on without a threat."""
    waited: int = 0
    """Steps in a row it has been a manoeuvre at rest or reversing (``WAIT_STEPS``)."""


def rollout(pose: np.ndarray, v0: float, w0: float, heading: np.ndarray, speed: np.ndarray,
            p: MpcParams, vp: VehicleParams, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """C's poses (M, steps+1, 3) and commands (M, steps, 2) (v [m/s], w [rad/s]) from
    ``pose`` (3,) with the last command (``v0``, ``w0``) towards the heading targets
    ``heading`` (M,) [rad] at the speed targets ``speed`` (M,) [m/s]: v changes by
    ``a_max tau`` a step, w by ``DW_MAX tau`` within ``max(W_SPOT, |v| / R_MIN_M)`` and
    ``w_max`` (module docstring), exact arcs."""
    M, tau = len(heading), p.tau
    x = np.full(M, float(pose[0]))
    y = np.full(M, float(pose[1]))
    th = np.full(M, float(pose[2]))
    v, w = np.full(M, float(v0)), np.full(M, float(w0))
    poses, cmd = np.empty((M, steps + 1, 3)), np.empty((M, steps, 2))
    poses[:, 0] = pose[:3]
    dv, dw = p.a_max * tau, DW_MAX * tau
    for k in range(steps):
        v = v + np.clip(speed - v, -dv, dv)
        w_lim = np.minimum(vp.w_max, np.maximum(W_SPOT, np.abs(v) / R_MIN_M))
        err = np.angle(np.exp(1j * (heading - th)))
        w = np.clip(np.clip(K_HEAD * err, w - dw, w + dw), -w_lim, w_lim)
        dth = w * tau
        chord = v * tau * np.sinc(dth / (2.0 * math.pi))
        mid = th + 0.5 * dth
        x, y, th = x + chord * np.cos(mid), y + chord * np.sin(mid), th + dth
        poses[:, k + 1, 0], poses[:, k + 1, 1], poses[:, k + 1, 2] = x, y, th
        cmd[:, k, 0], cmd[:, k, 1] = v, w
    return poses, cmd


def manoeuvres(p: MpcParams, pose: np.ndarray, goal: np.ndarray, held: Lane | None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Heading (M,) [rad] and speed (M,) [m/s] targets: the route (index 0: towards
    ``goal`` (2,) at cruise speed), the curve-outs either side, the heading held, slow
    to rest, back out, and the ``held`` manoeuvre last (module docstring)."""
    cruise = mws.speed_cap(p)
    route = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
    th = float(pose[2])
    hd, sp = [route], [cruise]
    for share in (1.0, SLOW_SHARE) if SLOW_SHARE > 0.0 else (1.0,):
        for deg in TURNS_DEG:
            for sign in (1.0, -1.0):
                hd.append(route + sign * math.radians(deg))
                sp.append(share * cruise)
        hd.append(th)
        sp.append(share * cruise)
    hd += [th, th]
    sp += [0.0, -p.reverse_speed]
    if held is not None:
        hd.append(held.heading)
        sp.append(held.speed)
    return np.array(hd), np.array(sp)


def _progress_cost(p_end: np.ndarray, p0: np.ndarray, goal: np.ndarray, reach: float
                   ) -> np.ndarray:
    """Progress cost (M,) [-] of P's end points ``p_end`` (M, 2) from ``p0`` (2,) towards
    the route's end ``goal`` (2,), over the cruise distance ``reach`` [m]
    (``LATERAL_WEIGHT``)."""
    if LATERAL_WEIGHT <= 0.0:
        return np.hypot(*(p_end - goal).T) / max(reach, 1e-9)
    e = goal - p0
    e = e / max(math.hypot(e[0], e[1]), 1e-9)
    d = p_end - p0
    along, side = d @ e, np.abs(d[:, 0] * e[1] - d[:, 1] * e[0])
    return (LATERAL_WEIGHT * side - along) / max(reach, 1e-9)


def choose(clear: np.ndarray, walls: np.ndarray, p_end: np.ndarray, p0: np.ndarray,
           goal: np.ndarray, reach: float, held: int | None) -> tuple[int, int]:
    """The manoeuvre to take and its steps to the first touch (K: none) from the
    clearances to the lanes ``clear`` (M, K) and walls ``walls`` (M, K) [m], P's end
    points ``p_end`` (M, 2) from ``p0`` (2,), the route's end ``goal`` (2,) and the cruise distance
    ``reach`` [m] (module docstring); ``held``: the held one's index."""
    M, K = clear.shape
    bad = np.minimum(clear, walls)[:, 1:] < MARGIN_M
    k_c = np.where(bad.any(axis=1), np.argmax(bad, axis=1) + 1, K)
    top = int(k_c.max())
    cand = np.flatnonzero(k_c == top)
    cost = _progress_cost(p_end[cand], p0, goal, reach) + GAP_WEIGHT * np.mean(
        np.maximum(INTIMATE_M - clear[cand, 1:], 0.0) ** 2, axis=1)
    i = int(cand[np.argmin(cost)])
    if (held is not None and held in cand.tolist()
            and cost[cand.tolist().index(held)] <= cost.min() + HOLD_COST):
        i = held
    return i, top


def _people(pose: np.ndarray, ped_pos: np.ndarray, ped_vel: np.ndarray, reach: float,
            t: float) -> tuple[np.ndarray, np.ndarray]:
    """The people (finite) who can come within ``reach`` [m] of C within ``t`` [s]."""
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    ok = np.isfinite(pp).all(axis=1) & np.isfinite(pv).all(axis=1)
    d = np.hypot(pp[:, 0] - pose[0], pp[:, 1] - pose[1]) - np.hypot(pv[:, 0], pv[:, 1]) * t
    keep = ok & (d <= reach + BODY_RADIUS_M + GROWTH_MPS * t)
    return pp[keep], pv[keep]


def steer(ws: mws.ControllerWorkspace, pose: np.ndarray, obs, ref: np.ndarray,
          u_ref: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """P's reference for this step (module docstring): the held or newly chosen
    manoeuvre's (N+1, 2) and velocity (N, 2), also ``ws.passing.guide``, while the route
    enters a walker's lane (and ``HOLD_STEPS`` after); else ``ref``, ``u_ref`` as they
    are."""
    p, vp, state = ws.params, ws.vehicle, ws.passing
    held: Lane | None = state.lane
    K = int(math.ceil(p.lane_leave / p.tau - 1e-9))
    T = K * p.tau
    cruise = mws.speed_cap(p)
    reach = vp.circumradius + cruise * T
    pp, pv = _people(pose, obs.ped_pos, obs.ped_vel, reach, T)
    segs = mws.wall_segments(ws, obs.walls)
    xi0 = np.asarray(pose[:2], float) + p.eps * np.array([math.cos(pose[2]), math.sin(pose[2])])
    if not len(pp) or mnarrow.between_walls(xi0, segs, p.narrow_passage):
        # (between walls, a corridor or a door, there is no lane to leave)
        state.lane = None
        return ref, u_ref
    goal = np.asarray(ref if np.ndim(ref) == 1 else ref[-1], float)
    hd, sp = manoeuvres(p, pose, goal, held)
    poses, cmd = rollout(pose, ws.v_last, ws.w_last, hd, sp, p, vp, K)
    body = BODY_RADIUS_M + GROWTH_MPS * p.tau * np.arange(K + 1)
    pts = mevade.wall_points(segs, np.asarray(pose[:2], float),
                             reach + mevade.WALL_STEP_M)
    people, walls, _ = mevade.clearance_of(
        poses, vp, mevade.predicted_centres(pp, pv, p.tau, K + 1), body, p.tau, pts,
        python=False)
    route_bad = bool((people[0, 1:] < MARGIN_M).any())  # a lane (walls: the QP's rows)
    if route_bad:
        until = ws.steps + HOLD_STEPS
    elif held is not None and ws.steps <= held.until:
        until = held.until
    else:
        state.lane = None
        return ref, u_ref
    p_end = poses[:, -1, :2] + p.eps * np.stack(
        [np.cos(poses[:, -1, 2]), np.sin(poses[:, -1, 2])], axis=1)
    waited = 0 if held is None else held.waited
    if waited >= WAIT_STEPS:  # waited long enough: only moving manoeuvres
        people = np.where((sp > 0.0)[:, None], people, -np.inf)
    i, k_c = choose(people, walls, p_end, xi0, goal, cruise * T,
                    len(hd) - 1 if held is not None else None)
    if k_c <= K or i == 0:  # no manoeuvre keeps clear, or the route is best: as it is
        # (a wait that ran out stays counted until the route is clear)
        state.lane = replace(held, until=until) if waited >= WAIT_STEPS else None
        return ref, u_ref
    state.lane = Lane(float(hd[i]), float(sp[i]), until, waited + 1 if sp[i] <= 0.0 else 0)
    N = p.horizon
    q = poses[i, np.minimum(np.arange(N + 1), K)]
    p_ref = q[:, :2] + p.eps * np.stack([np.cos(q[:, 2]), np.sin(q[:, 2])], axis=1)
    g = mguide.Guide(q, p_ref, np.diff(p_ref, axis=0) / p.tau, True, 0, cmd[i, :N])
    if SIDES:
        state.guide = g
    return g.p_ref, g.u_ref


__all__ = ["Lane", "choose", "manoeuvres", "rollout", "steer"]
