"""The controller's mutable state and its QP structure (thesis 4.5).

:class:`ControllerWorkspace` is the only state of the MPC: the warm solver, the QP
structure with its slot capacities, the previous solution and the last command, the
passing-side state and the reference's progress. :func:`setup` (re)builds the QP when
a capacity grows; the warm-start shift maps every per-step block one step ahead.
"""

from __future__ import annotations

import collections
import copy
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hawheel_core import blas
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import identity as mident
from hawheel_core.mpc import passing as mpass
from hawheel_core.mpc import pose as posectl
from hawheel_core.mpc import predict as mpredict
from hawheel_core.mpc import reaction as mreact
from hawheel_core.mpc import reference as mref
from hawheel_core.mpc import rows as mrows
from hawheel_core.mpc.problem import QpLayout, QpStructure, varying_hessian
from hawheel_core.mpc.solver import QpWorkspace, make_workspace
from hawheel_core.params import MpcParams, VehicleParams

SLACK_TOL = 1e-3  # s_pos, s_acc [-, m/s] above this count as slack use
L1_TOL = 2e-3  # e [m] above this counts as a violation (above OSQP's tolerance)
MAX_SLOTS = 64  # hard cap of pedestrian + fixed-obstacle slots
#: Exact-penalty weight of wall slots in units of ``l1_weight`` (``setup``).
WALL_L1_FACTOR = 10.0


@dataclass
class ControllerWorkspace:
    """Mutable controller state (the warm solver, previous solution, last command)."""

    params: MpcParams
    vehicle: VehicleParams
    waypoints: np.ndarray
    """(w, 3) x, y [m], heading [rad] or NaN."""
    max_obstacles: int
    """Pedestrian + fixed obstacle slots (grows on demand, each growth is a new setup)."""
    wall_slots: int
    """Wall slots (grows on demand up to ``params.max_walls``)."""
    obstacle_range: float
    """Point obstacles farther than this from P [m] are left out."""
    backend: str
    solver_settings: dict = field(default_factory=dict)
    """Backend setting overrides (e.g. OSQP ``eps_abs``)."""
    midpoint: bool = False
    """Map u to (v, w) with T^-1 at the mid-step heading (see :func:`command_from_u`);
    off by default (the thesis's T(theta)^-1, and the applied P velocity the metrics
    use is T(theta) [v, w] at the start of the step)."""
    qp: QpWorkspace = field(init=False)
    struct: QpStructure = field(init=False)
    u_prev: np.ndarray = field(init=False)
    """Previous solution's inputs (N, 2) [m/s]."""
    x_prev: np.ndarray | None = None
    y_prev: np.ndarray | None = None
    u_last: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """Last applied P velocity (2,) [m/s]."""
    waypoint_index: int = 0
    phase: int = posectl.PHASE_MPC
    setups: int = 0
    steps: int = 0
    failed_steps: int = 0
    violation_steps: int = 0
    slack_steps: int = 0
    guard_steps: int = 0
    """Steps whose command the sweep guard changed (``mpc.sweep.guard_step``)."""
    guard_held: int = 0
    """Steps the sweep guard has held the chair at rest since it last let the QP's own
    command pass (``mpc.unstick_after``)."""
    creep: int = 0
    """The held chair's creep under way (``mpc.sweep``): its steps so far, signed by its
    way (+ forward, - back); 0: none."""
    fault_steps: int = 0
    """Steps whose command the fault guard changed (``mpc.evade.fault_guard``)."""
    v_last: float = 0.0
    """C's forward speed [m/s] of the last applied command (``mpc.speed_ramp``)."""
    w_last: float = 0.0
    """C's turn rate [rad/s] of the last applied command (``mpc.turn_jerk``)."""
    chair_vel: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    """C's planar velocity (2, 2) [m/s] of the last two commands, newest first
    (``mpc.shaper``)."""
    people_history: mpredict.History = field(default_factory=lambda: mpredict.History(0.0))
    """People's observed positions (``mpc.predict``; kept with ``predict_blend`` > 0)."""
    reactions: mreact.Reactions = field(default_factory=lambda: mreact.Reactions(1.0))
    """Each walker's evidence of giving way (``mpc.reaction``; kept with ``react_share`` > 0)."""
    react: np.ndarray | None = None
    identities: mident.Identities = field(default_factory=mident.Identities)
    """The last step's people and their ids (``mpc.identity``)."""
    person_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """This step's memory key of each person (m,): their id (``mpc.identity.person_ids``)
    or their row (``mpc.person_memory``)."""
    """Which of this step's people (m,) give way (``reaction.reacts``); None: not estimated."""
    _walls_src: tuple | None = None
    _walls: cons.PreparedWalls | None = None
    _shift_x: np.ndarray | None = None
    _slot_of: dict = field(default_factory=dict)
    _speed_key: tuple | None = None
    _wall_slot_of: dict = field(default_factory=dict)
    _shift_y: np.ndarray | None = None
    _segs_src: tuple | None = None
    _segs: np.ndarray | None = None
    compiled_rows: bool = True
    """``footprint: rectangle``: build the position rows with the compiled kernel
    (``mpc.rows_kernel``, bit-identical QP inputs), and the passing candidates' side rows
    with ``mpc.passing_kernel`` (any footprint); False: the numpy functions."""
    rows_cache: mrows.RowsCache = field(init=False)
    """The position rows' shared constants and active-row cache (``mpc.rows``)."""
    heading: float = 0.0
    """Heading [rad] of the pose of the current step."""
    passing: mpass.PassingState = field(default_factory=mpass.PassingState)
    """Committed passing sides (``mpc.passing``)."""
    decision: mpass.Decision | None = None
    """The passing decision of the last step (None: no threat)."""
    traj: mref.Trajectory | None = None
    """P's reference trajectory (``mpc.reference: trajectory`` with a plan), else None."""
    progress: float = 0.0
    """The chair's progress along ``traj`` [s of plan time] (``reference.synchronise``)."""
    wp_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Plan time [s] at which ``traj`` passes each waypoint."""
    ref_front: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None
    """Builds (once) P's reference (N+1, 2) [m] and velocities (N, 2) [m/s] for a
    candidate passing in front of a walker (``mpc.decide``; led by
    ``reference.FRONT_LEAD_STEPS``); None without a plan or with the guide's reference."""
    line: mref.LineState = field(default_factory=mref.LineState)
    """The line reference's speed and stall state (``mpc.reference: line``, no plan)."""
    aim: np.ndarray | None = None
    """P's reference at the horizon's end this step (2,) [m]: where the chair is asked to
    go (``passing.relative_frame`` for a slow chair); None before the first step."""


