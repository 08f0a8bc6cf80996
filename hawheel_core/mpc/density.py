"""P's density-adapted speed limit per horizon step (issue 15, beyond the thesis).

The limit is ``v_max`` less ``density_speed`` per person beyond the first near C, at
least ``density_v_min``. Counted with a hard radius (``density_band`` 0) it jumps by
``density_speed`` the step a walker crosses ``density_radius``, and the speed rows pass
that jump to the command in one step. Here a person counts
``clip((R + b/2 - d) / b, 0, 1)`` at distance d (R ``density_radius``, b
``density_band``), so the count, and the limit, change continuously as people walk;
with ``density_lookahead`` each horizon step's limit counts the people (at constant
velocity) about C's predicted position then (the shifted previous plan), so the plan
slows before the crowd is near instead of when it is. With ``density_recede`` a person
whose distance to C grows counts less (:func:`recede_weight`).
"""

from __future__ import annotations

import numpy as np

from hawheel_core.params import MpcParams


def soft_count(d: np.ndarray, radius: float, band: float,
               weight: np.ndarray | None = None) -> np.ndarray:
    """People counted (...,) from distances ``d`` (..., m) [m]: each weighs 1 within
    ``radius - band/2``, 0 beyond ``radius + band/2``, linear between (``band`` 0: the
    hard count ``d <= radius``), times their ``weight`` (m,) when given."""
    if band <= 0.0:
        if weight is None:
            return np.count_nonzero(d <= radius, axis=-1).astype(float)
        inside = (d <= radius).astype(float)
    else:
        inside = np.clip((radius + 0.5 * band - d) / band, 0.0, 1.0)
    return (inside if weight is None else inside * weight).sum(axis=-1)


def limit_of(p: MpcParams, n: np.ndarray) -> np.ndarray:
    """Speed limits [m/s] for people counts ``n`` (...,) (module docstring)."""
    lo = min(p.v_max, p.density_v_min)
    return np.maximum(lo, p.v_max - p.density_speed * np.maximum(n - 1.0, 0.0))


def speed_caps(p: MpcParams, pose: np.ndarray, u_sh: np.ndarray, ped_pos: np.ndarray,
               ped_vel: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """P's speed limit (N,) [m/s] for each horizon step's input u(i): the people within
    the band about C at ``pose`` (3,) moved by the shifted previous inputs ``u_sh`` (N, 2)
    [m/s] up to step i (at most ``density_lookahead`` [s] ahead), the people at
    ``ped_pos`` (m, 2) [m] moving at ``ped_vel`` (m, 2) [m/s], each counted with
    ``weight`` (m,) (None: 1; ``mpc.react_density``)."""
    n_h = len(u_sh)
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    if len(pp) < 2:
        return np.full(n_h, p.v_max)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    if p.density_recede > 0.0:
        w = recede_weight(p.density_recede, pose, u_sh[0], pp, pv)
        weight = w if weight is None else weight * w
    k = int(round(p.density_lookahead / p.tau))
    if k == 0:  # every step's limit is u(0)'s: counted once
        return np.full(n_h, _caps(p, pose, u_sh, pp, pv, np.zeros(1, int), weight)[0])
    return _caps(p, pose, u_sh, pp, pv, np.minimum(np.arange(n_h), k), weight)


def recede_weight(recede: float, pose: np.ndarray, u: np.ndarray, pp: np.ndarray,
                  pv: np.ndarray) -> np.ndarray:
    """Each person's density weight (m,) ``clip(1 - r / recede, 0, 1)``: r [m/s] the rate
    at which their distance to C at ``pose`` (3,) grows, from their position ``pp`` (m, 2)
    [m] and velocity ``pv`` (m, 2) [m/s] against C moving at P's input ``u`` (2,) [m/s];
    ``recede`` [m/s] > 0 (``mpc.density_recede``)."""
    rel = pp - np.asarray(pose[:2], float)
    d = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
    rate = np.einsum("ij,ij->i", rel, pv - np.asarray(u, float).reshape(1, 2)) / d
    return np.clip(1.0 - rate / recede, 0.0, 1.0)


def _caps(p: MpcParams, pose: np.ndarray, u_sh: np.ndarray, pp: np.ndarray, pv: np.ndarray,
          steps: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """:func:`speed_caps` for the look-ahead ``steps`` (n,) [tau] of each limit."""
    c = np.asarray(pose[:2], float) + p.tau * np.vstack(
        [np.zeros((1, 2)), np.cumsum(u_sh, axis=0)])[steps]
    t = p.tau * steps
    rel = pp[None, :, :] + t[:, None, None] * pv[None, :, :] - c[:, None, :]
    d = np.hypot(rel[..., 0], rel[..., 1])
    return limit_of(p, soft_count(d, p.density_radius, p.density_band, weight))


__all__ = ["limit_of", "recede_weight", "soft_count", "speed_caps"]
