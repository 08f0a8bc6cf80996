"""The MPC's horizon reference from the time-parameterised plan (issue 14, step 2).

The global plan's dense samples (``Plan.samples``: t, x, y, heading, speed of C) become
a trajectory of the point P the MPC regulates, ``P(t) = C(t) + eps (cos h, sin h)``,
re-timed so that P's speed stays within ``V_SHARE`` of its cap (``v_max``, or the
apothem ``v_max cos(pi / n)`` of the speed polygon; ``P``'s speed
``sqrt(v^2 + eps^2 w^2)`` exceeds the plan's C speed in turns): a sample interval is
stretched to ``|dP| / (V_SHARE v_cap)`` where it is shorter.

Each step, the chair's progress ``t*`` is re-synchronised to where it actually is:
the plan time whose P point is nearest to the chair's P, searched forward from the
last progress over ``SYNC_WINDOW_S`` (never backwards by more than one step, so a
loop or a crossing of the path cannot make it jump). A chair held up by a pedestrian
keeps its ``t*``: the reference does not run away, nor does the chair cut corners to
catch up. Within the horizon the same holds: step i's reference time is
``t_i = min(t* + i tau, s_i + LEAD_STEPS tau)`` with ``s_i`` the progress of the
previous solution's prediction at step i (shifted one step), so the reference leads
what the MPC last found feasible by at most ``LEAD_STEPS`` steps (a pedestrian that
holds the chair up holds its reference up too, instead of making braking expensive).
The references are the plan's P at ``t_i`` (i = 0..N) and the velocities
``(P(t_{i+1}) - P(t_i)) / tau`` (the feed-forward of the input cost); past the end
of the plan they stay at the final point with zero velocity, where the final-pose
control (``pose.py``) takes over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Share of P's speed cap the re-timed reference may use (room for the MPC's corrections).
V_SHARE = 0.98
#: How far ahead of the last progress [s of plan time] the re-synchronisation looks.
SYNC_WINDOW_S = 3.0
#: Steps [tau] by which a horizon step's reference may lead the previous prediction.
LEAD_STEPS = 3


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
            predicted: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """References of P (n + 1, 2) [m] at ``t_i`` (module docstring; ``t_now + i tau``
    without a previous prediction ``predicted`` (n + 1, 2) [m]) and their velocities
    (n, 2) [m/s] (zero past the plan's end)."""
    times = t_now + tau * np.arange(n + 1)
    if predicted is not None:
        s_i = t_now
        for i in range(1, n + 1):
            s_i = synchronise(tr, predicted[i], s_i, tau)
            times[i] = max(min(times[i], s_i + LEAD_STEPS * tau), times[i - 1])
    ref = _at(tr, times)
    vel = np.diff(ref, axis=0) / tau
    return ref, vel


__all__ = ["LEAD_STEPS", "SYNC_WINDOW_S", "V_SHARE", "Trajectory", "horizon", "synchronise",
           "trajectory_of"]
