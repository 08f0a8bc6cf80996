"""The MPC's horizon reference from the time-parameterised plan (issue 14, step 2).

The plan's samples become a trajectory of P (re-timed so that P's speed stays within
``V_SHARE`` of its cap); each step the chair's progress is re-synchronised to where it
is (:func:`synchronise`, never running away from a chair held up), each horizon step's
reference leads the previous prediction by at most ``LEAD_STEPS`` (:func:`horizon`;
``FRONT_LEAD_STEPS`` for a candidate passing in front of a walker), and past the
plan's end the final-pose control takes over. Without a plan, ``mpc.reference: line``
gives the straight line from P to the goal, re-anchored every step, at a speed ramped
from and to rest (:func:`pursuit`), instead of the thesis's regulation to a goal
metres away. Details: docs/internals.md "Trajectory reference".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Share of P's speed cap the re-timed reference may use (room for the MPC's corrections).
V_SHARE = 0.98
#: How far ahead of the last progress [s of plan time] the re-synchronisation looks.
SYNC_WINDOW_S = 3.0
#: Steps [tau] by which a horizon step's reference may lead the previous prediction.
LEAD_STEPS = 3
#: Steps [tau] (``LEAD_STEPS`` .. 20) by which the reference of a passing candidate in
#: front of a walker leads the previous prediction (``mpc.decide``): with ``LEAD_STEPS``
#: its plan slows step by step, each step's rows facing the last, slower plan.
FRONT_LEAD_STEPS = 4
#: Acceleration of the line reference's speed ramp up, as a share of ``a_max`` (0 .. 1]:
#: room for the MPC's corrections among the people near the start.
LINE_ACCEL_SHARE = 0.8
#: Deceleration of the line reference's stop at the goal, as a share of ``a_max`` (0 .. 1]
#: (the whole limit is faster in ``circle`` but arrives among walkers at speed; see
#: docs/benchmark.md, "where circle's 16 s go").
LINE_BRAKE_SHARE = 0.8
#: The line reference counts as stalled when P's distance to the goal has not shrunk by
#: ``STALL_PROGRESS_M`` [m] (0.05 .. 1) for ``STALL_S`` [s] (1 .. 10), farther than
#: ``STALL_GOAL_M`` [m] (0 .. 3) from the goal; while stalled its references run ahead
#: of the ramp at its cruise speed (a lead, towards the thesis's regulation to the goal),
#: and the lead shrinks at that speed again once P makes progress.
STALL_PROGRESS_M = 0.3
STALL_S = 1.5
STALL_GOAL_M = 1.0


@dataclass(frozen=True)
class Trajectory:
    """P's reference trajectory (re-timed plan samples)."""

    t: np.ndarray
    """Plan times (q,) [s], increasing."""
    p: np.ndarray
    """P positions (q, 2) [m]."""
    c: np.ndarray
    """C positions (q, 2) [m]."""

    @property
    def duration(self) -> float:
        """Time [s] of the last sample."""
        return float(self.t[-1])


def trajectory_of(samples: np.ndarray, eps: float, v_cap: float) -> Trajectory | None:
    """P's trajectory from ``Plan.samples`` (q, 5) with P's speed at most ``V_SHARE v_cap``
    [m/s]; None for fewer than two samples."""
    s = np.asarray(samples, dtype=float)
    if s.ndim != 2 or s.shape[0] < 2 or s.shape[1] < 4:
        return None
    c = s[:, 1:3]
    h = s[:, 3]
    p = c + eps * np.stack([np.cos(h), np.sin(h)], axis=1)
    dt = np.diff(s[:, 0])
    ds = np.hypot(*np.diff(p, axis=0).T)
    dt = np.maximum(dt, ds / (V_SHARE * v_cap))
    keep = np.concatenate([[True], dt > 1e-9])  # drop repeated samples
    t = np.concatenate([[0.0], np.cumsum(dt)])[keep]
    return Trajectory(t=t, p=p[keep].copy(), c=c[keep].copy())


