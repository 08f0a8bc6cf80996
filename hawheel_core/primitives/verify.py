"""Sampling and independent verification of primitives (SPEC 5).

``sample_states``: exact states of piecewise-constant controls at a fixed step, using
the closed-form segment integral of ``tpbvp`` on the partial segment
(``int_0^sigma s^n e^{i phi s} ds = sigma^{n+1} E_n(phi sigma)``).

``reintegrate``: a *different* integrator (classic RK4 with ``substeps`` steps per
control segment) for the verification that every stored primitive reaches its end
state within ``POS_TOL_M`` / ``HEAD_TOL_RAD`` / ``SPEED_TOL`` and keeps its bounds.
"""

from __future__ import annotations

import numpy as np

from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.tpbvp import BOUND_TOL, seg_integrals
from hawheel_core.primitives.types import GridSpec

#: Verification tolerances (SPEC 5): end position [m], heading [rad], speed [m/s].
POS_TOL_M = 1e-3
HEAD_TOL_RAD = 1e-3
SPEED_TOL = 1e-3


def sample_states(th0: float, v0: float, T: float, a: np.ndarray, w: np.ndarray,
                  dt: float) -> np.ndarray:
    """States (m, 5) t, x, y, th, v at t = 0, dt, ..., and T (last row) from (0, 0)."""
    n = a.shape[0]
    h = T / n
    t = np.arange(0.0, T, dt)
    if t.size == 0 or T - t[-1] > 1e-9:
        t = np.append(t, T)
    else:
        t[-1] = T
    phi, dv = w * h, a * h
    th_n = th0 + np.concatenate(([0.0], np.cumsum(phi)))
    v_n = v0 + np.concatenate(([0.0], np.cumsum(dv)))
    E = seg_integrals(phi)
    seg = h * np.exp(1j * th_n[:-1]) * (v_n[:-1] * E[0] + dv * E[1])
    p_n = np.concatenate(([0.0], np.cumsum(seg)))
    k = np.minimum((t / h).astype(int), n - 1)
    sig = t / h - k
    Ep = seg_integrals(phi[k] * sig)
    part = h * np.exp(1j * th_n[k]) * (v_n[k] * sig * Ep[0] + dv[k] * sig * sig * Ep[1])
    p = p_n[k] + part
    out = np.empty((t.size, 5))
    out[:, 0] = t
    out[:, 1] = p.real
    out[:, 2] = p.imag
    out[:, 3] = th_n[k] + phi[k] * sig
    out[:, 4] = v_n[k] + dv[k] * sig
    return out


def reintegrate(th0: np.ndarray, v0: np.ndarray, T: np.ndarray, a: np.ndarray,
                w: np.ndarray, substeps: int = 16) -> np.ndarray:
    """End states (R, 4) x, y, th, v by RK4 of piecewise-constant controls (R, n)."""
    a = np.atleast_2d(a)
    w = np.atleast_2d(w)
    R, n = a.shape
    h = (np.broadcast_to(np.asarray(T, dtype=float), (R,)) / n / substeps)
    x = np.zeros(R)
    y = np.zeros(R)
    th = np.broadcast_to(np.asarray(th0, dtype=float), (R,)).copy()
    v = np.broadcast_to(np.asarray(v0, dtype=float), (R,)).copy()
    for k in range(n):
        ak, wk = a[:, k], w[:, k]
        for _ in range(substeps):
            # x' = v cos th, y' = v sin th, th' = w, v' = a (w, a constant on the step)
            c1, s1 = v * np.cos(th), v * np.sin(th)
            th2, v2 = th + 0.5 * h * wk, v + 0.5 * h * ak
            c2, s2 = v2 * np.cos(th2), v2 * np.sin(th2)
            c3, s3 = c2, s2  # th, v stages of RK4 are linear: k3 == k2 here
            th4, v4 = th + h * wk, v + h * ak
            c4, s4 = v4 * np.cos(th4), v4 * np.sin(th4)
            x = x + h / 6.0 * (c1 + 2 * c2 + 2 * c3 + c4)
            y = y + h / 6.0 * (s1 + 2 * s2 + 2 * s3 + s4)
            th, v = th4, v4
    return np.stack((x, y, th, v), axis=1)


