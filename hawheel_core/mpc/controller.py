"""The MPC local planner as the simulator calls it (thesis ch. 4, SPEC 3).

One step (:func:`controller_step`): waypoints and final pose control (4.6, ``mpc.pose``),
P's predicted positions from the shifted previous solution, obstacle slots (people at
constant velocity, fixed obstacles, the nearest walls), half-planes (4.4,
``mpc.constraints``, built by ``mpc.rows``), the QP (4.5, ``mpc.problem``), a warm
solve (``mpc.solver``), then ``(v, w) = T(theta, eps)^-1 u(0)`` (3.1.2). Always a
command: besides the soft tightening slack (4.5.2) every obstacle's rows carry an exact
penalty slack ``e_j >= 0`` weighted ``w1 = l1_weight`` (zero whenever the thesis
problem is feasible; positive = status ``violation``); a failed solve brakes within
``a_max`` (status ``failed``). Beyond the thesis: footprint rows (``mpc.footprint``), the
reach filter (``mpc.reach``), passing sides (``mpc.passing``), evasion and guard
(``mpc.evade``), density speed limits; ``passing_people: 0``, ``people_filter: range``,
``density_speed: 0``, ``evade: off``, ``guard_decel: 0``, ``jerk_weight: 0`` give the
thesis's formulation. The workspace is the only state. Exactness, modes: docs/internals.md.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from hawheel_core import collision, geometry, wall_index, wall_select
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import evade as mevade
from hawheel_core.mpc import footprint as fp
from hawheel_core.mpc import passing as mpass
from hawheel_core.mpc import pose as posectl
from hawheel_core.mpc import reach as mreach
from hawheel_core.mpc import reference as mref
from hawheel_core.mpc import rows as mrows
from hawheel_core.mpc import rows_kernel as rk
from hawheel_core.mpc.problem import QpLayout, QpStructure
from hawheel_core.mpc.solver import QpResult, QpWorkspace, make_workspace
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from hawheel_core.vehicle import fl_matrix, fl_matrix_inv, point_p

STATUS_OK = 0
STATUS_SLACK = 1
STATUS_VIOLATION = 2
STATUS_FAILED = 3
STATUS_TURNING = 4
STATUS_DONE = 5
#: Names of the status codes of :class:`ControlOutput` (index = code).
STATUS_NAMES: tuple[str, ...] = ("ok", "slack", "violation", "failed", "turning", "done")

#: Slot kinds in :attr:`ControlOutput.slot_kind`.
KIND_UNUSED, KIND_PED, KIND_FIXED, KIND_WALL = (
    mrows.KIND_UNUSED, mrows.KIND_PED, mrows.KIND_FIXED, mrows.KIND_WALL)

_SLACK_TOL = 1e-3  # s_pos, s_acc [-, m/s] above this count as slack use
_L1_TOL = 2e-3  # e [m] above this counts as a violation (above OSQP's tolerance)
_MAX_SLOTS = 64  # hard cap of pedestrian + fixed-obstacle slots
#: Exact-penalty weight of wall slots in units of ``l1_weight`` (module docstring).
WALL_L1_FACTOR = 10.0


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


#: Standard deviations of position uncertainty added to a pedestrian box (0 .. 4).
PED_COV_SIGMAS = 2.0
#: Largest growth [m] of a pedestrian box for its position uncertainty (0 .. 1).
PED_COV_MAX_M = 0.3
#: Position std [m] the box already absorbs (a steadily tracked person's) (0 .. 0.3).
PED_COV_FLOOR_M = 0.06


def _cov_growth(cov: np.ndarray) -> np.ndarray:
    """Box growth (m,) [m] for position covariances (m, 2, 2) (``Obstacles.ped_pos_cov``)."""
    c = np.nan_to_num(np.asarray(cov, float).reshape(-1, 2, 2))
    lam = np.linalg.eigvalsh(0.5 * (c + c.transpose(0, 2, 1)))[:, -1] if len(c) else np.zeros(0)
    excess = np.sqrt(np.maximum(lam - PED_COV_FLOOR_M ** 2, 0.0))
    return np.minimum(PED_COV_SIGMAS * excess, PED_COV_MAX_M)


@dataclass(frozen=True)
class ControlOutput:
    """One controller step."""

    v: float
    """Forward speed request [m/s] (before saturation)."""
    w: float
    """Turn rate request [rad/s] (before saturation)."""
    u: np.ndarray
    """Velocity (2,) [m/s] of P requested (u(0))."""
    predicted: np.ndarray
    """Predicted P positions (N+1, 2) [m] (xi(0..N))."""
    status: int
    """Code, see :data:`STATUS_NAMES`."""
    solve_ms: float
    """Wall time of the full step [ms] (constraints + update + solve)."""
    waypoint_index: int
    """Waypoint being regulated to."""
    done: bool
    """Last waypoint (and heading) reached."""
    qp_ms: float = 0.0
    """Wall time of the QP solve alone [ms]."""
    qp_iters: int = 0
    """Solver iterations."""
    qp_status: str = ""
    """Solver status string (``mpc.solver``), empty when no QP was solved."""
    reference: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    """P reference (2,) [m] of this step."""
    halfplane_h: np.ndarray = field(default_factory=_empty2)
    """Unit normals (K, 2) of the active position rows ``h' xi <= l``."""
    halfplane_l: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Limits (K,) [m] (the obstacle's line, before the tightening dl)."""
    halfplane_slot: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Slot (K,) of each row."""
    halfplane_step: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Horizon step i (K,) in 1..N of each row."""
    slot_kind: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(S,) kind per slot: -1 unused, 0 pedestrian, 1 fixed obstacle, 2 wall."""
    slot_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(S,) index into the corresponding :class:`Obstacles` array (or walls tuple)."""
    s_pos: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Position (tightening) slack (S,) in [0, 1]."""
    s_acc: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """Acceleration slack (2,) [m/s]."""
    l1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Exact-penalty slack (S,) [m] (positive = the thesis problem was infeasible)."""
    inside_now: bool = False
    """P is inside an obstacle's polygon at step 0 (a violation without a QP row)."""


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
    (``mpc.rows_kernel``, bit-identical QP inputs); False: the numpy functions."""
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
    line_speed: float = 0.0
    """Speed [m/s] of the line reference's first step (``mpc.reference: line``, no plan)."""


def _setup(ws: ControllerWorkspace) -> None:
    p = ws.params
    layout = QpLayout(p.horizon, ws.max_obstacles + ws.wall_slots, cons.n_speed_rows(p))
    old = getattr(ws, "struct", None)
    ws.struct = QpStructure(p, layout)
    if old is not None:
        ws.struct.keep_history(old)
    # Walls are rigid, a person's box is a prediction: when no plan keeps clear of both,
    # the exact penalty gives up a person's row before a wall's.
    ws.struct.q[layout.i_e + ws.max_obstacles:] = WALL_L1_FACTOR * p.l1_weight
    coef, lo, hi = cons.speed_rows(p, np.zeros((p.horizon, 2)), True)
    ws.struct.set_speed_rows(coef, lo, hi)
    ws.qp = make_workspace(ws.backend, p.max_iter, p.time_limit, **ws.solver_settings)
    ws.qp.setup(ws.struct.P, ws.struct.q, ws.struct.a_matrix(), ws.struct.l, ws.struct.u)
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


def make_controller(params: MpcParams, vehicle: VehicleParams, waypoints: np.ndarray,
                    max_obstacles: int = 4, obstacle_range: float = 10.0,
                    backend: str | None = None, wall_slots: int = 0,
                    solver_settings: dict | None = None,
                    midpoint: bool = False,
                    trajectory: np.ndarray | None = None) -> ControllerWorkspace:
    """A warm controller for ``waypoints`` (w, 3) (x, y [m] of C, heading [rad] or NaN).

    ``max_obstacles`` and ``wall_slots`` are the initial slot capacities; they grow
    when more obstacles are in range (each growth is one new solver setup, counted in
    ``ws.setups``), so the QP carries no more inactive rows than needed.
    ``trajectory``: the plan's samples (``Plan.samples``: t, x, y, heading, speed of C);
    with ``mpc.reference: trajectory`` the horizon tracks it (``mpc/reference.py``),
    else (or without it) the thesis's waypoint regulation.
    """
    if params.eps == 0.0:
        raise ValueError("the MPC needs eps != 0 (feedback linearisation)")
    if params.horizon < 2:
        raise ValueError("the MPC needs a horizon of at least 2 steps")
    if max_obstacles < 1:
        raise ValueError("max_obstacles must be at least 1")
    ws = ControllerWorkspace(params, vehicle, posectl.check_waypoints(waypoints),
                             int(max_obstacles), min(int(wall_slots), params.max_walls),
                             float(obstacle_range),
                             backend or params.backend, dict(solver_settings or {}),
                             bool(midpoint))
    ws.u_prev = np.zeros((params.horizon, 2))
    ws.rows_cache = mrows.make_cache(params, vehicle)
    if trajectory is not None and params.reference in ("trajectory", "line"):
        _attach(ws, mref.trajectory_of(trajectory, params.eps, _speed_cap(params)))
    _setup(ws)
    mrows.warm_kernels(ws)
    wall_select.warm()
    return ws


def _speed_cap(p: MpcParams) -> float:
    """P's speed cap [m/s]: ``v_max``, or the speed polygon's apothem."""
    return p.v_max * (math.cos(math.pi / p.speed_polygon_sides)
                      if p.speed_mode == "polygon" else 1.0)


def _attach(ws: ControllerWorkspace, traj: mref.Trajectory | None) -> None:
    """Track ``traj``: it and the plan time at which it passes each waypoint."""
    ws.traj = traj
    if traj is not None:
        d = np.hypot(traj.c[None, :, 0] - ws.waypoints[:, None, 0],
                     traj.c[None, :, 1] - ws.waypoints[:, None, 1])
        ws.wp_times = traj.t[np.argmin(d, axis=1)]


def _reference(ws: ControllerWorkspace, pose: np.ndarray, xi0: np.ndarray, idx: int
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """P's reference: the waypoint's (2,) (thesis), or per horizon step (N+1, 2) with the
    velocity feed-forward (N, 2) from the plan, re-synchronised to the chair's progress
    and led by the previous prediction (``mpc/reference.py``); steps past the plan's end
    regulate to the final pose (``pose.p_reference``)."""
    p = ws.params
    goal_ref = posectl.p_reference(ws.waypoints[idx, :2], pose, p.eps)
    if ws.traj is None and p.reference == "line":  # no plan: the line to the goal
        ref, u_ref = mref.pursuit(xi0, ws.line_speed, goal_ref, p.horizon, p.tau,
                                  mref.V_SHARE * _speed_cap(p), mref.LINE_ACCEL_SHARE * p.a_max)
        ws.line_speed = float(np.hypot(*u_ref[0]))
        return ref, u_ref
    if ws.traj is None:
        return goal_ref, None
    ws.progress = mref.synchronise(ws.traj, xi0, ws.progress, p.tau)
    # the previous solution's prediction from here (u_prev shifted one step)
    u_sh = ws.u_prev[_shift_index(p.horizon)[: p.horizon]]
    pred = xi0 + p.tau * np.vstack([np.zeros((1, 2)), np.cumsum(u_sh, axis=0)])
    ref, u_ref = mref.horizon(ws.traj, ws.progress, p.horizon, p.tau, pred)
    past = ws.progress + p.tau * np.arange(p.horizon + 1) >= ws.traj.duration - 1e-9
    if past.any():
        ref[past] = posectl.p_reference(ws.waypoints[-1, :2], pose, p.eps)
        u_ref[past[:-1] | past[1:]] = 0.0
    return ref, u_ref


def command_from_u(u: np.ndarray, theta: float, eps: float, tau: float, w_max: float,
                   midpoint: bool = False) -> np.ndarray:
    """(v, w) [m/s, rad/s] for P's velocity ``u`` (2,) [m/s] at heading ``theta``.

    ``T(theta)^-1 u`` makes u P's velocity at the start of the step; P then moves on
    an arc and its displacement over tau misses ``tau u`` by O(tau^2 |u| w). With
    ``midpoint`` T is evaluated at the mid-step heading ``theta + w tau / 2`` (two
    fixed-point passes, w clipped to ``w_max``), so u is P's mean velocity over the
    step to second order (the sample-time half-planes then hold for the real chair
    to within a millimetre instead of a centimetre).
    """
    vw = fl_matrix_inv(theta, eps) @ u
    if midpoint:
        for _ in range(2):
            w = min(max(float(vw[1]), -w_max), w_max)
            vw = fl_matrix_inv(theta + 0.5 * tau * w, eps) @ u
    return vw


def notify_applied(ws: ControllerWorkspace, v: float, w: float, pose: np.ndarray) -> None:
    """Record the command applied after saturation, at ``pose`` (3,) where it started.

    The acceleration rows then use P's (mean, if ``ws.midpoint``) velocity under it.
    """
    th = float(pose[2]) + (0.5 * ws.params.tau * float(w) if ws.midpoint else 0.0)
    ws.u_last = fl_matrix(th, ws.params.eps) @ np.array([v, w], dtype=float)


def _brake(u_last: np.ndarray, dv: float, steps: int) -> np.ndarray:
    """Braking inputs (steps, 2): |u| shrinks by dv per step towards 0."""
    sp = float(np.hypot(u_last[0], u_last[1]))
    if sp <= 0.0:
        return np.zeros((steps, 2))
    mag = np.maximum(sp - dv * np.arange(1, steps + 1), 0.0)
    return (mag / sp)[:, None] * u_last[None, :]


def _assign_slots(prev: dict, keys: list, capacity: int) -> dict:
    """Slot per key (in ``keys`` order): the previous slot if it had one, else a free one."""
    out: dict = {}
    used = set()
    for key in keys:
        s = prev.get(key)
        if s is not None and s < capacity and s not in used:
            out[key] = s
            used.add(s)
    free = (s for s in range(capacity) if s not in used)
    res = {}
    for key in keys:
        res[key] = out[key] if key in out else next(free)
    return res


def _slots(ws: ControllerWorkspace, xi0: np.ndarray, obs: Obstacles
           ) -> tuple[cons.SlotGeometry, np.ndarray, np.ndarray]:
    """Slot geometry and the (kind, index) of every slot."""
    p = ws.params
    N, tau = p.horizon, p.tau
    pp = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    pv = np.asarray(obs.ped_vel, float).reshape(-1, 2)
    if len(pv) != len(pp):
        raise ValueError("Obstacles.ped_pos and ped_vel disagree in length")
    ped_index = mrows.cached_arange(len(pp))
    grow_cov = None if obs.ped_pos_cov is None else _cov_growth(obs.ped_pos_cov)
    if grow_cov is not None and len(grow_cov) != len(pp):
        raise ValueError("Obstacles.ped_pos and ped_pos_cov disagree in length")
    # One sum tells that all are finite (a NaN or inf makes it non-finite; an overflow
    # only sends finite values through the checks).
    if len(pp) and not math.isfinite(float(pp.sum()) + float(pv.sum())):
        if not np.isfinite(pp).all():  # a NaN detection is no detection (its index is kept)
            seen = np.isfinite(pp).all(axis=1)
            ped_index = ped_index[seen]
            pp, pv = pp[seen], pv[seen]
            grow_cov = None if grow_cov is None else grow_cov[seen]
        if not np.isfinite(pv).all():
            pv = np.nan_to_num(pv)
    n_ped, n_fix = len(pp), len(obs.fixed_pos)
    if n_fix:
        fp = np.asarray(obs.fixed_pos, float).reshape(-1, 2)
        fr = np.asarray(obs.fixed_radius, float).reshape(-1)
        fs = np.asarray(obs.fixed_sides, int).reshape(-1)
        if len(fr) != len(fp) or len(fs) != len(fp):
            raise ValueError("Obstacles fixed_* arrays disagree in length")
        if np.any(fs < 2):
            raise ValueError("obstacle polygons need at least 2 vertices")
        pos = np.vstack([pp, fp])
        vel = np.vstack([pv, np.zeros_like(fp)])
        kind = np.concatenate([np.full(n_ped, KIND_PED), np.full(n_fix, KIND_FIXED)])
        index = np.concatenate([ped_index, np.arange(n_fix)])
        radius = np.concatenate([np.full(n_ped, p.ped_radius + p.ped_margin), fr])
        if grow_cov is not None:
            radius[:n_ped] += grow_cov
        sides = np.concatenate([np.full(n_ped, p.ped_sides), fs])
    else:
        pos, vel = pp, pv
        index = ped_index
        kind, radius, sides = mrows.ped_constants(n_ped, p.ped_radius + p.ped_margin, p.ped_sides)
        if grow_cov is not None:
            radius = radius + grow_cov
    dist = np.hypot(pos[:, 0] - xi0[0], pos[:, 1] - xi0[1]) - radius
    keep = np.flatnonzero(dist <= ws.obstacle_range)
    if p.people_filter == "reach" and n_ped:
        keep = np.concatenate([_reach_filter(ws, xi0, pp, pv, keep[keep < n_ped]),
                               keep[keep >= n_ped]])
    # Walls (prepared once per wall tuple).
    src = ws._walls_src
    if src is None or len(src) != len(obs.walls) or any(
            a is not b for a, b in zip(src, obs.walls, strict=True)):
        ws._walls = cons.prepare_walls(obs.walls)
        ws._walls_src = tuple(obs.walls)
    walls = ws._walls
    assert walls is not None
    fast = p.footprint == "rectangle" and ws.compiled_rows
    # Candidates within wall_range's box from the spatial index, in index order: the
    # same choice as over all pieces.
    near = wall_index.near(walls.vertices, xi0, p.wall_range) if len(walls.vertices) else []
    if fast and len(near):
        widx = near[rk.select_walls(walls.vertices[near], xi0, float(p.wall_range),
                                    int(p.max_walls))]
    else:
        sub = cons.PreparedWalls(walls.vertices[near], walls.centre[near], walls.source[near])
        widx = np.asarray(near, np.int64)[cons.select_walls(sub, xi0, p.wall_range,
                                                            p.max_walls)]
    widx = wall_select.prefer_visible(walls.vertices, near, widx, xi0, p.wall_range,
                                      p.max_walls, fast)
    grow = False
    if len(keep) > ws.max_obstacles and ws.max_obstacles < _MAX_SLOTS:
        ws.max_obstacles = min(_MAX_SLOTS, max(2 * ws.max_obstacles, len(keep)))
        grow = True
    if len(widx) > ws.wall_slots:
        ws.wall_slots = min(p.max_walls, max(2 * ws.wall_slots, len(widx)))
        grow = True
    if grow:
        _setup(ws)
    if len(keep) > ws.max_obstacles:
        keep = np.sort(keep[np.argsort(dist[keep], kind="stable")[: ws.max_obstacles]])
    n_pt = len(keep)
    nv_pt = (int(sides[keep].max()) if n_fix else p.ped_sides) if n_pt else 2
    nv = max(nv_pt, walls.vertices.shape[1] if len(widx) else 2)
    S = ws.max_obstacles + ws.wall_slots
    # Stable slots: an obstacle keeps its slot while it stays in the QP, so the warm
    # start's multipliers stay with the obstacle they belong to.
    kind_k, index_k = kind[keep], index[keep]
    pslot = _assign_slots(ws._slot_of, list(zip(kind_k.tolist(), index_k.tolist(),
                                                strict=True)), ws.max_obstacles)
    wslot = _assign_slots(ws._wall_slot_of, [(KIND_WALL, i) for i in widx.tolist()],
                          ws.wall_slots)
    ws._slot_of, ws._wall_slot_of = pslot, wslot
    sl = np.fromiter(pslot.values(), np.int64, n_pt)  # dict order = keep order
    kp, kv = pos[keep], vel[keep]
    if n_pt:
        phi0 = cons.phi0_rule(kp, kv, xi0, p.v_still)
        offs_pt = cons.point_offsets(radius[keep], sides[keep], phi0, nv)
    else:
        offs_pt = np.zeros((0, nv, 2))
    nw = len(widx)
    if nw:
        wsl = ws.max_obstacles + np.fromiter(wslot.values(), np.int64, nw)
        wv, wc, wsrc = walls.vertices[widx], walls.centre[widx], walls.source[widx]
    else:
        wsl, wv, wc, wsrc = mrows.NO_WALLS
    shape = (S, nv, 2), (S, N + 1, 2), (S, 2)
    if fast:
        offsets, centre, velocity = np.empty(shape[0]), np.empty(shape[1]), np.empty(shape[2])
        activation, active = np.empty(S, dtype=bool), np.empty(S, dtype=bool)
        skind, sindex = np.empty(S, dtype=np.int64), np.empty(S, dtype=np.int64)
        rk.fill_slots(xi0, mrows.step_times(N, tau), sl, kp, kv, offs_pt, kind_k, index_k, wsl,
                      wv, wc, wsrc, mrows.unused_offsets(nv), offsets, centre, velocity,
                      activation, active, skind, sindex)
    else:
        offsets, centre, velocity, activation, active, skind, sindex = mrows.fill_slots_numpy(
            shape, xi0, mrows.step_times(N, tau), sl, kp, kv, offs_pt, kind_k, index_k, wsl, wv,
            wc, wsrc)
    geom = cons.SlotGeometry(centre, offsets, velocity, activation, active)
    return geom, skind, sindex


def _reach_filter(ws: ControllerWorkspace, xi0: np.ndarray, pp: np.ndarray, pv: np.ndarray,
                  cand: np.ndarray) -> np.ndarray:
    """The people among ``cand`` whose grown box can reach the chair's reachable
    footprint within the horizon, at most ``max_people`` (``mpc.reach``)."""
    p, vp = ws.params, ws.vehicle
    c0 = xi0 - p.eps * np.array([math.cos(ws.heading), math.sin(ws.heading)])
    a = vp.circumradius + p.ped_radius + p.ped_margin
    sel = mreach.select_people(pp[cand], pv[cand], c0, p.horizon * p.tau, a,
                               p.v_max + p.ped_growth, p.max_people)
    return cand[sel]


@functools.lru_cache(maxsize=8)
def _shift_index(horizon: int) -> np.ndarray:
    """Indices (N+1,) 1, 2, ..., N-1, N-1, N-1: the previous inputs shifted one step."""
    return np.minimum(np.arange(horizon + 1) + 1, horizon - 1)


def _cold_seed(ws: ControllerWorkspace, coef: np.ndarray, lo: np.ndarray, hi: np.ndarray
               ) -> np.ndarray:
    """Dual guess (m,) for a cold start (OSQP sign convention: < 0 lower, > 0 upper).

    The bounds ``e_j >= 0`` carry the multiplier ``w1 - sum_i lambda_ij ~ w1`` (seeded at
    ``w1``: OSQP would need hundreds of iterations to build it up). The acceleration
    and speed rows that a forward pass finds saturated get a unit multiplier: the
    unconstrained plan ``-P_uu^-1 q_u`` is followed step by step, each ``u(i)`` clipped
    to ``u(i-1) +- dv_max`` per axis and then scaled into the speed rows. The dual
    active-set method only needs the signs; a wrong guess is dropped in its phase 0.
    """
    st, p = ws.struct, ws.params
    lay = st.layout
    N, K = lay.horizon, lay.n_speed
    y = np.zeros(lay.m)
    y[lay.r_slack + lay.slots + 2:] = -st.q[lay.i_e:]
    want = -(st.P_uu_inv @ st.q[: 2 * N]).reshape(N, 2)
    prev = ws.u_last.astype(float)
    dv = p.dv_max
    for i in range(N):
        du = want[i] - prev
        ui = prev + np.clip(du, -dv, dv)
        for a in range(2):
            if du[a] > dv:
                y[lay.r_acc + 4 * i + 2 * a] = 1.0
            elif du[a] < -dv:
                y[lay.r_acc + 4 * i + 2 * a + 1] = -1.0
        val = coef[i] @ ui
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.min(np.concatenate([
                np.where(val > hi[i], hi[i] / val, 1.0), np.where(val < lo[i], lo[i] / val, 1.0)]))
        if scale < 1.0:
            k = int(np.argmax(np.maximum(val - hi[i], lo[i] - val)))
            y[lay.r_speed + i * K + k] = 1.0 if val[k] > hi[i, k] else -1.0
            ui = ui * max(scale, 0.0)
        prev = ui
    return y


def _density_speed(ws: ControllerWorkspace, pose: np.ndarray, obs: Obstacles) -> float:
    """P's speed limit [m/s] for the local density (``mpc.density_speed``): ``v_max``
    less ``density_speed`` per person beyond the first within ``density_radius`` of C,
    at least ``density_v_min``."""
    p = ws.params
    if p.density_speed <= 0.0 or p.density_radius <= 0.0:
        return p.v_max
    pp = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    if len(pp) < 2:
        return p.v_max
    d = np.hypot(pp[:, 0] - pose[0], pp[:, 1] - pose[1])
    n = int(np.count_nonzero(d <= p.density_radius))
    if n < 2:
        return p.v_max
    return max(min(p.v_max, p.density_v_min), p.v_max - p.density_speed * (n - 1))


def _capped_speed_rows(ws: ControllerWorkspace, u_sh: np.ndarray, terminal: bool,
                       heading: float, v_cap: float) -> tuple:
    """The speed rows with P's limit lowered to ``v_cap`` [m/s], ramped down from the last
    command's speed by ``dv_max`` a step (the acceleration rows keep them feasible)."""
    p = ws.params
    coef, lo, hi = cons.speed_rows(p, u_sh, terminal, heading, ws.u_last)
    n = int(p.speed_polygon_sides)
    kk = n // 2 if n % 2 == 0 else n
    now = float(np.hypot(*ws.u_last))
    vlim = np.minimum(p.v_max, np.maximum(v_cap, now - p.dv_max * np.arange(1, p.horizon + 1)))
    bound = vlim[:, None] * math.cos(math.pi / n)
    hi, lo = hi.copy(), lo.copy()
    hi[:, :kk] = np.minimum(hi[:, :kk], bound)
    if n % 2 == 0:
        lo[:, :kk] = np.maximum(lo[:, :kk], -bound)
    return coef, lo, hi


def _solve_qp(ws: ControllerWorkspace, speed: tuple | None,
              warm: tuple[np.ndarray, np.ndarray] | None = None) -> QpResult:
    """Update, warm start (``warm`` (x, y) of the last step if given, else the previous
    solution, shifted; or the cold seed from the speed rows ``speed``) and solve the QP
    as it stands in ``ws.struct``; never raises."""
    st, qp = ws.struct, ws.qp
    try:
        qp.update(q=st.q, l=st.l, u=st.u, Ax=st.a_data())
        if warm is not None and len(warm[0]) == st.layout.n and len(warm[1]) == st.layout.m:
            qp.warm_start(warm[0][ws._shift_x], warm[1][ws._shift_y])
        elif ws.x_prev is not None and ws.y_prev is not None:
            qp.warm_start(ws.x_prev[ws._shift_x], ws.y_prev[ws._shift_y])
        else:
            qp.warm_start(np.zeros(st.layout.n), _cold_seed(ws, *speed))
        return qp.solve()
    except Exception:  # noqa: BLE001 - whatever the backend says, the loop must go on
        lay = st.layout
        return QpResult(np.full(lay.n, np.nan), np.full(lay.m, np.nan), "error", 0, 0.0)


def _score(ws: ControllerWorkspace, res: QpResult, q_true: np.ndarray, xi0: np.ndarray,
           centres: np.ndarray) -> tuple[float, bool]:
    """A candidate's score (the QP cost with the true reference plus the personal-space
    cost, ``mpc.passing``) and whether it is feasible (usable, no exact-penalty slack)."""
    if not res.usable:
        return math.inf, False
    p, lay, st = ws.params, ws.struct.layout, ws.struct
    x = res.x
    N, S = lay.horizon, lay.slots
    u = x[: 2 * N]
    sp, sa, e = x[lay.i_spos:lay.i_spos + S], x[lay.i_sacc:lay.i_sacc + 2], x[lay.i_e:]
    cost = (0.5 * u @ st.P_uu @ u + q_true[: 2 * N] @ u + p.s_p * sp @ sp + p.s_a * sa @ sa
            + q_true[lay.i_e:] @ e + e @ e)
    pred = np.empty((N + 1, 2))
    rk.positions(np.ascontiguousarray(u.reshape(N, 2)), xi0, p.tau, pred)
    cost += p.proxemic_weight * mpass.proxemic_cost(
        pred, centres, p.ped_radius + ws.vehicle.width / 2.0)
    return float(cost), bool(e.max(initial=0.0) <= _L1_TOL)


def _decide_passing(ws: ControllerWorkspace, speed: tuple | None,
                    walls: tuple[np.ndarray, ...], geom: cons.SlotGeometry,
                    skind: np.ndarray, sindex: np.ndarray,
                    robot: np.ndarray, rvel: np.ndarray, xi0: np.ndarray,
                    theta0: float, u_sh: np.ndarray, hp_h: np.ndarray, hp_l: np.ndarray
                    ) -> QpResult | None:
    """Passing-side candidates (``mpc.passing``): solve one QP per side combination of the
    threats plus *wait* and return the chosen one's result (its rows stay in the QP and
    in ``hp_h``, ``hp_l``); None without a threat (the controller's rows stand)."""
    p, vp, st = ws.params, ws.vehicle, ws.struct
    N, tau = p.horizon, p.tau
    ped = np.flatnonzero(geom.active & (skind == KIND_PED))
    state = ws.passing
    present = set(sindex[ped].tolist())
    for k in [k for k in state.side if k not in present]:
        del state.side[k]
        state.since.pop(k, None)
    state.frame = {k: e for k, e in state.frame.items() if k in present}
    top = ped[mpass.threats(geom.centre[ped], p.ped_radius + p.ped_margin, robot,
                            vp.width / 2.0, p.passing_range, p.passing_people)]
    segs = _wall_segments(ws, walls)
    if len(top) and len(segs):
        near = geometry.distance_point_segment(xi0[None], segs[:, 0], segs[:, 1])
        segs = segs[near <= p.wall_range]
    frames, sides_ok = {}, {}
    for s in top.tolist():
        frames[s] = mpass.smooth_frame(state, int(sindex[s]), mpass.relative_frame(
            geom.centre[s], geom.velocity[s], rvel, xi0))
        sides_ok[s] = mpass.open_sides(
            geom.centre[s], frames[s], segs, p.ped_radius + vp.width + 0.1,
            vp.width / 2.0 + p.wall_margin, state.side.get(int(sindex[s])))
    top = np.array([s for s in top.tolist() if sides_ok[s]], dtype=int)
    if not len(top):
        state.waiting = False
        return None
    theta = fp.predicted_headings(theta0, u_sh, p.eps, tau, vp.w_max)
    lo, hi = fp.heading_intervals(theta, vp.w_max * tau)
    reach = mrows.escape(N + 1, tau, p.a_max)
    growth = p.ped_growth * mrows.step_times(N, tau)
    soft_gap = p.personal_gap if p.soft_position else 0.0
    clearance = p.ped_radius + p.ped_margin + vp.width / 2.0
    corners = ws.rows_cache.corners if p.footprint == "rectangle" else np.zeros((1, 2))  # point: P
    ids = tuple(int(sindex[s]) for s in top)
    warm_prev, warm_now = state.warm, {}
    rows: dict = {}

    def rows_of(combo: tuple[int, ...]) -> list:
        """The side rows of ``combo``, linearised about that candidate's own previous
        solution (shifted, re-anchored; the controller's prediction if it has none)."""
        if combo in rows:
            return rows[combo]
        warm = warm_prev.get((ids, combo))
        g, glo, ghi = robot, lo, hi
        if warm is not None and len(warm[0]) == st.layout.n:
            u_c = warm[0][: 2 * N].reshape(N, 2)[_shift_index(N)[:N]]
            g = np.empty((N + 1, 2))
            g[0] = xi0
            g[1:] = xi0 + tau * np.cumsum(u_c, axis=0)
            glo, ghi = fp.heading_intervals(
                fp.predicted_headings(theta0, u_c, p.eps, tau, vp.w_max), vp.w_max * tau)
        out = []
        for s, side in zip(top.tolist(), combo, strict=True):
            h, lim = mpass.side_rows(geom.centre[s], geom.offsets[s], g, frames[s], side,
                                     clearance)
            # A standing person's position is certain and they are often where someone
            # must pass close (a goal beside them): no growth, the smaller gap.
            walking = math.hypot(*geom.velocity[s]) >= mpass.WALKING_MPS
            out.append((h, *mpass.hard_moves(
                h, lim, xi0, glo, ghi, corners, reach, growth if walking else 0.0 * growth,
                soft_gap if walking else min(soft_gap, mpass.STANDING_GAP_M))))
        rows[combo] = out
        return out

    committed = tuple(state.side.get(int(sindex[s])) or
                      mpass.natural_side(geom.centre[s], robot, frames[s]) for s in top)
    committed = tuple(c if c in sides_ok[s] else sides_ok[s][0]
                      for s, c in zip(top.tolist(), committed, strict=True))
    combos = [c for c in mpass.combinations(len(top))
              if all(x in sides_ok[s] for s, x in zip(top.tolist(), c, strict=True))]
    q_true = st.q.copy()
    centres = geom.centre[ped]
    results, scores, feas = [], [], []

    own = {s: ((st.values[s * N * (N + 1):(s + 1) * N * (N + 1)].copy(),
                st.values[st.o_spos + s * N:st.o_spos + (s + 1) * N].copy(),
                st.values[st.o_e + s * N:st.o_e + (s + 1) * N].copy()),
               st.u[s * N:(s + 1) * N].copy()) for s in top.tolist()}

    def apply(combo: tuple[int, ...] | None) -> None:
        if combo is None:  # the controller's own rows
            for s, (vals, ub) in own.items():
                st.values[s * N * (N + 1):(s + 1) * N * (N + 1)] = vals[0]
                st.values[st.o_spos + s * N:st.o_spos + (s + 1) * N] = vals[1]
                st.values[st.o_e + s * N:st.o_e + (s + 1) * N] = vals[2]
                st.u[s * N:(s + 1) * N] = ub
            return
        for s, (h, lim, soft) in zip(top.tolist(), rows_of(combo), strict=True):
            mpass.write_slot_rows(st.values, st.u, st.o_spos, st.o_e, s, N, tau, xi0,
                                  h[1:], lim[1:], soft)

    ci = combos.index(committed)
    alts = [i for i in range(len(combos)) if i != ci]
    order = [ci] + alts[ws.steps % len(alts):][:1] if alts else [ci]
    cands: list[tuple[int, ...]] = []

    def solve(combo: tuple[int, ...], stop: bool = False) -> bool:
        """Solve ``combo`` (``stop``: P's reference at P), keep its result; feasible?"""
        apply(combo)
        key = (ids, combo)
        if stop:
            st.set_cost(xi0, xi0)
        r = _solve_qp(ws, speed, None if stop else warm_prev.get(key))
        st.q[:] = q_true
        sc, ok = _score(ws, r, q_true, xi0, centres)
        results.append(r)
        scores.append(sc)
        feas.append(ok)
        cands.append(combo)
        if r.usable and not stop:
            warm_now[key] = (r.x, r.y)
        return ok

    # The committed sides and one alternative per step (round robin: with K people each
    # alternative is visited every 2^K - 1 steps).
    for i in order:
        solve(combos[i])
    pick = mpass.choose(scores, feas, 0, p.passing_hysteresis, p.passing_hysteresis_abs)
    n_side = len(cands)
    if not feas[pick]:
        # No side is feasible: the controller's own rows (one face per step from the
        # previous plan), then wait (the committed sides, P's reference at P: brake and
        # let them pass); the least violating candidate when all fail.
        apply(None)
        r = _solve_qp(ws, speed)
        sc, ok = _score(ws, r, q_true, xi0, centres)
        results.append(r)
        scores.append(sc)
        feas.append(ok)
        cands.append(None)
        if ok:
            pick = n_side
        else:
            ok = solve(committed, stop=True)
            pick = n_side + 1 if ok else int(np.argmin(scores))
    for key, val in warm_prev.items():
        if key[0] == ids and key not in warm_now:
            warm_now[key] = val  # not solved this step: keep its last warm start
    state.warm = warm_now
    chosen = cands[pick]
    apply(chosen)
    if chosen is None:  # the controller's own rows: the sides stay as committed
        chosen = committed
    else:
        for s, side, (h, lim, _) in zip(top.tolist(), chosen, rows_of(chosen), strict=True):
            key = int(sindex[s])
            if state.side.get(key) != side:
                state.since[key] = ws.steps
            state.side[key] = side
            hp_h[s], hp_l[s] = h, lim
    state.waiting = pick == n_side + 1
    ws.decision = mpass.Decision(ids, tuple(chosen), state.waiting, tuple(scores), len(cands))
    return results[pick]


def _evade(ws: ControllerWorkspace, pose: np.ndarray, obs: Obstacles, u_plan: np.ndarray,
           ref: np.ndarray) -> np.ndarray:
    """P's inputs (N, 2) to execute when the QP kept nothing clear (``mpc.evade``)."""
    state = ws.passing
    ev = mevade.evade(ws.params, ws.vehicle, pose, ws.u_last, u_plan,
                      ref if ref.ndim == 1 else ref[-1], obs.ped_pos, obs.ped_vel,
                      _wall_segments(ws, obs.walls), state.evade_hold)
    state.evade = ev
    state.evade_hold = ev.choice if ev.choice > 0 else None
    return ev.u


def _wall_segments(ws: ControllerWorkspace, walls: tuple[np.ndarray, ...]) -> np.ndarray:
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


def _turn_is_free(ws: ControllerWorkspace, pose: np.ndarray, w: float, obs: Obstacles) -> bool:
    """Whether turning on the spot at ``w`` [rad/s] for one step keeps the footprint at
    least ``turn_clearance`` [m] from walls and pedestrians' body discs (headings
    sampled every <= 0.05 rad over the step). A pose that is already closer is not
    blocked by an obstacle the turn moves away from (clearance not decreasing)."""
    vp, clr = ws.vehicle, ws.params.turn_clearance
    dth = w * ws.params.tau
    n = max(1, int(math.ceil(abs(dth) / 0.05)))
    segs = _wall_segments(ws, obs.walls)
    peds = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    peds = peds[np.isfinite(peds).all(axis=1)]
    if len(peds):
        peds = peds[np.hypot(*(peds - pose[:2]).T) <= vp.circumradius + BODY_RADIUS_M + 1.0]
    if len(segs):
        near = np.minimum(
            np.hypot(*(segs[:, 0] - pose[:2]).T), np.hypot(*(segs[:, 1] - pose[:2]).T))
        mid = geometry.distance_point_segment(pose[None, :2], segs[:, 0], segs[:, 1])
        segs = segs[np.minimum(near, mid) <= vp.circumradius + 1.0]
    if not len(segs) and not len(peds):
        return True

    def clearance(q: np.ndarray) -> float:
        c = collision.wall_clearance(q, vp, segs) if len(segs) else math.inf
        if len(peds):
            c = min(c, float(collision.disc_clearance(q, vp, peds, BODY_RADIUS_M).min()))
        return c

    now = clearance(pose)
    for k in range(1, n + 1):
        c = clearance(np.array([pose[0], pose[1], pose[2] + dth * k / n]))
        if c < clr and c < now - 1e-9:
            return False
    return True


def _idle_output(ws: ControllerWorkspace, pose: np.ndarray, w: float, status: int,
                 t0: float, done: bool) -> ControlOutput:
    p = ws.params
    u = fl_matrix(float(pose[2]), p.eps) @ np.array([0.0, w])
    ws.u_last = u
    ws.u_prev = np.zeros((p.horizon, 2))
    xi0 = point_p(pose, p.eps)
    pred = np.repeat(xi0[None, :], p.horizon + 1, axis=0)
    return ControlOutput(0.0, w, u, pred, status, (time.perf_counter() - t0) * 1e3,
                         ws.waypoint_index, done)


def controller_step(ws: ControllerWorkspace, pose: np.ndarray, speed: float,
                    obstacles: Obstacles) -> ControlOutput:
    """One MPC step at ``pose`` (3,) (x, y [m] of C, theta [rad]); ``speed`` [m/s] is
    informational (the acceleration rows use the last applied command)."""
    t0 = time.perf_counter()
    p = ws.params
    N, tau = p.horizon, p.tau
    pose = np.asarray(pose, dtype=float)
    ws.steps += 1
    wp = ws.waypoints
    last = len(wp) - 1
    if ws.phase == posectl.PHASE_MPC:
        if ws.traj is not None:  # waypoints the plan's progress has passed
            ws.waypoint_index = max(ws.waypoint_index, min(
                int(np.searchsorted(ws.wp_times, ws.progress, side="right")), last))
        ws.waypoint_index, reached = posectl.advance(
            wp, ws.waypoint_index, pose[:2], float(np.hypot(*ws.u_last)), p.switch_radius,
            p.goal_tolerance, p.dv_max)
        if reached:
            ws.phase = (posectl.PHASE_DONE if math.isnan(wp[last, 2])
                        else posectl.PHASE_TURNING)
    if ws.phase == posectl.PHASE_TURNING:
        err = float(np.abs(np.angle(np.exp(1j * (wp[last, 2] - pose[2])))))
        if err <= p.heading_tolerance:
            ws.phase = posectl.PHASE_DONE
        else:
            w = posectl.heading_rate(wp[last, 2], pose[2], p.k_theta, ws.vehicle.w_max)
            if not _turn_is_free(ws, pose, w, obstacles):
                w = 0.0  # the swept footprint would touch something: wait
            return _idle_output(ws, pose, w, STATUS_TURNING, t0, False)
    if ws.phase == posectl.PHASE_DONE:
        return _idle_output(ws, pose, 0.0, STATUS_DONE, t0, True)

    idx = ws.waypoint_index
    xi0 = point_p(pose, p.eps)
    ws.heading = float(pose[2])
    ref, u_ref = _reference(ws, pose, xi0, idx)
    terminal = idx == last
    # Robot prediction from the previous solution, shifted and re-anchored.
    fast = p.footprint == "rectangle" and ws.compiled_rows
    robot = np.empty((N + 1, 2))
    if fast:
        rvel, u_sh = np.empty((N + 1, 2)), np.empty((N, 2))
        rk.robot_prediction(ws.u_prev, xi0, tau, robot, rvel, u_sh)
    else:
        shift = _shift_index(N)
        u_sh = ws.u_prev[shift[:N]]  # u_prev(1..N-1), u_prev(N-1)
        robot[0] = xi0
        np.cumsum(u_sh, axis=0, out=robot[1:])
        robot[1:] *= tau
        robot[1:] += xi0
        rvel = ws.u_prev[shift]  # velocity at steps 0..N
    geom, skind, sindex = _slots(ws, xi0, obstacles)
    st = ws.struct
    S = st.layout.slots
    act, rows, row_slot, row_step, row_cell = mrows.active_rows(ws, geom.active)
    if fast:
        hp_h, hp_l, hp_inside, n_inside = mrows.compiled_rows(
            ws, geom, skind, robot, rvel, xi0, float(pose[2]), u_sh, st.values, st.u)
        inside_now = n_inside > 0
    else:
        hp = mrows.numpy_rows(ws, geom, skind, robot, rvel, xi0, float(pose[2]), u_sh, act)
        hp_h, hp_l = hp.h, hp.l
        inside_now = bool((hp.inside[:, 0] & geom.active).any())
    speed = None  # (coef, lo, hi) when built in this step
    v_cap = _density_speed(ws, pose, obstacles)
    if v_cap < p.v_max and p.speed_mode == "polygon":
        speed = _capped_speed_rows(ws, u_sh, terminal, float(pose[2]), v_cap)
        st.set_speed_rows(*speed)
        ws._speed_key = None  # rebuilt once the cap is lifted
    elif p.speed_mode == "polygon":
        # The polygon rows depend on the terminal flag only, the reverse row on the
        # heading and the last command.
        key = (terminal,)
        if ws._speed_key != key:
            speed = cons.speed_rows(p, u_sh, terminal, float(pose[2]), ws.u_last)
            st.set_speed_rows(*speed)
            ws._speed_key = key
        elif math.isfinite(p.reverse_speed):
            st.set_reverse_row(*cons.reverse_row(p, float(pose[2]), ws.u_last))
    else:
        speed = cons.speed_rows(p, u_sh, terminal, float(pose[2]), ws.u_last)
        st.set_speed_rows(*speed)
    st.set_last_command(ws.u_last)
    st.set_cost(xi0, ref, u_ref)
    if speed is None and (ws.x_prev is None or ws.y_prev is None):
        speed = cons.speed_rows(p, u_sh, terminal, float(pose[2]), ws.u_last)
    ws.decision = None
    res: QpResult | None = None
    if p.passing_people > 0:
        res = _decide_passing(ws, speed, obstacles.walls, geom, skind, sindex, robot, rvel, xi0,
                              float(pose[2]), u_sh, hp_h, hp_l)
    if res is None:
        res = _solve_qp(ws, speed)
    if res.usable:
        x = res.x
        U = x[: 2 * N].reshape(N, 2)
        lay = st.layout
        s_pos, s_acc, l1 = np.empty(S), np.empty(2), np.empty(S)
        l1_max, sp_max, sa_max = rk.solution_parts(x, geom.active, lay.i_spos, lay.i_sacc,
                                                   lay.i_e, s_pos, s_acc, l1)
        ws.x_prev, ws.y_prev = x, res.y
        if inside_now or l1_max > _L1_TOL:
            status = STATUS_VIOLATION
            ws.violation_steps += 1
        elif sp_max > _SLACK_TOL or sa_max > _SLACK_TOL:
            status = STATUS_SLACK
            ws.slack_steps += 1
        else:
            status = STATUS_OK
    else:
        U = _brake(ws.u_last, p.dv_max, N)
        s_pos, s_acc, l1 = np.zeros(S), np.zeros(2), np.zeros(S)
        # A capped solve still made progress (e.g. the active set built so far): keep
        # it as the next warm start; a broken one (NaN) restarts cold.
        good = bool(np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.y)))
        ws.x_prev, ws.y_prev = (res.x, res.y) if good else (None, None)
        status = STATUS_FAILED
        ws.failed_steps += 1
    if p.evade == "always" or (p.evade == "violation"
                               and status in (STATUS_VIOLATION, STATUS_FAILED)):
        U = _evade(ws, pose, obstacles, U, ref)
    else:
        ws.passing.evade = ws.passing.evade_hold = None
    if p.guard_decel > 0.0 and status != STATUS_FAILED:
        stop = mevade.guard(p, ws.vehicle, pose, ws.u_last, U, obstacles.ped_pos,
                            obstacles.ped_vel)
        U = U if stop is None else stop
    u0 = U[0].copy()
    vw = command_from_u(u0, float(pose[2]), p.eps, tau, ws.vehicle.w_max, ws.midpoint)
    ws.u_prev = U
    ws.u_last = u0
    pred = np.empty((N + 1, 2))
    rk.positions(np.ascontiguousarray(U), xi0, tau, pred)
    hh = hp_h.reshape(-1, 2)[row_cell]  # hp_h[:, 1:] and hp_l[:, 1:] of the active rows
    ll = hp_l.reshape(-1)[row_cell]
    return ControlOutput(
        float(vw[0]), float(vw[1]), u0, pred, status, (time.perf_counter() - t0) * 1e3,
        idx, False, res.solve_ms, res.iters, res.status, ref, hh, ll, row_slot.copy(),
        row_step.copy(), skind, sindex, s_pos, s_acc, l1, inside_now)
