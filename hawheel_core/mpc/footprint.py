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
pedestrian rows by that clearance plus ``a_max (k tau)^2 / 2``. Lane lines: :func:`lane_rows`.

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


def lane_rows(h: np.ndarray, lim: np.ndarray, sigma: np.ndarray, robot: np.ndarray,
              rvel: np.ndarray, centre: np.ndarray, offsets: np.ndarray, velocity: np.ndarray,
              lo: np.ndarray, hi: np.ndarray, corners: np.ndarray, eligible: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lane lines where they keep the predicted footprint clearer: (h, lim, sigma,
    swapped) (S, N+1, 2), (S, N+1), (S, N+1), (S, N+1) bool, for rows ``h' xi <= lim``
    (before the tightening) with supports ``sigma`` (:func:`support`).

    Beside a box past its lateral vertex the face P's edge choice takes (thesis 4.4.1)
    cuts the chair's rear (before it, its front). The *lane line* of step k is parallel
    to the relative velocity ``v_r = rvel(k) - v_obs`` through the polygon's extreme
    point on P's side (normal perpendicular to v_r, towards the obstacle): it holds all
    the while the chair slides past. It replaces the row where the footprint at step k
    clears it more, ``lim' - h'' xi(k) - sigma' > lim - h' xi(k) - sigma`` (the larger
    separation, as in the separating-axis test). Its support is the heading interval's
    (``lo, hi``) at steps 0 and 1, the ones the command executes, and the footprint's
    half width beyond: the chair runs along the lane (the plan's fixed point; the
    headings of a plan still swerving would make the lane infeasible). Only
    ``eligible`` (S, N+1) rows (point obstacles, P outside) with ``|v_r| > 1e-6``.
    Real arithmetic, which ``rows_kernel`` repeats.
    """
    px, py = robot[None, :, 0], robot[None, :, 1]
    cx, cy = centre[..., 0], centre[..., 1]
    vx = rvel[None, :, 0] - velocity[:, None, 0]
    vy = rvel[None, :, 1] - velocity[:, None, 1]
    nr = np.sqrt(vx * vx + vy * vy)
    moving = nr > 1e-6
    den = np.where(moving, nr, 1.0)
    sg = np.where(vx * (py - cy) - vy * (px - cx) >= 0.0, 1.0, -1.0)  # P left of v_r
    hx = (sg * vy) / den
    hy = -(sg * vx) / den
    near = (hx[..., None] * offsets[:, None, :, 0]
            + hy[..., None] * offsets[:, None, :, 1]).min(axis=-1)
    ll = (hx * cx + hy * cy) + near
    hl = np.stack([hx, hy], axis=-1)
    sl = support(hl, lo, hi, corners)
    sl[:, 2:] = np.abs(corners[:, 1]).max()
    crossed = lim - (h[..., 0] * px + h[..., 1] * py) - sigma
    swap = eligible & moving & (ll - (hx * px + hy * py) - sl > crossed)
    return (np.where(swap[..., None], hl, h), np.where(swap, ll, lim),
            np.where(swap, sl, sigma), swap)
