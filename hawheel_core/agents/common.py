"""Shared helpers of the crowd wrappers: argument checks and wall geometry."""

from __future__ import annotations

import numpy as np


def as_points(a: np.ndarray, name: str, m: int | None = None) -> np.ndarray:
    """``a`` as a float array (m, 2); a clear ValueError otherwise."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (m, 2), got {arr.shape}")
    if m is not None and arr.shape[0] != m:
        raise ValueError(f"{name} must have {m} rows, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr.copy()


def as_vec2(a: np.ndarray, name: str) -> np.ndarray:
    """``a`` as a finite float vector (2,)."""
    arr = np.asarray(a, dtype=float).reshape(-1)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite vector of 2 values, got {a!r}")
    return arr


def signed_area(poly: np.ndarray) -> float:
    """Shoelace signed area [m^2] of a polygon (n, 2); > 0 when counter-clockwise."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def wall_polygons_ccw(walls: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Wall polygons as float (n, 2) arrays, counter-clockwise (RVO2's convention)."""
    out = []
    for i, w in enumerate(walls):
        p = np.asarray(w, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
            raise ValueError(f"wall {i} must be a polygon (n >= 2, 2), got {p.shape}")
        if p.shape[0] >= 3 and signed_area(p) < 0.0:
            p = p[::-1]
        out.append(p.copy())
    return tuple(out)


def polygon_segments(walls: tuple[np.ndarray, ...]) -> np.ndarray:
    """Edges (e, 2, 2) [m] of closed wall polygons (a 2-vertex wall is one segment)."""
    segs = []
    for p in wall_polygons_ccw(walls):
        if p.shape[0] == 2:
            segs.append(p[None])
            continue
        segs.append(np.stack([p, np.roll(p, -1, axis=0)], axis=1))
    if not segs:
        return np.zeros((0, 2, 2))
    return np.concatenate(segs, axis=0)


class CrowdState:
    """Read-only views shared by the crowd wrappers: they keep ``_pos`` and ``_vel``."""

    _pos: np.ndarray
    _vel: np.ndarray

    @property
    def positions(self) -> np.ndarray:
        """Current positions (m, 2) [m]."""
        return self._pos.copy()

    @property
    def velocities(self) -> np.ndarray:
        """Current velocities (m, 2) [m/s]."""
        return self._vel.copy()
