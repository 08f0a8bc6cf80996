"""A cost on the change of C's turn rate over the horizon (issue 15, beyond the thesis).

The feedback linearisation (thesis 3.1.2) gives C's turn rate from P's velocity at the
heading: ``w = n(theta)' u / eps``, ``n = (-sin theta, cos theta)``, linear in u for a
given heading. A turn rate that swings while P's velocity is smooth moves C's planar
acceleration by ``v dw/dt`` across the heading: C's jerk that P's own jerk term cannot
see (docs/benchmark.md, jerk14). With the headings ``theta(k)`` and forward speeds
``v(k)`` predicted from the previous plan (re-linearised every step) the cost
``w_t sum_k (max(|v(k)|, V_MIN) (w(k) - w(k-1)) / tau)^2``, ``w(-1)`` the executed turn
rate, is quadratic in the QP's inputs: a Hessian part ``2 w_t D'D`` (``D`` (N, 2N),
:func:`rate_rows` scaled by the speeds) that changes with the headings, and a gradient
part from ``w(-1)`` (``mpc.turn_rate_weight``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from hawheel_core.mpc.footprint import predicted_headings
from hawheel_core.mpc.problem import difference_matrices, difference_offsets
from hawheel_core.mpc.reach import reach_times
from hawheel_core.params import MpcParams

#: Speed floor [m/s] of the cost's scale: a chair turning on the spot still pays a little.
V_MIN = 0.05
#: With ``mpc.horizon_jerk_fade``, C's jerk cost is off below this forward speed [m/s] of
#: C: a chair at rest has no ride to smooth, and the cost would hold it to the turn it is
#: in (into a wall the sweep guard then stops it at). Off, not faded: a share that follows
#: the speed step by step lets a slow chair wiggle among people who stand.
FADE_MPS = 0.2


def rate_rows(headings: np.ndarray, eps: float, tau: float) -> np.ndarray:
    """``D`` (N, 2N): row k of ``D U`` is ``(w(k) - w(k-1)) / tau`` [rad/s^2] with
    ``w(k) = n(headings[k])' u(k) / eps`` and ``w(-1) = 0`` (the executed turn rate
    enters through :func:`rate_offset`); ``headings`` (N,) [rad] at which u(k) runs."""
    th = np.asarray(headings, float)
    n = len(th)
    a = np.stack([-np.sin(th), np.cos(th)], axis=1) / (eps * tau)  # (N, 2)
    d = np.zeros((n, 2 * n))
    k = np.arange(n)
    d[k, 2 * k] = a[:, 0]
    d[k, 2 * k + 1] = a[:, 1]
    d[k[1:], 2 * k[:-1]] = -a[:-1, 0]
    d[k[1:], 2 * k[:-1] + 1] = -a[:-1, 1]
    return d


def rate_offset(n: int, tau: float, w_last: float) -> np.ndarray:
    """``c`` (N,) so that ``D U + c`` are the turn-rate changes with ``w(-1) = w_last``
    [rad/s]."""
    c = np.zeros(n)
    c[0] = -float(w_last) / tau
    return c


def turn_cost(headings: np.ndarray, speeds: np.ndarray, eps: float, tau: float,
              weight: float, w_last: float) -> tuple[np.ndarray, np.ndarray]:
    """Hessian part (2N, 2N) and gradient (2N,) of the cost (module docstring) at
    ``headings`` (N,) [rad] and forward speeds ``speeds`` (N,) [m/s], weight ``w_t``
    and the executed turn rate ``w_last`` [rad/s]."""
    s = np.maximum(np.abs(np.asarray(speeds, float)), V_MIN)
    d = rate_rows(headings, eps, tau) * s[:, None]
    c = rate_offset(len(headings), tau, w_last) * s
    return 2.0 * weight * (d.T @ d), 2.0 * weight * (d.T @ c)


def plan_headings(theta0: float, u_sh: np.ndarray, eps: float, tau: float,
                  w_max: float) -> np.ndarray:
    """Headings (N,) [rad] at which u(0..N-1) run: from ``theta0`` [rad] under the
    previous plan shifted one step ``u_sh`` (N, 2) [m/s] (``footprint.predicted_headings``)."""
    return predicted_headings(theta0, u_sh[:-1], eps, tau, w_max)


def plan_speeds(headings: np.ndarray, u_sh: np.ndarray, v_last: float) -> np.ndarray:
    """C's forward speeds (N,) [m/s] of the shifted plan ``u_sh`` (N, 2) at
    ``headings`` (N,), ``v(k) = e(theta(k))' u_sh(k)``; step 0 the executed one,
    ``v_last``."""
    v = np.cos(headings) * u_sh[:, 0] + np.sin(headings) * u_sh[:, 1]
    v[0] = v_last
    return v


def step_cost(theta0: float, u_sh: np.ndarray, v_last: float, w_last: float,
              eps: float, tau: float, w_max: float, weight: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """This step's Hessian part and gradient (:func:`turn_cost`) about the previous plan
    shifted one step ``u_sh`` (N, 2) [m/s] from heading ``theta0`` [rad], after the
    executed command (``v_last`` [m/s], ``w_last`` [rad/s])."""
    th = plan_headings(theta0, u_sh, eps, tau, w_max)
    return turn_cost(th, plan_speeds(th, u_sh, v_last), eps, tau, weight, w_last)


def chair_velocities(theta0: float, u: np.ndarray, eps: float, tau: float, w_max: float
                     ) -> np.ndarray:
    """C's planar velocities (N, 2) [m/s] under P's velocities ``u`` (N, 2) from heading
    ``theta0`` [rad]: ``V(k) = e e' u(k)`` at the headings of the rollout
    (``footprint.predicted_headings``)."""
    th = predicted_headings(theta0, u[:-1], eps, tau, w_max)
    e = np.stack([np.cos(th), np.sin(th)], axis=1)
    return e * np.sum(e * u, axis=1)[:, None]


def velocity_jacobian(theta0: float, u0: np.ndarray, eps: float, tau: float,
                      w_max: float) -> tuple[np.ndarray, np.ndarray]:
    """C's velocities ``V0`` (2N,) under ``u0`` (N, 2) and their derivative ``G`` (2N, 2N)
    in U there: ``dV(k) = e e' du(k) + (v n + eps w e) dtheta(k)``, the heading's change
    ``dtheta(k+1) = (1 - tau v / eps) dtheta(k) + tau n' du(k) / eps`` (thesis 3.1.2,
    ``w = n' u / eps``; ``v``, ``w``, ``e``, ``n`` at the rollout's step k)."""
    n_st = len(u0)
    th = predicted_headings(theta0, u0[:-1], eps, tau, w_max)
    e = np.stack([np.cos(th), np.sin(th)], axis=1)
    nrm = np.stack([-e[:, 1], e[:, 0]], axis=1)
    v = np.sum(e * u0, axis=1)
    w = np.sum(nrm * u0, axis=1) / eps
    dth = np.zeros((n_st, 2 * n_st))
    for k in range(n_st - 1):
        dth[k + 1] = (1.0 - tau * v[k] / eps) * dth[k]
        dth[k + 1, 2 * k:2 * k + 2] += tau / eps * nrm[k]
    f = v[:, None] * nrm + eps * w[:, None] * e  # (N, 2)
    g = (f[:, :, None] * dth[:, None, :]).reshape(2 * n_st, 2 * n_st)
    k = np.arange(n_st)
    g.reshape(n_st, 2, n_st, 2)[k, :, k, :] += e[:, :, None] * e[:, None, :]  # e e'
    return (e * v[:, None]).reshape(-1), g


@functools.lru_cache(maxsize=8)
def _second_difference(n: int, tau: float) -> np.ndarray:
    """``D2`` (2N, 2N) of ``problem.difference_matrices`` (built once per size)."""
    return difference_matrices(n, tau)[1]


def chair_jerk_cost(theta0: float, u0: np.ndarray, hist: np.ndarray, eps: float,
                    tau: float, w_max: float, weight: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Hessian part (2N, 2N) and gradient (2N,) of ``w_j sum_k |(V(k) - 2 V(k-1) +
    V(k-2)) / tau^2|^2``, C's planar jerk over the horizon, with C's velocities
    linearised about the previous plan shifted one step ``u0`` (N, 2) [m/s]
    (:func:`velocity_jacobian`) and ``V(-1)``, ``V(-2)`` C's last two executed ones
    ``hist`` (2, 2) (newest first, ``mpc.shaper``)."""
    n_st = len(u0)
    v0, g = velocity_jacobian(theta0, u0, eps, tau, w_max)
    d2 = _second_difference(n_st, tau)
    _, c2 = difference_offsets(n_st, tau, hist[0], hist[1])
    a = d2 @ g
    b = d2 @ (v0 - g @ np.asarray(u0, float).reshape(-1)) + c2
    return 2.0 * weight * (a.T @ a), 2.0 * weight * (a.T @ b)