def check_primitive(th0: float, v0: float, target: tuple[float, float, float, float],
                    T: float, a: np.ndarray, w: np.ndarray, a_max: float, w_max: float,
                    v_max: float, t_max: float) -> list[str]:
    """Problems (empty when fine) of one primitive: end-state errors and bounds."""
    probs = []
    if not (np.isfinite(T) and 0 < T <= t_max + BOUND_TOL):
        probs.append(f"duration {T} outside (0, {t_max}]")
        return probs
    if np.any(np.abs(a) > a_max + BOUND_TOL):
        probs.append("acceleration bound violated")
    if np.any(np.abs(w) > w_max + BOUND_TOL):
        probs.append("angular speed bound violated")
    v_n = v0 + np.cumsum(a * T / a.shape[0])  # speed is piecewise linear: nodes suffice
    if np.any(v_n < -BOUND_TOL) or np.any(v_n > v_max + BOUND_TOL):
        probs.append("speed bound violated")
    end = reintegrate(np.array([th0]), np.array([v0]), np.array([T]), a, w)[0]
    xf, yf, thf, vf = target
    if np.hypot(end[0] - xf, end[1] - yf) > POS_TOL_M:
        probs.append(f"end position error {np.hypot(end[0] - xf, end[1] - yf):.2e} m")
    dth = (end[2] - thf + np.pi) % (2 * np.pi) - np.pi
    if abs(dth) > HEAD_TOL_RAD:
        probs.append(f"end heading error {abs(dth):.2e} rad")
    if abs(end[3] - vf) > SPEED_TOL:
        probs.append(f"end speed error {abs(end[3] - vf):.2e} m/s")
    return probs


def check_batch(th0: np.ndarray, v0: np.ndarray, target: np.ndarray, T: np.ndarray,
                a: np.ndarray, w: np.ndarray, a_max: float, w_max: float, v_max: float,
                t_max: float) -> np.ndarray:
    """Mask (R,) of primitives that pass every check (vectorised ``check_primitive``).

    ``target`` (R, 4): end x, y, th, v in the start frame of the lattice (from (0, 0)).
    """
    R = a.shape[0]
    if R == 0:
        return np.zeros(0, dtype=bool)
    n = a.shape[1]
    ok = np.isfinite(T) & (T > 0) & (t_max + BOUND_TOL >= T)
    Ts = np.where(ok, T, 1.0)
    ok &= np.all(np.abs(a) <= a_max + BOUND_TOL, axis=1)
    ok &= np.all(np.abs(w) <= w_max + BOUND_TOL, axis=1)
    v_n = v0[:, None] + np.cumsum(a * (Ts / n)[:, None], axis=1)
    ok &= np.all((v_n >= -BOUND_TOL) & (v_n <= v_max + BOUND_TOL), axis=1)
    end = reintegrate(th0, v0, Ts, a, w)
    ok &= np.hypot(end[:, 0] - target[:, 0], end[:, 1] - target[:, 1]) <= POS_TOL_M
    dth = (end[:, 2] - target[:, 2] + np.pi) % (2 * np.pi) - np.pi
    ok &= np.abs(dth) <= HEAD_TOL_RAD
    ok &= np.abs(end[:, 3] - target[:, 3]) <= SPEED_TOL
    return ok


def check_reps(g: GridSpec, key: np.ndarray, duration: np.ndarray, a: np.ndarray,
               w: np.ndarray, batch: int = 4096) -> np.ndarray:
    """``check_batch`` of representative pairs ``key`` (R,) of grid ``g`` with their
    durations (R,) and controls (R, n): mask (R,) of those that pass (in batches)."""
    ok = np.zeros(len(key), dtype=bool)
    for i in range(0, len(key), batch):
        j = min(i + batch, len(key))
        hs, vs, dx, dy, he, ve = pg.decode(g, np.asarray(key[i:j]))
        target = np.stack((dx * g.cell, dy * g.cell, g.headings[he], g.speeds[ve]), axis=1)
        ok[i:j] = check_batch(g.headings[hs], g.speeds[vs], target, np.asarray(duration[i:j]),
                              np.asarray(a[i:j], dtype=float), np.asarray(w[i:j], dtype=float),
                              g.a_max, g.w_max, g.v_max, g.t_max)
    return ok
