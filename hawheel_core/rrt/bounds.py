"""Admissible, consistent lower bounds of cost-to-go and cost-to-come on the lattice.

Every primitive k moves the chair by the lattice displacement ``d_k`` (metres) and
costs ``cost_k + w_p crowd >= cost_k`` (crowd >= 0, w_p >= 0). Let

    rate = max_k |d_k| / cost_k            [m per cost unit]

(the most ground a primitive covers per unit of cost; ``rate <= v_max`` because the
cost integrand ``1 + r_a a^2 + r_w w^2 >= 1`` makes ``cost_k >= duration_k``). A chain
of edges from x to a goal state y costs at least ``sum |d_k| / rate >= |y - x| / rate``
(triangle inequality), so

    h(x) = dist(x, goal rectangle) / rate,     g_lb(x) = |x - start| / rate

never overestimate the cost-to-go and the cost-to-come. Both are consistent: for an
edge x -> x' by k, ``h(x) <= cost_k + h(x')`` since a distance to a set is 1-Lipschitz.

Uses: the exact search's A* heuristic, and RRT*'s branch-and-bound pruning (a state
with ``g_lb(x) + h(x) >= c_best`` or a candidate with ``cost-to-come + edge + h >= c_best``
cannot improve the best goal cost ``c_best``, so it is not evaluated).
"""

from __future__ import annotations

import numpy as np

from hawheel_core.primitives.types import PrimitiveTable
from hawheel_core.rrt.lattice import Lattice


def cost_rate(lat: Lattice, table: PrimitiveTable, v_max: float | None = None) -> float:
    """``max_k |d_k| / cost_k`` [m per cost unit], capped by ``v_max`` when given."""
    disp = np.hypot(table.dx.astype(float), table.dy.astype(float)) * lat.cell
    cost = np.asarray(table.cost, dtype=float)
    ok = cost > 0
    rate = float(np.max(disp[ok] / cost[ok])) if ok.any() else np.inf
    if v_max is not None and v_max > 0:
        rate = min(rate, float(v_max))
    if not np.isfinite(rate) or rate <= 0:
        return np.inf
    return rate


def goal_bound(lat: Lattice, center, size, rate: float) -> np.ndarray:
    """(n_pos,) h: distance [m] from each lattice position to the goal rectangle / rate,
    deflated by 1e-6 (relative) so float32 rounding of edge costs keeps it admissible."""
    xy = lat.pos_xy(np.arange(lat.n_pos))
    cx, cy = center
    w, h = size
    dx = np.maximum(np.abs(xy[:, 0] - cx) - w / 2, 0.0)
    dy = np.maximum(np.abs(xy[:, 1] - cy) - h / 2, 0.0)
    return np.hypot(dx, dy) / rate * (1.0 - 1e-6)


def start_bound(lat: Lattice, start_state: int, rate: float) -> np.ndarray:
    """(n_pos,) g_lb: distance [m] from the start position / rate (deflated like h)."""
    xy = lat.pos_xy(np.arange(lat.n_pos))
    s = lat.pos_xy(start_state // lat.hs)[0]
    return np.hypot(xy[:, 0] - s[0], xy[:, 1] - s[1]) / rate * (1.0 - 1e-6)
