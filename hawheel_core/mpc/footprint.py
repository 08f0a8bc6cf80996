"""Footprint tightening of the MPC's position rows (beyond thesis 4.4.1, which keeps only P).

Each position row ``h' xi(k) <= l`` (``mpc.constraints``) keeps the chair's whole
footprint rectangle on its side with the same number of rows: the limit moves in by the
support ``sigma(h, theta) = max_{f in F} h' R(theta) f`` of the footprint F about P
(:func:`support`, exact, at the corners). theta is not a decision variable: it is
predicted from the previous solution through the inverse feedback linearisation of
thesis 3.1.2, ``w = (-sin theta u_x + cos theta u_y) / eps`` clipped to ``w_max``
(:func:`predicted_headings`), and the row of step k takes the largest support over the
heading interval of steps k-1..k+1 (step 1 also over ``theta_0 +- w_max tau``), so the
swept footprint keeps each line. Wall rows move by at most P's clearance at step 0;
pedestrian rows by that clearance plus ``a_max (k tau)^2 / 2``.

Derivation, the sweep argument and the caps: ``docs/internals.md`` (Footprint
tightening).
"""

from __future__ import annotations

import math

import numpy as np

from hawheel_core.params import VehicleParams

TWO_PI = 2.0 * math.pi


def corners_about_p(vehicle: VehicleParams, eps: float) -> np.ndarray:
    """Footprint corners (4, 2) [m] in the chair frame with origin P (x ahead)."""
    off = vehicle.footprint_offset - eps
    hl, hw = vehicle.length / 2.0, vehicle.width / 2.0
    return np.array([[off + hl, hw], [off - hl, hw], [off - hl, -hw], [off + hl, -hw]])


def predicted_headings(theta0: float, u: np.ndarray, eps: float, tau: float,
                       w_max: float) -> np.ndarray:
    """Headings (N+1,) [rad] (unwrapped) at steps 0..N under P velocities ``u`` (N, 2)
    [m/s] from ``theta0`` [rad]: ``w = (-sin th u_x + cos th u_y) / eps`` clipped to
    ``w_max`` [rad/s], ``th += tau w``."""
    th = float(theta0)
    out = [th]
    for ux, uy in u.tolist():
        w = (-math.sin(th) * ux + math.cos(th) * uy) / eps
        th += tau * min(max(w, -w_max), w_max)
        out.append(th)
    return np.array(out)


def heading_intervals(theta: np.ndarray, first_turn: float) -> tuple[np.ndarray, np.ndarray]:
    """Intervals ``lo, hi`` (N+1,) [rad]: ``hull(theta_{k-1}, theta_k, theta_{k+1})``,
    step 1 widened to hold ``theta_0 +- first_turn`` (one step's largest turn)."""
    prev = np.concatenate([theta[:1], theta[:-1]])
    nxt = np.concatenate([theta[1:], theta[-1:]])
    lo = np.minimum(np.minimum(prev, theta), nxt)
    hi = np.maximum(np.maximum(prev, theta), nxt)
    if len(theta) > 1 and first_turn > 0.0:
        lo[1] = min(lo[1], theta[0] - first_turn)
        hi[1] = max(hi[1], theta[0] + first_turn)
    return lo, hi


def support(h: np.ndarray, lo: np.ndarray, hi: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Largest ``h' R(phi) f`` [m] over headings ``phi in [lo, hi]`` and footprint
    corners ``f`` (C, 2) in the chair frame: (S, N+1) for unit normals ``h`` (S, N+1, 2)
    and intervals ``lo, hi`` (N+1,) [rad] (``lo == hi``: the support at one heading).

    In complex numbers ``h' R(phi) f = Re(conj(h) e^{i phi} f)``; with ``z = conj(h)
    e^{i phi} f`` at the two ends, corner c peaks inside a span below pi iff z turns
    through the positive real axis (``Im z_lo <= 0 <= Im z_hi`` and one of them in the
    right half-plane); a span of pi or more is taken as a peak (an upper bound)."""
    f = np.ascontiguousarray(corners, dtype=float).view(complex)[:, 0]  # (C,)
    rho = np.abs(f)
    hc = np.ascontiguousarray(h, dtype=float).view(complex).conj()  # conj(h), (S, N+1, 1)
    z_lo = hc * (np.exp(1j * lo)[None, :, None] * f)
    z_hi = hc * (np.exp(1j * hi)[None, :, None] * f)
    peak = (z_lo.imag <= 0.0) & (z_hi.imag >= 0.0) & ((z_lo.real > 0.0) | (z_hi.real > 0.0))
    peak |= (hi - lo >= np.pi)[None, :, None]
    val = np.where(peak, rho, np.maximum(z_lo.real, z_hi.real))
    return np.maximum(val.max(axis=-1), 0.0)
