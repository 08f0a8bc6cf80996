"""One planning problem on the lattice, shared by RRT* MP and the exact search.

It bundles the lattice, the primitive index, the edge model (collision + crowd
cost), the free and goal states and the start state, and turns a found chain of
(state, primitive) into a ``trace.Plan`` (dense samples from the database).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hawheel_core.params import GoalRegion, VehicleParams
from hawheel_core.primitives._malloc import release_freed_memory
from hawheel_core.primitives.types import GridSpec, PrimitiveTable
from hawheel_core.rrt.edges import (
    CACHE_LIMIT_BYTES,
    EdgeModel,
    PrimitiveIndex,
    SweptLike,
    build_edge_model,
    build_index,
)
from hawheel_core.rrt.lattice import Lattice, build_lattice, free_state_mask, goal_state_mask


class DatabaseLike(Protocol):
    grid: GridSpec
    table: PrimitiveTable

    def states(self, i: int) -> np.ndarray: ...


class LayersLike(Protocol):
    origin: np.ndarray
    resolution: float
    occupancy: np.ndarray
    probability: np.ndarray


@dataclass
class Problem:
    """Everything a lattice search needs, as arrays."""

    lat: Lattice
    table: PrimitiveTable
    index: PrimitiveIndex
    edges: EdgeModel
    free: np.ndarray
    """(n_states,) bool."""
    free_states: np.ndarray
    """Flat indices of the free states."""
    goal: np.ndarray
    """(n_states,) bool."""
    goal_states: np.ndarray
    start: int
    goal_region: GoalRegion


@dataclass(frozen=True)
class SearchResult:
    """A chain of lattice states found by a search, and what the search did."""

    found: bool
    states: np.ndarray
    """Lattice states (m,) from start to goal."""
    prims: np.ndarray
    """Primitive ids (m - 1,) of the edges."""
    cost: float
    anytime: np.ndarray
    """(iteration, seconds, best cost) rows, one per improvement."""
    iterations: int
    tree_nodes: int
    seconds: float
    tree_edges: np.ndarray
    """(e, 2) parent state, child state of the search tree."""
    pruned: int = 0
    """RRT*: iterations whose sample lay outside the informed set (no work done)."""
    evaluated: int = 0
    """Edges whose collision / crowd cost was computed (not from the cache)."""


def build_problem(bounds: np.ndarray, layers: LayersLike, db: DatabaseLike, swept: SweptLike,
                  vehicle: VehicleParams, start_pose: np.ndarray, start_speed: float,
                  goal_region: GoalRegion, *, w_p: float, crowd_cost: str = "exposure",
                  n_sigma: int = 10, cache_limit: int = CACHE_LIMIT_BYTES,
                  beat: Callable[[], None] | None = None) -> Problem:
    """Prepare the lattice search of one map; ValueError on a blocked start or an empty goal.
    Freed temporaries go back to the system from here on (``primitives._malloc``). The
    planner warms its searches for the problem (``planner.warm_up``). ``beat()`` is
    called after each step (progress without a fraction)."""
    tick = beat if beat is not None else _no_beat
    release_freed_memory()
    lat = build_lattice(bounds, db.grid)
    origin = np.asarray(layers.origin, dtype=float)
    res = float(layers.resolution)
    tick()
    free = free_state_mask(lat, layers.occupancy, origin, res, vehicle, tick)
    tick()
    goal = goal_state_mask(lat, goal_region, free)
    if not goal.any():
        raise ValueError("the goal region holds no free lattice state")
    p = np.asarray(start_pose, dtype=float)
    start = lat.nearest_state(float(p[0]), float(p[1]), float(p[2]), float(start_speed))
    if not free[start]:
        x, y, th, v = lat.state_values(start)[0]
        raise ValueError(f"the start lattice state ({x:.2f}, {y:.2f}, {th:.2f} rad) is "
                         "not free: the footprint touches an obstacle")
    edges, index = _edges_for(lat, layers, origin, res, db, swept, w_p=w_p, mode=crowd_cost,
                              n_sigma=n_sigma, cache_limit=cache_limit, tick=tick)
    pb = Problem(lat=lat, table=db.table, index=index, edges=edges,
                 free=free, free_states=np.flatnonzero(free).astype(np.int64), goal=goal,
                 goal_states=np.flatnonzero(goal).astype(np.int64), start=start,
                 goal_region=goal_region)
    return pb


def _no_beat() -> None:
    pass


#: The last (key, held objects, edge model, index): the workbench plans the same map
#: repeatedly; its edge model (and the edges it already evaluated) is reused.
_EDGES: list[tuple] = []


def _edges_for(lat: Lattice, layers: LayersLike, origin: np.ndarray, res: float,
               db: DatabaseLike, swept: SweptLike, *, w_p: float, mode: str, n_sigma: int,
               cache_limit: int,
               tick: Callable[[], None] = _no_beat) -> tuple[EdgeModel, PrimitiveIndex]:
    """Edge model and primitive index of a map, reused when the map arrays, lattice,
    database, swept cells and cost parameters equal those of the previous call."""
    h = hashlib.blake2b(digest_size=16)
    for a in (layers.occupancy, layers.probability):
        arr = np.ascontiguousarray(a)
        h.update(str((arr.shape, arr.dtype.str)).encode())
        h.update(arr.tobytes())
    key = (h.hexdigest(), tuple(np.asarray(origin, float).tolist()), float(res),
           float(lat.cell), float(lat.x0), float(lat.y0), lat.nx, lat.ny, lat.pad,
           lat.headings.tobytes(), lat.speeds.tobytes(), id(db.table), id(swept), float(w_p), mode,
           int(n_sigma), int(cache_limit))
    if _EDGES and _EDGES[0][0] == key and _EDGES[0][1][0] is db.table \
            and _EDGES[0][1][1] is swept:
        return _EDGES[0][2], _EDGES[0][3]
    _EDGES.clear()
    tick()
    edges = build_edge_model(lat, layers.occupancy, layers.probability, origin, res,
                             db.table, swept, w_p=w_p, mode=mode, n_sigma=n_sigma,
                             states=db.states, cache_limit=cache_limit, beat=tick)
    tick()
    index = build_index(lat, db.table)
    tick()
    _EDGES.append((key, (db.table, swept), edges, index))
    release = getattr(swept, "release_pages", None)
    if release is not None:   # the cells were read for the run geometry: drop them
        release()
    return edges, index


def edge_cidx(pb: Problem, states: np.ndarray, prims: np.ndarray) -> np.ndarray:
    """Cache indices of the edges leaving ``states[:-1]`` by ``prims``."""
    pos = np.asarray(states[:-1], dtype=np.int64) // pb.lat.hs
    return pos * pb.edges.n + np.asarray(prims, dtype=np.int64)


def dense_samples(pb: Problem, db: DatabaseLike, states: np.ndarray,
                  prims: np.ndarray) -> np.ndarray:
    """(q, 5) t, x, y, heading, speed along the chain, from the database's sampled states."""
    if len(prims) == 0:
        v = pb.lat.state_values(states[:1])
        return np.concatenate([[[0.0]], v], axis=1) if len(states) else np.zeros((0, 5))
    xy = pb.lat.pos_xy(np.asarray(states[:-1]) // pb.lat.hs)
    rows = []
    t0 = 0.0
    for q, k in enumerate(prims):
        st = np.array(db.states(int(k)), dtype=float)
        st[:, 0] += t0
        st[:, 1] += xy[q, 0]
        st[:, 2] += xy[q, 1]
        rows.append(st if q == 0 else st[1:])
        t0 = float(st[-1, 0])
    return np.concatenate(rows, axis=0)
