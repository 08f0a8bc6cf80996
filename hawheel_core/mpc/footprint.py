"""Footprint tightening of the MPC's position rows (beyond the thesis; issue 3).

The thesis keeps only point P (``eps`` ahead of the axle centre C) out of the
obstacles. Here each position row ``h' xi(k) <= l`` (unit ``h``, the obstacle on the
side ``h' x > l``; ``mpc.constraints``) keeps the chair's whole footprint on its side,
with the same number of rows: only the limit moves.

**Support.** In the chair frame with origin P (x along the heading) the footprint is
the rectangle ``F = [x_r, x_f] x [-W/2, W/2]`` with ``x_f = L/2 + off - eps``,
``x_r = -L/2 + off - eps`` (``VehicleParams`` length L, width W, footprint_offset
off; 0.325, -0.725, +-0.33 m for the defaults). At step k the chair covers
``xi(k) + R(theta_k) F``, which lies in the half-plane iff

    h' xi(k) + sigma(h, theta_k) <= l,   sigma(h, theta) = max_{f in F} h' R(theta) f,

the support function of F along ``R(theta)' h``; the maximum of a linear function on a
rectangle is at a corner, and ``sigma >= 0`` because P lies in F. The row keeps its
normal and its limit moves in by sigma (examples at heading 0: an obstacle straight
ahead, ``h = (1, 0)``: 0.325 m; to the side, ``h = (0, 1)``: 0.33 m; behind: 0.725 m;
ahead at 45 deg: (0.325 + 0.33)/sqrt 2 = 0.463 m).

**Heading.** theta is not a decision variable (the QP stays linear in u). It is
predicted from the previous solution through the inverse feedback linearisation
``w = (-sin theta u_x + cos theta u_y) / eps``, clipped to ``w_max`` (the curvature-
keeping saturation), ``theta_{k+1} = theta_k + tau w_k``, from the measured heading
and the shifted previous inputs, the same ones that give the robot positions of the
edge choice (:func:`predicted_headings`).

**Sweep.** Between two samples the chair turns; the row of step k uses the largest
support over the heading interval ``I_k = hull(theta_{k-1}, theta_k, theta_{k+1})``
(ends repeated at k = 0, N). For a corner at polar ``(rho_c, alpha_c)`` in the chair
frame, ``h' R(phi) f_c = rho_c cos(phi + alpha_c - beta)`` (beta the angle of h): its
maximum over an interval is ``rho_c`` if ``phi* = beta - alpha_c`` (mod 2 pi) lies in
it, else the larger end value (:func:`support`, exact). P moves straight between
samples in the MPC's model (its real arc bulges by ``eps (1 - cos(w tau / 2))``, under
1 mm), so ``h' P(t) <= max(h' xi(k-1), h' xi(k))`` on the segment, and rows k-1 and k
both cover the segment's headings: the swept footprint keeps each line (as for P,
a moving pedestrian's line is only checked at the samples).

**The applied step.** Step 1 is where the command being computed takes the chair; its
interval also holds ``theta_0 +- w_max tau``, every heading one step can reach, so its
row holds whatever turn the new solution asks (the predicted headings lag a new plan
by up to one step's turn). Every executed sample therefore keeps the footprint on the
row's side when the QP is solved without the exact-penalty slack and the row is not
capped (below).

**Cap.** Wall rows, as ``constraints.tighten``: the move is at most P's current
clearance to the step-0 line (``l_0 - h_0' xi(0)``, at least 0), so a start closer to
a wall than the support is not infeasible. Pedestrian and fixed-obstacle rows of step
k move by at most that clearance plus ``a_max (k tau)^2 / 2``, what P gains from rest
at the acceleration limit: a footprint over such a line (which moves with the
pedestrian) is pushed out as fast as the chair can, not allowed to stay over it and
not asked to jump out.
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
