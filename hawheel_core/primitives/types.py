"""What the planner sees of a motion-primitive database (SPEC section 5).

A primitive goes from a lattice state (0, 0, heading index hs, speed index vs) to
(dx, dy, he, ve): dx, dy in lattice cells (``grid.cell`` metres each). The database
answers every pair of the full grid; per-primitive heavy data (sampled states,
swept cells) is stored for the symmetry representatives only and mapped through
the symmetry at lookup (``rep`` and ``sym``).

Contract shared by ``primitives/`` (producer) and ``rrt/`` (consumer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    """The state lattice of a database."""

    cell: float
    """Lattice cell [m]."""
    extent: int
    """End positions span [-extent, extent]^2 lattice cells, origin excluded."""
    headings: np.ndarray
    """Heading values (H,) [rad], uniformly spaced from 0."""
    speeds: np.ndarray
    """Speed values (S,) [m/s], increasing."""
    a_max: float
    """Acceleration bound [m/s^2] (symmetric)."""
    w_max: float
    """Angular speed bound [rad/s] (symmetric)."""
    v_max: float
    """Speed bound [m/s]; 0 <= v <= v_max."""
    r_a: float
    """Weight of a^2 in the cost."""
    r_w: float
    """Weight of w^2 in the cost."""
    profile: str = "custom"
    t_max: float = 10.0
    """Longest primitive [s] (added by the builder: without a duration cap every pair is
    feasible, see ``primitives/tpbvp.py``)."""


@dataclass(frozen=True)
class PrimitiveTable:
    """Every stored primitive of the full grid, as flat arrays (n,)."""

    start_heading: np.ndarray
    """Start heading index (n,) int."""
    start_speed: np.ndarray
    """Start speed index (n,) int."""
    dx: np.ndarray
    """End x offset (n,) int [lattice cells]."""
    dy: np.ndarray
    """End y offset (n,) int [lattice cells]."""
    end_heading: np.ndarray
    """End heading index (n,) int."""
    end_speed: np.ndarray
    """End speed index (n,) int."""
    cost: np.ndarray
    """Primitive cost integral (1 + r_a a^2 + r_w w^2) dt (n,) float64."""
    duration: np.ndarray
    """Duration (n,) float64 [s]."""
    rep: np.ndarray
    """Index (n,) int of the representative primitive whose data this one maps."""
    sym: np.ndarray
    """Symmetry element (n,) int in 0..7: rotation by sym % 4 quarter turns after a
    mirror about the x axis when sym >= 4."""

    @property
    def n(self) -> int:
        """Number of primitives."""
        return int(self.cost.shape[0])
