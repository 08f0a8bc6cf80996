"""Narrow passages: where the walkers' personal gap is not ramped (issue 15, beyond the
thesis).

With ``personal_gap_ramp`` > 0 a walker's soft gap is demanded in full only far along
the horizon (``passing.soft_gaps``). Between walls (:func:`between_walls`: a corridor, a
door) that let a plan keeping ahead of a counter-flow stay feasible, and the walkers
herded the chair back down the corridor (corridor 20222, 20262: it turned, drove back
ahead of them, out of the corridor's end, and timed out). There (``mpc.narrow_passage``)
a walker's gap is demanded from the next step, as without the ramp: the chair's
candidates give way beside them. Details: ``docs/internals.md`` (Passing sides).
"""

from __future__ import annotations

import numpy as np

from hawheel_core import geometry

#: Two wall points around P count as on opposite sides when their directions from P are
#: more than acos(OPPOSITE_COS) apart (120 degrees), -1 .. 0.
OPPOSITE_COS = -0.5


def between_walls(xi0: np.ndarray, segs: np.ndarray, reach: float) -> bool:
    """Is P at ``xi0`` (2,) [m] between walls: the nearest points of two wall edges
    ``segs`` (W, 2, 2) within ``reach`` [m] of P on opposite sides of it (directions
    more than 120 degrees apart: a corridor, a door, not a wall ahead)?"""
    if len(segs) < 2 or reach <= 0.0:
        return False
    q, d = geometry.closest_point_segment(np.asarray(xi0, float)[None, :], segs[:, 0],
                                          segs[:, 1])
    near = (d <= reach) & (d > 1e-9)
    if np.count_nonzero(near) < 2:
        return False
    e = (q[near] - xi0) / d[near, None]
    return bool((e @ e.T).min() < OPPOSITE_COS)