#: Set-up QP structures and solvers by (params, capacities, backend, settings), the
#: most recently used last (``setup`` copies them; at most :data:`TEMPLATES_KEPT`).
_TEMPLATES: collections.OrderedDict = collections.OrderedDict()
TEMPLATES_KEPT = 16


def _build(p: MpcParams, max_obstacles: int, wall_slots: int, backend: str,
           settings: dict) -> tuple[QpStructure, QpWorkspace]:
    """A new QP structure for the capacities and its solver, set up (the expensive part
    of a slot-capacity growth: patterns, ``P``'s factor, the row products); BLAS on one
    thread, as in the closed loop, so a template's bits do not depend on where it was
    built (a threaded factorisation rounds differently)."""
    with blas.single_threaded():
        return _build_now(p, max_obstacles, wall_slots, backend, settings)


def _build_now(p: MpcParams, max_obstacles: int, wall_slots: int, backend: str,
               settings: dict) -> tuple[QpStructure, QpWorkspace]:
    """:func:`_build` in the current BLAS threading. OSQP polishes its answer when the
    Hessian varies per step (``mpc.turn_cost``): the jerk costs then set the problem's
    scale, and at the default relative tolerance the plan stops short of the goal or
    overshoots it."""
    layout = QpLayout(p.horizon, max_obstacles + wall_slots, cons.n_speed_rows(p),
                      first_slack=p.first_slack_weight > 0.0)
    struct = QpStructure(p, layout)
    # Walls are rigid, a person's box is a prediction: when no plan keeps clear of both,
    # the exact penalty gives up a person's row before a wall's.
    struct.q[layout.i_e + max_obstacles:] = WALL_L1_FACTOR * p.l1_weight
    coef, lo, hi = cons.speed_rows(p, np.zeros((p.horizon, 2)), True)
    struct.set_speed_rows(coef, lo, hi)
    if backend == "osqp" and varying_hessian(p):
        settings = {"polishing": True, **settings}
    qp = make_workspace(backend, p.max_iter, p.time_limit, **settings)
    qp.setup(struct.P, struct.q, struct.a_matrix(), struct.l, struct.u)
    # P's velocities u(i) sum to its positions: the position rows are short over the sums
    prev = np.full(layout.n, -1, dtype=np.int64)
    prev[2:2 * layout.horizon] = np.arange(2 * layout.horizon - 2)
    qp.prefix_chains(prev)
    return struct, qp


def _template_key(ws: ControllerWorkspace, max_obstacles: int, wall_slots: int) -> tuple | None:
    """The template cache's key (None: not cached; OSQP's solver is not copyable)."""
    if ws.backend != "activeset":
        return None
    try:
        key = (ws.params, max_obstacles, wall_slots, ws.backend,
               tuple(sorted(ws.solver_settings.items())))
        hash(key)
    except TypeError:
        return None
    return key


