"""Crowd density -> occupancy probability, and Hall's proxemic zones (thesis 3.4, SPEC 1).

A crowd cluster is a polygon of area ``A`` [m^2] with a people-count series ``n_k``.
Each person is a cylinder whose diameter is the intimate distance ``d_i`` (0.45 m),
``A_h = pi (d_i / 2)^2``, and cylinders do not overlap, so at instant k

    P_k = min(n_k A_h, A) / A        (saturates at 1 when the area is full)

and the cluster's probability is the mean ``P = (1 / N_s) sum_k P_k``.
Overlapping clusters are independent sources of occupancy:
``P = 1 - prod_i (1 - P_i)``.

Proxemic zones (Hall): intimate ``d < 0.45`` <= personal ``< 1.2`` <= social
``< 3.6`` <= public [m].
"""

from __future__ import annotations

import numpy as np

from hawheel_core.params import INTIMATE_M, PERSONAL_M, SOCIAL_M

#: Zone names in order of distance; index i of :func:`proxemic_zone_index`.
ZONES: tuple[str, ...] = ("intimate", "personal", "social", "public")
_EDGES = np.array([INTIMATE_M, PERSONAL_M, SOCIAL_M])


def person_area(intimate: float = INTIMATE_M) -> float:
    """Area A_h [m^2] of one person's cylinder, diameter = intimate distance [m]."""
    if intimate <= 0.0:
        raise ValueError(f"intimate distance must be positive, got {intimate}")
    return float(np.pi * (intimate / 2.0) ** 2)


def instant_probabilities(counts: np.ndarray | list[int] | tuple[int, ...], area: float,
                          intimate: float = INTIMATE_M) -> np.ndarray:
    """P_k = min(n_k A_h, A) / A (K,) for a count series (K,) in a cluster of area A [m^2]."""
    n = np.asarray(counts, dtype=float)
    if n.ndim != 1 or n.size == 0:
        raise ValueError("counts must be a non-empty 1-D series of people counts")
    if not np.all(np.isfinite(n)) or np.any(n < 0):
        raise ValueError("counts must be finite and non-negative")
    if not np.isfinite(area) or area <= 0.0:
        raise ValueError(f"cluster area must be positive, got {area}")
    return np.minimum(n * person_area(intimate), area) / area


def cluster_probability(counts: np.ndarray | list[int] | tuple[int, ...], area: float,
                        intimate: float = INTIMATE_M) -> float:
    """Occupancy probability in [0, 1] of a cluster: the mean of P_k over the series."""
    return float(np.clip(np.mean(instant_probabilities(counts, area, intimate)), 0.0, 1.0))


def combine_probabilities(ps: np.ndarray, axis: int | None = 0) -> np.ndarray | float:
    """Combine overlapping independent probabilities: ``1 - prod(1 - p)`` along axis.

    ``axis=None`` combines every element. Values must lie in [0, 1]; an empty axis
    gives 0 (no cluster, no occupancy).
    """
    p = np.asarray(ps, dtype=float)
    if np.any(~np.isfinite(p)) or np.any((p < 0.0) | (p > 1.0)):
        raise ValueError("probabilities must lie in [0, 1]")
    out = 1.0 - np.prod(1.0 - p, axis=axis)
    out = np.clip(out, 0.0, 1.0)
    return float(out) if np.ndim(out) == 0 else out


def proxemic_zone_index(distance: np.ndarray | float) -> np.ndarray | int:
    """Zone index (0 intimate, 1 personal, 2 social, 3 public) of distances [m]."""
    d = np.asarray(distance, dtype=float)
    if np.any(d < 0) or np.any(np.isnan(d)):
        raise ValueError("distances must be non-negative")
    idx = np.searchsorted(_EDGES, d, side="right")
    return int(idx) if idx.ndim == 0 else idx


def proxemic_zone(distance: float) -> str:
    """Hall's zone name of a distance [m]: intimate, personal, social or public."""
    return ZONES[int(proxemic_zone_index(float(distance)))]
