"""Segmentation: a planned trajectory becomes the MPC's waypoints (SPEC section 6).

Along the dense samples of the plan, a waypoint every ``spacing`` metres of path
length s (arc length of the sampled positions, the first at s = spacing), then the
final position. Intermediate waypoints leave the heading free (NaN); the final one
carries ``final_heading`` when the goal asks for one (else NaN). A last
intermediate waypoint closer than ``spacing / 2`` to the end is dropped, so the
final approach is never a tiny step.
"""

from __future__ import annotations

import numpy as np


def segment(samples: np.ndarray, spacing: float = 1.0,
            final_heading: float | None = None) -> np.ndarray:
    """Waypoints (w, 3) x, y [m], heading [rad] (NaN = free) from (q, >=3) samples whose
    columns 1, 2 are x, y [m] (``Plan.samples`` layout: t, x, y, heading, speed)."""
    if spacing <= 0:
        raise ValueError("segment spacing must be positive")
    s = np.asarray(samples, dtype=float)
    if s.ndim != 2 or s.shape[0] == 0:
        return np.zeros((0, 3))
    xy = s[:, 1:3]
    seg = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(arc[-1])
    marks = np.arange(spacing, total, spacing)
    if marks.size and total - marks[-1] < spacing / 2:
        marks = marks[:-1]
    pts = np.stack([np.interp(marks, arc, xy[:, 0]), np.interp(marks, arc, xy[:, 1])], axis=1)
    end = np.array([[xy[-1, 0], xy[-1, 1]]])
    heading = np.full((marks.size + 1, 1), np.nan)
    if final_heading is not None:
        heading[-1, 0] = final_heading
    return np.concatenate([np.concatenate([pts, end], axis=0), heading], axis=1)