def _structure_and_solver(ws: ControllerWorkspace, max_obstacles: int, wall_slots: int,
                          keep: bool = True) -> tuple[QpStructure, QpWorkspace] | None:
    """Copies of the set-up structure and solver for the capacities, built once per
    process and key (the copies' arrays equal a new setup's to the bit); ``keep``
    False only builds the template (``prepare``)."""
    key = _template_key(ws, max_obstacles, wall_slots)
    if key is None:
        return _build(ws.params, max_obstacles, wall_slots, ws.backend, ws.solver_settings)
    tpl = _TEMPLATES.get(key)
    if tpl is None:
        tpl = _TEMPLATES[key] = _build(ws.params, max_obstacles, wall_slots, ws.backend,
                                       ws.solver_settings)
        while len(_TEMPLATES) > TEMPLATES_KEPT:
            _TEMPLATES.popitem(last=False)
    else:
        _TEMPLATES.move_to_end(key)
    if not keep:
        return None
    memo = {id(ws.params): ws.params}
    return copy.deepcopy(tpl[0], memo), copy.deepcopy(tpl[1], memo)


def prepare(ws: ControllerWorkspace, max_obstacles: int) -> None:
    """Build the template of a larger people capacity ahead (at controller setup), so
    the step whose people outgrow the current one only copies it."""
    _structure_and_solver(ws, max_obstacles, ws.wall_slots, keep=False)


def setup(ws: ControllerWorkspace) -> None:
    """(Re)build the QP for the current slot capacities: the structure and the solver
    (copies of a per-process template, ``_structure_and_solver``), the applied-command
    history kept, the warm starts dropped, the warm-start shift maps."""
    old = getattr(ws, "struct", None)
    built = _structure_and_solver(ws, ws.max_obstacles, ws.wall_slots)
    assert built is not None
    ws.struct, ws.qp = built
    layout = ws.struct.layout
    if old is not None:
        ws.struct.keep_history(old)
    ws.setups += 1
    ws.x_prev = ws.y_prev = None
    ws.passing.warm = {}
    ws._speed_key = None  # the new structure holds the terminal-step speed rows
    N, S, K = layout.horizon, layout.slots, layout.n_speed
    # Warm-start maps: every per-step block moves one step ahead (last step repeated).
    step = np.minimum(np.arange(N) + 1, N - 1)
    sx = np.arange(layout.n)
    sx[: 2 * N] = (2 * step[:, None] + np.arange(2)[None, :]).reshape(-1)
    sy = np.arange(layout.m)
    sy[: S * N] = (np.arange(S)[:, None] * N + step[None, :]).reshape(-1)
    r = layout.r_speed
    sy[r:r + N * K] = r + (step[:, None] * K + np.arange(K)[None, :]).reshape(-1)
    r = layout.r_acc
    sy[r:r + 4 * N] = r + (4 * step[:, None] + np.arange(4)[None, :]).reshape(-1)
    ws._shift_x, ws._shift_y = sx, sy


def speed_cap(p: MpcParams) -> float:
    """P's speed cap [m/s] ahead: ``v_max``, or the inscribed speed polygon's apothem
    (``polygon`` mode without ``forward_row``)."""
    if p.speed_mode != "polygon" or forward_row(p):
        return p.v_max
    return p.v_max * math.cos(math.pi / p.speed_polygon_sides)


def forward_row(p: MpcParams) -> bool:
    """Whether the speed rows bound P's velocity along the heading by ``v_max`` (``mpc.
    forward_row``; it rides on the reverse row, so needs a finite ``reverse_speed``)."""
    return bool(p.forward_row) and p.speed_mode == "polygon" and math.isfinite(p.reverse_speed)


@functools.lru_cache(maxsize=8)
def shift_index(horizon: int) -> np.ndarray:
    """Indices (N+1,) 1, 2, ..., N-1, N-1, N-1: the previous inputs shifted one step."""
    return np.minimum(np.arange(horizon + 1) + 1, horizon - 1)


def wall_segments(ws: ControllerWorkspace, walls: tuple[np.ndarray, ...]) -> np.ndarray:
    """Edges (S, 2, 2) [m] of the wall polygons (closed; a 2-vertex wall is one segment)."""
    if ws._segs_src is None or len(ws._segs_src) != len(walls) or any(
            a is not b for a, b in zip(ws._segs_src, walls, strict=True)):
        segs = []
        for w in walls:
            q = np.asarray(w, float).reshape(-1, 2)
            if len(q) == 2:
                segs.append(q[None])
            elif len(q) > 2:
                segs.append(np.stack([q, np.roll(q, -1, axis=0)], axis=1))
        ws._segs = np.concatenate(segs) if segs else np.zeros((0, 2, 2))
        ws._segs_src = tuple(walls)
    return ws._segs