def contact_times(c: np.ndarray, v: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                  radius: float) -> np.ndarray:
    """Times [s] (m,) until each person's centre (``pos``, ``vel`` (m, 2) [m/s]) comes
    within ``radius`` [m] of a point at ``c`` (2,) moving at ``v`` (2,), all at constant
    velocity (``reach.reach_times`` of the relative motion, no horizon; 0 when within
    now, inf when never or the centre is NaN; NaN velocities count as standing)."""
    rel = np.nan_to_num(np.asarray(vel, float).reshape(-1, 2)) - np.asarray(v, float)
    return reach_times(pos, rel, c, math.inf, radius, 0.0)


def jerk_fade(p: MpcParams, c: np.ndarray, v: np.ndarray, speed: float, pos: np.ndarray,
              vel: np.ndarray, radius: float) -> float:
    """Share [0, 1] of ``p.horizon_jerk_weight`` this step: ``min(1, t_c / fade)``,
    ``t_c`` the soonest of :func:`contact_times` (C at ``c`` moving at ``v`` (2,) [m/s],
    the chair's circumradius plus a body ``radius`` [m]); 0 while C's forward ``speed``
    [m/s] is below ``FADE_MPS``; 1 with ``p.horizon_jerk_fade`` 0."""
    if p.horizon_jerk_fade <= 0.0:
        return 1.0
    if abs(speed) < FADE_MPS:
        return 0.0
    if not len(pos):
        return 1.0
    t_c = float(np.min(contact_times(c, v, pos, vel, radius)))
    return min(1.0, t_c / p.horizon_jerk_fade)