def pursuit(xi0: np.ndarray, speed0: float, goal: np.ndarray, n: int, tau: float,
            v: float, a: float, a_brake: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """References of P (n + 1, 2) [m] and their velocities (n, 2) [m/s] on the straight
    line from P's position ``xi0`` (2,) to ``goal`` (2,) [m], re-anchored at every step
    (``mpc.reference: line`` without a plan): the speed starts at ``speed0`` [m/s] (the
    reference's own, the first step's speed of the last call: it ramps up at ``a``
    [m/s^2] whatever the chair does, so a chair held up by people keeps the pull of the
    cruise speed ``v`` [m/s]) and brakes at ``a_brake`` [m/s^2] (default ``a``) to rest at
    the goal."""
    d = np.asarray(goal, float) - np.asarray(xi0, float)
    dist = math.hypot(d[0], d[1])
    ref = np.repeat(np.asarray(xi0, float).reshape(1, 2), n + 1, axis=0)
    if dist <= 1e-9:
        return ref, np.zeros((n, 2))
    e = d / dist
    speed = min(max(float(speed0), 0.0), v)
    s = 0.0
    out = np.zeros(n)
    dv = a * tau
    ab = a if a_brake is None else float(a_brake)
    db = ab * tau
    for i in range(n):
        # the fastest speed from which steps slowing by db stop within the rest
        brake = math.sqrt(0.25 * db * db + 2.0 * ab * max(dist - s, 0.0)) - 0.5 * db
        speed = max(min(speed + dv, v, brake, (dist - s) / tau), 0.0)
        out[i] = speed
        s += speed * tau
    ref[1:] += np.cumsum(out)[:, None] * tau * e[None, :]
    return ref, out[:, None] * e[None, :]


@dataclass
class LineState:
    """The line reference's state (``mpc.reference: line`` without a plan)."""

    speed: float = 0.0
    """Speed [m/s] of the reference's first step at the last call."""
    best: float = math.inf
    """P's distance [m] to the goal when it last made ``STALL_PROGRESS_M`` of progress."""
    stalled_s: float = 0.0
    """Time [s] since then."""
    lead: float = 0.0
    """How far [m] the references run ahead of the ramp (a stall's escape)."""
    leg: int = 0
    """The goal (waypoint index) these figures are for."""


def line_reference(state: LineState, xi0: np.ndarray, goal: np.ndarray, n: int, tau: float,
                   v: float, a: float, leg: int = 0, a_brake: float | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """P's reference for one step without a plan: :func:`pursuit` of the line from P
    (``xi0`` (2,) [m]) to ``goal`` (2,) [m], every step's reference ``state.lead`` farther
    along it (at most to the goal). The lead grows at the cruise speed ``v`` [m/s] while
    P is stalled (module constants: people standing across the way, where the line
    re-anchored at P gives no pull past them; a lead of the whole distance is the thesis's
    regulation, whose pull grows with it) and shrinks at ``v`` once P makes progress
    again; a new ``leg`` (the next goal) starts afresh; ``a_brake``: the stop's
    deceleration (``pursuit``). Returns ``pursuit``'s pair."""
    dist = math.dist(xi0, goal)
    if leg != state.leg:
        state.leg, state.best, state.stalled_s, state.lead = leg, math.inf, 0.0, 0.0
    if dist < state.best - STALL_PROGRESS_M or dist <= STALL_GOAL_M:
        state.best, state.stalled_s = dist, 0.0
    else:
        state.stalled_s += tau
    if state.stalled_s >= STALL_S - 1e-9:
        state.lead = min(state.lead + v * tau, dist)
    else:
        state.lead = max(state.lead - v * tau, 0.0)
    ref, u_ref = pursuit(xi0, state.speed, goal, n, tau, v, a, a_brake)
    state.speed = float(np.hypot(*u_ref[0]))
    if state.lead > 0.0 and dist > 1e-9:
        e = (np.asarray(goal, float) - xi0) / dist
        s_i = np.minimum((ref[1:] - xi0) @ e + state.lead, dist)
        ref[1:] = xi0 + s_i[:, None] * e[None, :]
    return ref, u_ref


def _at(tr: Trajectory, times: np.ndarray) -> np.ndarray:
    tt = np.clip(times, tr.t[0], tr.t[-1])
    return np.stack([np.interp(tt, tr.t, tr.p[:, 0]), np.interp(tt, tr.t, tr.p[:, 1])], axis=1)


def synchronise(tr: Trajectory, p_now: np.ndarray, t_last: float, tau: float) -> float:
    """The plan time [s] nearest to P at ``p_now`` (2,) within [t_last - tau, t_last +
    SYNC_WINDOW_S] (segments between samples, exact projection)."""
    lo = int(np.searchsorted(tr.t, t_last - tau, side="right")) - 1
    hi = int(np.searchsorted(tr.t, t_last + SYNC_WINDOW_S, side="right"))
    lo, hi = max(lo, 0), min(max(hi, lo + 2), len(tr.t))
    a, b = tr.p[lo:hi - 1], tr.p[lo + 1:hi]
    if len(a) == 0:
        return float(tr.t[-1])
    e = b - a
    ee = np.maximum(np.einsum("ij,ij->i", e, e), 1e-18)
    u = np.clip(np.einsum("ij,ij->i", p_now - a, e) / ee, 0.0, 1.0)
    q = a + u[:, None] * e
    d = np.hypot(*(q - p_now).T)
    k = int(np.argmin(d))
    t0, t1 = tr.t[lo + k], tr.t[lo + k + 1]
    return float(max(t0 + u[k] * (t1 - t0), t_last - tau, 0.0))


def horizon(tr: Trajectory, t_now: float, n: int, tau: float,
            predicted: np.ndarray | None = None, lead: int = LEAD_STEPS
            ) -> tuple[np.ndarray, np.ndarray]:
    """References of P (n + 1, 2) [m] at ``t_i`` (module docstring; ``t_now + i tau``
    without a previous prediction ``predicted`` (n + 1, 2) [m], else at most ``lead``
    steps ahead of it) and their velocities (n, 2) [m/s] (zero past the plan's end)."""
    times = t_now + tau * np.arange(n + 1)
    if predicted is not None:
        s_i = t_now
        for i in range(1, n + 1):
            s_i = synchronise(tr, predicted[i], s_i, tau)
            times[i] = max(min(times[i], s_i + lead * tau), times[i - 1])
    ref = _at(tr, times)
    vel = np.diff(ref, axis=0) / tau
    return ref, vel


__all__ = ["FRONT_LEAD_STEPS", "LEAD_STEPS", "LINE_ACCEL_SHARE", "LINE_BRAKE_SHARE", "STALL_GOAL_M",
           "STALL_PROGRESS_M", "STALL_S", "SYNC_WINDOW_S", "V_SHARE", "LineState", "Trajectory",
           "horizon", "line_reference", "pursuit", "synchronise", "trajectory_of"]
