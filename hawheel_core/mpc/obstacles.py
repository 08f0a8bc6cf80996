"""What the MPC sees at one step: people, fixed obstacles and walls (thesis 4.3).

People are boxes around their predicted barycentres (constant velocity, 4.3.1); a
perceived person's box grows with the position covariance of their track.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _empty2() -> np.ndarray:
    return np.zeros((0, 2))


@dataclass(frozen=True)
class Obstacles:
    """What the MPC sees at one step."""

    ped_pos: np.ndarray = field(default_factory=_empty2)
    """Pedestrian barycentres (m, 2) [m]."""
    ped_vel: np.ndarray = field(default_factory=_empty2)
    """Pedestrian velocities (m, 2) [m/s] (estimated)."""
    fixed_pos: np.ndarray = field(default_factory=_empty2)
    """Fixed obstacle centres (k, 2) [m]."""
    fixed_radius: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Circumradii (k,) [m] of their polygons."""
    fixed_sides: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Vertex counts (k,) of their polygons."""
    walls: tuple[np.ndarray, ...] = ()
    """Wall polygons, each (n, 2) [m] (n >= 2; a segment is a 2-vertex polygon). Treated
    as immutable: the controller keeps their hulls while the same arrays come back."""
    ped_pos_cov: np.ndarray | None = None
    """Position covariances (m, 2, 2) [m^2] of perceived pedestrians, or None (exact): each
    box grows by ``PED_COV_SIGMAS`` standard deviations beyond ``PED_COV_FLOOR_M`` (larger
    axis), at most ``PED_COV_MAX_M``."""
    ped_future: np.ndarray | None = None
    """People's centres (m, N+1, 2) [m] at ``k tau``, k = 0..N, from a predictor plug-in
    (row k = 0 at ``ped_pos``), or None: constant velocity (4.3.1). The QP's boxes, the
    passing decision and the evasion take them; the short guards keep constant velocity."""
    ped_ids: np.ndarray | None = None
    """A persistent id (m,) per person (a tracker's track id, the world's person index),
    distinct integers, or None: the controller matches people between steps itself
    (``mpc.identity``). Its memory of a person (passing side, slot) follows the id."""


#: Standard deviations of position uncertainty added to a pedestrian box (0 .. 4).
PED_COV_SIGMAS = 2.0
#: Largest growth [m] of a pedestrian box for its position uncertainty (0 .. 1).
PED_COV_MAX_M = 0.3
#: Position std [m] the box already absorbs (a steadily tracked person's) (0 .. 0.3).
PED_COV_FLOOR_M = 0.06


def cov_growth(cov: np.ndarray) -> np.ndarray:
    """Box growth (m,) [m] for position covariances (m, 2, 2) (``Obstacles.ped_pos_cov``)."""
    c = np.nan_to_num(np.asarray(cov, float).reshape(-1, 2, 2))
    lam = np.linalg.eigvalsh(0.5 * (c + c.transpose(0, 2, 1)))[:, -1] if len(c) else np.zeros(0)
    excess = np.sqrt(np.maximum(lam - PED_COV_FLOOR_M ** 2, 0.0))
    return np.minimum(PED_COV_SIGMAS * excess, PED_COV_MAX_M)