def plan_cost(p: MpcParams, theta0: float, u_sh: np.ndarray, v_last: float,
              w_last: float, hist: np.ndarray, w_max: float, jerk_share: float = 1.0
              ) -> tuple[np.ndarray, np.ndarray]:
    """This step's Hessian part and gradient of the costs on (``p.turn_rate_weight``,
    :func:`step_cost`) and (``p.horizon_jerk_weight`` times ``jerk_share``,
    :func:`chair_jerk_cost`, :func:`jerk_fade`) about the previous plan shifted one
    step ``u_sh`` (N, 2) [m/s] from heading ``theta0``."""
    hess, grad = np.zeros((2 * len(u_sh), 2 * len(u_sh))), np.zeros(2 * len(u_sh))
    if p.turn_rate_weight > 0.0:
        h, g = step_cost(theta0, u_sh, v_last, w_last, p.eps, p.tau, w_max,
                         p.turn_rate_weight)
        hess, grad = hess + h, grad + g
    if p.horizon_jerk_weight > 0.0 and jerk_share > 0.0:
        h, g = chair_jerk_cost(theta0, u_sh, hist, p.eps, p.tau, w_max,
                               p.horizon_jerk_weight * jerk_share)
        hess, grad = hess + h, grad + g
    return hess, grad


def rate_changes(u: np.ndarray, headings: np.ndarray, eps: float, tau: float,
                 w_last: float) -> np.ndarray:
    """The turn-rate changes (N,) [rad/s^2] of inputs ``u`` (N, 2) [m/s] at
    ``headings`` (N,): ``(w(k) - w(k-1)) / tau``, ``w(-1) = w_last``."""
    th = np.asarray(headings, float)
    u = np.asarray(u, float).reshape(-1, 2)
    w = (-np.sin(th) * u[:, 0] + np.cos(th) * u[:, 1]) / eps
    return np.diff(np.concatenate([[float(w_last)], w])) / tau


__all__ = ["FADE_MPS", "V_MIN", "chair_jerk_cost", "chair_velocities", "contact_times",
           "jerk_fade", "plan_cost", "plan_headings",
           "plan_speeds", "rate_changes", "rate_offset", "rate_rows", "step_cost", "turn_cost",
           "velocity_jacobian"]
