"""Which people enter the MPC's QP: reach sets over the horizon (issue 15).

Over ``T = N tau`` the chair's swept footprint stays in ``|x - C0| <= rho + v_max t``
(P's speed bound holds C's: ``|u|^2 = v^2 + (eps w)^2``; ``rho`` the footprint's
circumradius). A person at constant velocity ``p + v t`` (thesis 3.2.1) with a body of
radius ``r`` growing by ``g t`` can reach it at t only if ``|d + v t| <= a + b t``
(``d = p - C0``, ``a = rho + r``, ``b = v_max + g``), i.e. ``A t^2 + 2 B t + C <= 0``
with ``A = |v|^2 - b^2``, ``B = d'v - a b``, ``C = |d|^2 - a^2``. :func:`reach_times`
gives the earliest such t exactly (0 if ``C <= 0``, infinity if never). Nobody whose
predicted body meets the footprint of any motion the chair can make within the horizon
is dropped; the QP keeps at most ``max_people``, earliest reach first.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from hawheel_core.jit import entry_point, njit


def reach_times(pos: np.ndarray, vel: np.ndarray, c0: np.ndarray, horizon_s: float,
                a: float, b: float) -> np.ndarray:
    """Earliest time (m,) [s] in [0, T] at which ``|pos + vel t - c0| <= a + b t``
    (inf if never): ``pos``, ``vel`` (m, 2) [m, m/s], ``c0`` (2,) [m], ``a`` [m] and
    ``b`` [m/s] >= 0 (module docstring)."""
    d = np.asarray(pos, float).reshape(-1, 2) - np.asarray(c0, float)[None, :]
    v = np.asarray(vel, float).reshape(-1, 2)
    A = v[:, 0] ** 2 + v[:, 1] ** 2 - b * b
    B = d[:, 0] * v[:, 0] + d[:, 1] * v[:, 1] - a * b
    C = d[:, 0] ** 2 + d[:, 1] ** 2 - a * a
    out = np.full(len(d), np.inf)
    out[C <= 0.0] = 0.0
    rest = C > 0.0
    # Smallest root of A t^2 + 2 B t + C in (0, T] (f(0) = C > 0).
    disc = B * B - A * C
    lin = rest & (np.abs(A) <= 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lin = np.where(B < 0.0, -C / (2.0 * B), np.inf)
        sq = np.sqrt(np.maximum(disc, 0.0))
        # First crossing (f(0) = C > 0): the root (-B - sq) / A. For A > 0 it is the
        # smaller root (positive iff B < 0); for A < 0 the roots have opposite signs
        # (C / A < 0) and it is the positive one.
        r1 = (-B - sq) / A
    quad = rest & ~lin & (disc >= 0.0)
    t_q = np.where(quad & (A > 0.0) & (B >= 0.0), np.inf, r1)
    t = np.where(lin, t_lin, np.where(quad, t_q, np.inf))
    ok = rest & np.isfinite(t) & (t >= 0.0) & (t <= horizon_s)
    out[ok] = t[ok]
    return out


_f1, _f2 = types.float64[::1], types.float64[:, ::1]


@njit(types.void(_f2, _f2, _f1, types.float64, types.float64, types.float64, _f1),
      cache=True, error_model="numpy")
def reach_times_kernel(pos, vel, c0, horizon_s, a, b, out):
    """:func:`reach_times` into ``out`` (m,), compiled: the same operations per person in
    the same order (the same bits)."""
    for i in range(pos.shape[0]):
        d0, d1 = pos[i, 0] - c0[0], pos[i, 1] - c0[1]
        v0, v1 = vel[i, 0], vel[i, 1]
        A = (v0 * v0 + v1 * v1) - b * b
        B = (d0 * v0 + d1 * v1) - a * b
        C = (d0 * d0 + d1 * d1) - a * a
        if C <= 0.0:
            out[i] = 0.0
            continue
        out[i] = np.inf
        if not C > 0.0:
            continue
        disc = B * B - A * C
        if abs(A) <= 1e-12:  # linear
            t = -C / (2.0 * B) if B < 0.0 else np.inf
        elif disc >= 0.0:
            sq = math.sqrt(disc if disc >= 0.0 else 0.0)
            t = np.inf if (A > 0.0 and B >= 0.0) else (-B - sq) / A
        else:
            t = np.inf
        if math.isfinite(t) and t >= 0.0 and t <= horizon_s:
            out[i] = t


_reach_entry = entry_point(reach_times_kernel)


def reach_times_fast(pos: np.ndarray, vel: np.ndarray, c0: np.ndarray, horizon_s: float,
                     a: float, b: float) -> np.ndarray:
    """:func:`reach_times` by :func:`reach_times_kernel` (the same answer, to the bit)."""
    out = np.empty(len(pos))
    _reach_entry(np.ascontiguousarray(pos, dtype=float).reshape(-1, 2),
                 np.ascontiguousarray(vel, dtype=float).reshape(-1, 2),
                 np.ascontiguousarray(c0, dtype=float), float(horizon_s), float(a), float(b),
                 out)
    return out


def path_reach_times(centres: np.ndarray, c0: np.ndarray, tau: float, a: float, b: float
                     ) -> np.ndarray:
    """:func:`reach_times` for predicted paths ``centres`` (m, N+1, 2) [m] at ``k tau``
    (a predictor plug-in's): the first sample time (m,) [s] with ``|c_k - c0| <= a + b k
    tau`` (inf if none)."""
    c = np.asarray(centres, float)
    if not len(c):
        return np.zeros(0)
    t = tau * np.arange(c.shape[1])
    d = np.hypot(c[..., 0] - c0[0], c[..., 1] - c0[1]) - (a + b * t)[None, :]
    hit = d <= 0.0
    return np.where(hit.any(axis=1), t[np.argmax(hit, axis=1)], np.inf)


def select_people(pos: np.ndarray, vel: np.ndarray, c0: np.ndarray, horizon_s: float,
                  a: float, b: float, max_people: int,
                  paths: tuple[np.ndarray, float] | None = None,
                  compiled: bool = False) -> np.ndarray:
    """Indices (sorted) of the people (m,) who can reach the chair's reachable footprint
    within ``horizon_s`` (:func:`reach_times`, ``compiled``: :func:`reach_times_fast`;
    ``paths``: (centres, tau) of :func:`path_reach_times` instead), at most
    ``max_people``, earliest first."""
    times = reach_times_fast if compiled else reach_times
    t = (times(pos, vel, c0, horizon_s, a, b) if paths is None
         else path_reach_times(paths[0], c0, paths[1], a, b))
    idx = np.flatnonzero(np.isfinite(t))
    if len(idx) > max_people:
        idx = idx[np.argsort(t[idx], kind="stable")[:max_people]]
    return np.sort(idx)
