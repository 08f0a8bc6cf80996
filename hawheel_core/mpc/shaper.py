"""C's jerk in the executed command: the QP's anchor for u(0) (issues 14/15, beyond the
thesis).

The QP's jerk term (``mpc.jerk_weight``) prices P's commanded jerk: it pulls u(0)
towards ``2 u(-1) - u(-2)``, which keeps P's acceleration. C's lateral acceleration
is ``v w`` and ``w = n' u / eps`` (n the heading's normal), so a turn rate that keeps
changing at a steady rate (no jerk of P) is a steady lateral jerk of C, ``v dw/dt``:
C's jerk follows P's lateral *acceleration* (docs/benchmark.md). With
``mpc.chair_jerk_weight`` the cost also holds ``w_c |(u(0) - u_c) / tau^2|^2``, u_c
(:func:`anchor`) the command that continues C's own motion: its forward speed
extrapolated from C's last two planar velocities (zero longitudinal jerk of C) and
the turn rate that keeps C's lateral acceleration ``v w`` (zero lateral jerk). The
Hessian part is constant (``2 w_c / tau^4`` on u(0)), the anchor enters the gradient.
"""

from __future__ import annotations

import math

import numpy as np

#: Below this forward speed [m/s] of the anchor C's lateral acceleration is small
#: whatever the turn rate, and the anchor keeps the last turn rate instead of ``v w``.
V_LATERAL_MIN = 0.2


def planar_velocity(v: float, theta: float) -> np.ndarray:
    """C's planar velocity (2,) [m/s] at forward speed ``v`` and heading ``theta``."""
    return np.array([v * math.cos(theta), v * math.sin(theta)])


def push(history: np.ndarray, vel: np.ndarray) -> None:
    """Shift C's velocity ``history`` (2, 2) (newest first) and put ``vel`` (2,) first."""
    history[1] = history[0]
    history[0] = vel


def anchor(theta: float, eps: float, history: np.ndarray, v_last: float, w_last: float,
           w_max: float) -> np.ndarray:
    """u_c (2,) [m/s] (module docstring) at heading ``theta`` [rad]: C's planar
    velocities ``history`` (2, 2) [m/s] of the last two applied commands (newest
    first), the last command's forward speed ``v_last`` [m/s] and turn rate ``w_last``
    [rad/s]; the turn rate within ``w_max`` [rad/s]."""
    e = np.array([math.cos(theta), math.sin(theta)])
    v = float(e @ (2.0 * history[0] - history[1]))
    moving = abs(v) >= V_LATERAL_MIN and abs(v_last) >= V_LATERAL_MIN
    w = min(max(v_last * w_last / v if moving else w_last, -w_max), w_max)
    n = np.array([-e[1], e[0]])
    return v * e + eps * w * n


__all__ = ["V_LATERAL_MIN", "anchor", "planar_velocity", "push"]
