"""Unicycle, differential drive and feedback linearisation (thesis 3.1, SPEC 1).

Unicycle (3.1.1): ``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = w``;
differential drive: ``v = r (wR + wL) / 2``, ``w = r (wR - wL) / d``.
Feedback linearisation (3.1.2): ``P = C + eps (cos theta, sin theta)`` moves as
``P' = T(theta, eps) [v, w]``, ``T = [[cos, -eps sin], [sin, eps cos]]``, ``det T =
eps``, ``T^-1 = [[cos, sin], [-sin/eps, cos/eps]]``.

Exact integration over a step h with constant (v, w), in the chord form that is stable
through ``w = 0``: ``theta1 = theta0 + w h``, ``C1 = C0 + v h sinc(w h / 2) (cos,
sin)(theta0 + w h / 2)``. Saturation scales (v, w) by one factor so the curvature is
kept (:func:`saturate_command`).
"""

from __future__ import annotations

import numpy as np

from hawheel_core.params import VehicleParams


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles [rad] to (-pi, pi]."""
    w = np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)
    w = np.where(w <= -np.pi, w + 2.0 * np.pi, w)  # rounding can land on -pi exactly
    return float(w) if np.ndim(w) == 0 else w


def fl_matrix(theta: float, eps: float) -> np.ndarray:
    """T(theta, eps) (2, 2): maps (v [m/s], w [rad/s]) to P's velocity [m/s]."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -eps * s], [s, eps * c]])


def fl_matrix_inv(theta: float, eps: float) -> np.ndarray:
    """T(theta, eps)^-1 (2, 2); eps must be non-zero."""
    if eps == 0.0:
        raise ValueError("feedback linearisation needs eps != 0")
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, s], [-s / eps, c / eps]])


def point_p(pose: np.ndarray, eps: float) -> np.ndarray:
    """Point P (2,) [m] of a pose (x, y, theta)."""
    return np.array([pose[0] + eps * np.cos(pose[2]), pose[1] + eps * np.sin(pose[2])])


def point_c(p: np.ndarray, theta: float, eps: float) -> np.ndarray:
    """Odometric centre C (2,) [m] from point P and the heading."""
    return np.array([p[0] - eps * np.cos(theta), p[1] - eps * np.sin(theta)])


def wheels_from_unicycle(v: float, w: float, vp: VehicleParams) -> tuple[float, float]:
    """(wR, wL) [rad/s] of the drive wheels for (v [m/s], w [rad/s])."""
    r, d = vp.wheel_radius, vp.track
    return (v + w * d / 2.0) / r, (v - w * d / 2.0) / r


def unicycle_from_wheels(w_r: float, w_l: float, vp: VehicleParams) -> tuple[float, float]:
    """(v [m/s], w [rad/s]) from the drive wheel speeds (wR, wL) [rad/s]."""
    r, d = vp.wheel_radius, vp.track
    return r * (w_r + w_l) / 2.0, r * (w_r - w_l) / d


def saturate_command(v: float, w: float, vp: VehicleParams) -> tuple[float, float]:
    """Scale (v [m/s], w [rad/s]) by one factor k in (0, 1] so |w| <= w_max and both
    drive wheels satisfy |wR|, |wL| <= wheel_speed_max.

    One common factor keeps the curvature w / v, so the chair follows the commanded
    arc, only slower: ``k = min(1, w_max / |w|, wheel_speed_max / max(|wR|, |wL|))``.
    """
    v, w = float(v), float(w)
    k = 1.0
    if abs(w) > vp.w_max:
        k = vp.w_max / abs(w)
    w_r, w_l = wheels_from_unicycle(v, w, vp)
    peak = max(abs(w_r), abs(w_l))
    if peak * k > vp.wheel_speed_max:
        k = vp.wheel_speed_max / peak
    return v * k, w * k


def integrate_unicycle(pose: np.ndarray, v: float, w: float, h: float) -> np.ndarray:
    """Exact pose (3,) after h [s] at constant (v [m/s], w [rad/s]); heading wrapped.

    Uses the chord form (exact for every w, smooth through w = 0):
    ``C1 = C0 + v h sinc(w h / 2) (cos, sin)(theta0 + w h / 2)`` with
    ``sinc(x) = sin(x) / x``.
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    dth = float(w) * float(h)
    # np.sinc(x) = sin(pi x) / (pi x), so np.sinc(dth / (2 pi)) = sin(dth/2) / (dth/2)
    chord = float(v) * float(h) * float(np.sinc(dth / (2.0 * np.pi)))
    mid = th + dth / 2.0
    return np.array([x + chord * np.cos(mid), y + chord * np.sin(mid), wrap_angle(th + dth)])


def footprint_corners(pose: np.ndarray, vp: VehicleParams) -> np.ndarray:
    """Corners (4, 2) [m] of the oriented rectangular footprint, counter-clockwise."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    f = vp.footprint_offset
    hl, hw = vp.length / 2.0, vp.width / 2.0
    local = np.array([[f + hl, hw], [f - hl, hw], [f - hl, -hw], [f + hl, -hw]])
    rot = np.array([[c, -s], [s, c]])
    local = local[[3, 0, 1, 2]]  # front-right, front-left, rear-left, rear-right
    return local @ rot.T + np.asarray(pose[:2], dtype=float)
