"""``plan(world, params, db, rng)``: build the lattice problem of a world and search it.

``planner: rrt`` runs RRT* MP (``rrt_star``), ``planner: lattice`` the exact A*
(``exact``); both return a ``trace.Plan`` with the lattice path, the dense
samples from the database, the MPC waypoints (``segment``), and for RRT* the tree
(chords parent -> child) and the anytime curve. ``progress(fraction)`` hears of
every preparation step and chunk (``Ticker``), then of the search's iterations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hawheel_core.params import GlobalPlannerParams
from hawheel_core.rrt.bounds import prepare as prepare_bounds
from hawheel_core.rrt.exact import exact_search
from hawheel_core.rrt.problem import (
    DatabaseLike,
    LayersLike,
    Problem,
    SearchResult,
    build_problem,
    dense_samples,
    edge_cidx,
)
from hawheel_core.rrt.rrt_star import flat_index, rrt_star
from hawheel_core.segment import segment
from hawheel_core.trace import Plan
from hawheel_core.world import World

#: Share of ``plan``'s progress given to preparing the problem and the bounds (the
#: rest follows the search's iterations).
PREPARE_SHARE = 0.5
#: The preparation's k-th step reports ``PREPARE_SHARE k / (k + TICK_SCALE)``.
TICK_SCALE = 60


class Ticker:
    """Progress of a plan: ``tick()`` after each preparation step or chunk reports a
    growing fraction below ``PREPARE_SHARE`` (the number of steps is not known ahead);
    ``search(f)`` maps the search's fraction f onto the rest of the bar."""

    def __init__(self, progress: Callable[[float], None]) -> None:
        self.progress, self.ticks = progress, 0

    def tick(self) -> None:
        self.ticks += 1
        self.progress(PREPARE_SHARE * self.ticks / (self.ticks + TICK_SCALE))

    def search(self, frac: float) -> None:
        self.progress(PREPARE_SHARE + (1.0 - PREPARE_SHARE) * float(frac))


def problem_for_world(world: World, params: GlobalPlannerParams, db: DatabaseLike, *,
                      swept=None, layers: LayersLike | None = None,
                      beat: Callable[[], None] | None = None) -> Problem:
    """The lattice problem of ``world`` (layers from ``maps``, swept cells from the DB);
    ``beat()`` after each step."""
    if layers is None:
        from hawheel_core.maps import build_layered_map

        layers = build_layered_map(world)
    vehicle = world.robot.vehicle
    if swept is None:
        from hawheel_core.primitives.footprint import swept_cells

        swept = swept_cells(db, float(layers.resolution), vehicle)
    pb = build_problem(world.map.bounds, layers, db, swept, vehicle, world.robot.pose,
                       params.start_speed, params.goal_region, w_p=params.w_p,
                       crowd_cost=params.crowd_cost, n_sigma=params.n_sigma, beat=beat)
    warm_up(pb, beat)
    return pb


def warm_up(pb: Problem, beat: Callable[[], None] | None = None) -> None:
    """Set-up that depends on the database and lattice, not on the search, done before
    any timed search: the bounds' tables (``bounds.prepare``) and the compiled RRT* loop
    for this problem's array types (the edge model's warm-up cannot know the index's
    dtypes); ``beat()`` after each step."""
    em = pb.edges
    prepare_bounds(pb.lat, pb.table, em, beat)
    if em.kern is None or not em.compiled:
        return
    from hawheel_core.rrt import treekernel as tk

    tk.warm(em.kern, np.int32 if em.hkeys is None else em.hkeys.dtype, flat_index(pb),
            em.prim_cost)
    if beat is not None:
        beat()


def search(pb: Problem, params: GlobalPlannerParams, v_max: float, rng: np.random.Generator,
           *, iterations: int | None = None, planner: str | None = None,
           progress: Callable[[float], None] | None = None,
           beat: Callable[[], None] | None = None) -> SearchResult:
    """Run the planner named by ``planner`` (default ``params.planner``); RRT* calls
    ``beat()`` while working out its bounds, then ``progress`` per chunk."""
    name = planner or params.planner
    if name == "lattice":
        return exact_search(pb, v_max=v_max, time_limit=params.time_limit)
    if name != "rrt":
        raise ValueError(f"unknown planner {name!r} (rrt or lattice)")
    n_iter = int(iterations if iterations is not None else params.iterations)
    if n_iter < 1:
        raise ValueError("iterations must be >= 1")
    return rrt_star(pb, n_iter, rng, goal_bias=params.goal_bias, gamma=params.gamma,
                    time_limit=params.time_limit, progress=progress, beat=beat)


def to_plan(pb: Problem, res: SearchResult, db: DatabaseLike, params: GlobalPlannerParams,
            planner: str) -> Plan:
    """The ``trace.Plan`` of a search result."""
    lat = pb.lat
    segs = np.zeros((0, 2, 2))
    if res.tree_edges.shape[0]:
        a = lat.pos_xy(res.tree_edges[:, 0] // lat.hs)
        b = lat.pos_xy(res.tree_edges[:, 1] // lat.hs)
        segs = np.stack([a, b], axis=1)
    common = dict(tree_segments=segs, anytime=res.anytime, planner=planner,
                  seconds=res.seconds, iterations=res.iterations, tree_nodes=res.tree_nodes)
    if not res.found:
        return Plan(found=False, path=np.zeros((0, 4)), samples=np.zeros((0, 5)),
                    waypoints=np.zeros((0, 3)), cost=float("inf"), crowd_cost=float("inf"),
                    duration_s=float("inf"), **common)
    path = lat.state_values(res.states)
    samples = dense_samples(pb, db, res.states, res.prims)
    cidx = edge_cidx(pb, res.states, res.prims)
    crowd = float(pb.edges.crowd(cidx).sum()) if cidx.size else 0.0
    duration = float(np.sum(pb.table.duration[res.prims])) if res.prims.size else 0.0
    heading = pb.goal_region.heading
    if heading is not None and samples.shape[0]:
        heading = float(samples[-1, 3])
    waypoints = segment(samples, params.segment_spacing, heading)
    return Plan(found=True, path=path, samples=samples, waypoints=waypoints,
                cost=float(res.cost), crowd_cost=crowd, duration_s=duration, **common)


def plan(world: World, params: GlobalPlannerParams, db: DatabaseLike,
         rng: np.random.Generator, progress: Callable[[float], None] | None = None, *,
         swept=None, layers: LayersLike | None = None, planner: str | None = None,
         iterations: int | None = None) -> Plan:
    """Plan from the world's robot pose to ``params.goal_region`` on the layered map;
    ``progress`` as ``Ticker`` reports it."""
    ticker = None if progress is None else Ticker(progress)
    beat = None if ticker is None else ticker.tick
    pb = problem_for_world(world, params, db, swept=swept, layers=layers, beat=beat)
    name = planner or params.planner
    res = search(pb, params, float(db.grid.v_max), rng, iterations=iterations, planner=name,
                 progress=None if ticker is None else ticker.search, beat=beat)
    return to_plan(pb, res, db, params, name)
