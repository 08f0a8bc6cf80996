"""Space-time guide over the people's predicted motion (issue 15, beyond the thesis).

After T-MPC (de Groot et al., IEEE T-RO 2024): a guidance trajectory of a homotopy
class seeds the local MPC. While the previous plan is threatened (:func:`threatened`)
and ``HOLD_STEPS`` after, a search over the horizon (``mpc.guide_kernel``: the oracle's
A* over constant-velocity futures with bodies growing by ``guide_growth``, the chair's
own limits and footprint) finds the cheapest clear motion to the goal (time, personal
space ``guide_gap``, leaving the previous guide). A guide clear over the horizon is P's
reference (positions and velocity feed-forward) and fixes the passing side of each
person it passes (:func:`side`, ``mpc.decide``); the previous one is kept while it
stays clear, for up to ``REPLAN_STEPS``. Without a way through the controller's own
candidates, wait and evasion act. ``guide: off`` is the thesis. Rules:
``docs/internals.md`` (Space-time guide).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from hawheel_core.mpc import evade as mevade
from hawheel_core.mpc import guide_kernel as gk
from hawheel_core.mpc import passing as mpass
from hawheel_core.mpc import reach as mreach
from hawheel_core.mpc import workspace as mws
from hawheel_core.oracle import kernel as okernel
from hawheel_core.oracle.kernel import commands
from hawheel_core.oracle.receding import cv_bodies
from hawheel_core.oracle.search import CONSERVATIVE, chair_tuple, lattice_tuple
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams

#: Pruning cell [m] and heading bins of the search.
CELL_M = 0.25
N_THETA = 12
#: Turn rates evenly over [-w_max, w_max] and the largest index change per step (P's
#: velocity then turns by at most eps w_max / 4 per step, near the QP's dv_max).
N_OMEGA = 9
MAX_DW = 1
#: Contact instants per step.
CHECK = 2
#: Weighted A* (a solution within this factor of the cheapest, found sooner).
H_WEIGHT = 2.5
#: Personal-space cost weight [1/m^2 per s].
GAP_WEIGHT = 10.0
#: Hysteresis: cost per second [-] off the previous guide by more than ``HOLD_RADIUS_M``.
HOLD_WEIGHT = 1.0
HOLD_RADIUS_M = 0.3
#: 1: the guide is P's reference (and gives the passing sides); 0: it gives the sides only.
REFERENCE = 1
#: 1: only a guide clear over the whole horizon is P's reference (it gives the sides
#: either way).
REACHED_ONLY = 1
#: The threat test's share of ``guide_growth`` and of ``guide_gap``.
THREAT_GROWTH = 1.0
THREAT_GAP = 1.0
#: The previous guide, shifted one step, is kept while it stays clear, for at most this
#: many steps before a new search [-] (its homotopy holds; the search runs less often).
REPLAN_STEPS = 5
#: Lateral offset [m] at the closest approach beyond which the guide passes on a side.
SIDE_M = 0.05
#: Steps the guide stays on after the previous plan was last threatened.
HOLD_STEPS = 10
#: Footprint growth [m] against walls in the search.
WALL_MARGIN_M = 0.05
#: ``guide: search``: weight of the oracle kernel's heuristic (weighted A*).
SEARCH_H_WEIGHT = 1.5


@dataclass(frozen=True)
class Guide:
    """One step's guide."""

    poses: np.ndarray
    """C's poses (n + 1, 3) [m, m, rad] along the guide (n <= N steps)."""
    p_ref: np.ndarray
    """P's reference (N + 1, 2) [m] (after the guide's end: its last point)."""
    u_ref: np.ndarray
    """P's velocity feed-forward (N, 2) [m/s]."""
    reached: bool
    """The guide is clear over the whole horizon (or reaches the goal)."""
    nodes: int
    """Search states made (0: the previous guide, shifted, still clear)."""
    cmd: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """Its commands (n, 2): v [m/s], w [rad/s] per step."""
    age: int = 0
    """Steps since its search (``REPLAN_STEPS``)."""
    reference: bool = True
    """A guide given from outside (``PassingState.external``) is P's reference (False:
    it fixes the passing sides only)."""
    blend: float = 1.0
    """With :attr:`reference`, P's reference is this share [0, 1] of the guide's and the
    rest the controller's own (``oracle.guided``'s fade)."""


@functools.lru_cache(maxsize=8)
def lattice(p: MpcParams, vp: VehicleParams) -> tuple[gk.Chair, gk.Lattice]:
    """The search's per-controller named tuples for the MPC's limits."""
    reach = math.hypot(vp.length / 2 + abs(vp.footprint_offset), vp.width / 2)
    chair = gk.Chair(vp.length / 2, vp.width / 2, vp.footprint_offset, reach, p.eps, p.tau,
                     CHECK, WALL_MARGIN_M)
    dv = p.a_max * p.tau
    vp_max = p.v_max * math.cos(math.pi / p.speed_polygon_sides)
    v_hi = int(math.floor(vp_max / dv + 1e-9))
    v_lo = -int(math.floor(min(p.reverse_speed, vp_max) / dv + 1e-9))
    lat = gk.Lattice(dv, v_lo, v_hi, np.linspace(-vp.w_max, vp.w_max, N_OMEGA), MAX_DW,
                     vp_max, v_hi * dv, p.a_max, CELL_M, N_THETA, p.horizon,
                     int(p.guide_nodes), H_WEIGHT, p.guide_gap, GAP_WEIGHT, HOLD_WEIGHT,
                     HOLD_RADIUS_M)
    return chair, lat


def crowd(p: MpcParams, vp: VehicleParams, pose: np.ndarray, ped_pos: np.ndarray,
          ped_vel: np.ndarray, segs: np.ndarray, goal: np.ndarray, goal_r: float,
          prev: Guide | None) -> gk.Crowd:
    """The per-step named tuple: the people who can reach the chair within the horizon
    (``mpc.reach``), wall edges ``segs`` (S, 2, 2) within reach, the goal, the previous
    guide's positions one step on."""
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    ok = np.isfinite(pp).all(axis=1) & np.isfinite(pv).all(axis=1)
    pp, pv = pp[ok], pv[ok]
    T = p.horizon * p.tau
    rad = BODY_RADIUS_M + p.guide_margin
    if len(pp):
        t = mreach.reach_times(pp, pv, np.asarray(pose[:2], float), T,
                               vp.circumradius + rad, p.v_max + p.guide_growth)
        keep = np.isfinite(t) & (t <= T)
        pp, pv = pp[keep], pv[keep]
    segs = np.asarray(segs, float).reshape(-1, 2, 2)
    if len(segs):
        a, b = segs[:, 0], segs[:, 1]
        ab = b - a
        tt = np.clip(np.einsum("ij,ij->i", pose[None, :2] - a, ab)
                     / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
        d = np.hypot(*(a + tt[:, None] * ab - pose[None, :2]).T)
        segs = segs[d <= vp.circumradius + p.v_max * T + WALL_MARGIN_M]
    xy = np.ascontiguousarray(segs.reshape(-1, 2))
    ptr = np.arange(0, 2 * len(segs) + 1, 2, dtype=np.int64)
    hold = np.full((p.horizon + 1, 2), np.nan)
    if prev is not None:
        c = prev.poses[1:, :2]
        hold[:len(c)] = c
    return gk.Crowd(np.ascontiguousarray(pp), np.ascontiguousarray(pv), rad,
                    float(p.guide_growth), xy, ptr,
                    np.array([goal[0], goal[1], goal_r], float), hold)


def run_search(x0: float, y0: float, th0: float, i0: int, j0: int, chair: gk.Chair,
               lat: gk.Lattice, cr: gk.Crowd, python: bool = False) -> tuple:
    """``guide_kernel.search``; ``python``: its pure-Python reference (every helper's
    ``py_func``)."""
    if not python:
        return gk.search(x0, y0, th0, i0, j0, chair, lat, cr)
    saved = {name: getattr(gk, name) for name in gk.KERNELS}
    try:
        for name, fn in saved.items():
            setattr(gk, name, fn.py_func)
        return gk.search.py_func(x0, y0, th0, i0, j0, chair, lat, cr)
    finally:
        for name, fn in saved.items():
            setattr(gk, name, fn)


def start_indices(pose: np.ndarray, u_last: np.ndarray, eps: float, lat: gk.Lattice
                  ) -> tuple[int, int]:
    """The lattice's speed and turn-rate indices nearest to the last command (P's
    velocity ``u_last`` (2,) at heading ``pose[2]``)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    v = c * u_last[0] + s * u_last[1]
    w = (-s * u_last[0] + c * u_last[1]) / eps
    i0 = int(min(max(round(v / lat.dv), lat.v_lo), lat.v_hi))
    j0 = int(np.argmin(np.abs(lat.omegas - w)))
    return i0, j0


def plan(p: MpcParams, vp: VehicleParams, pose: np.ndarray, u_last: np.ndarray,
         ped_pos: np.ndarray, ped_vel: np.ndarray, segs: np.ndarray, goal: np.ndarray,
         goal_r: float, prev: Guide | None, tables: tuple[gk.Chair, gk.Lattice] | None = None,
         python: bool = False) -> Guide | None:
    """The guide from ``pose`` (3,) with P's last velocity ``u_last`` (2,) [m/s] (module
    docstring); None when nobody can reach the chair within the horizon."""
    chair, lat = tables or lattice(p, vp)
    cr = crowd(p, vp, pose, ped_pos, ped_vel, segs, goal, goal_r, prev)
    if not len(cr.pos):
        return None
    if prev is not None and prev.reached and prev.age + 1 < REPLAN_STEPS \
            and len(prev.cmd) == p.horizon:
        cmd = np.vstack([prev.cmd[1:], prev.cmd[-1:]])
        if gk.straight_clear(float(pose[0]), float(pose[1]), float(pose[2]),
                             np.ascontiguousarray(cmd[:, 0]), np.ascontiguousarray(cmd[:, 1]),
                             chair, cr) >= 0.0:
            return _guide(p, pose, cmd, chair, True, 0, prev.age + 1)
    if p.guide == "search":
        cmd, found, n = oracle_search(p, vp, pose, u_last, cr)
        return _guide(p, pose, cmd, chair, found, n, 0)
    i0, j0 = start_indices(pose, u_last, p.eps, lat)
    out, node, n, parent, vidx, widx, depth, _ = run_search(
        float(pose[0]), float(pose[1]), float(pose[2]), i0, j0, chair, lat, cr, python)
    cmd = commands(node, parent, vidx, widx, lat.dv, lat.omegas)
    return _guide(p, pose, cmd, chair, out == gk.REACHED, int(n), 0)


@functools.lru_cache(maxsize=8)
def oracle_tables(p: MpcParams, vp: VehicleParams) -> tuple[okernel.Chair, okernel.Lattice]:
    """The oracle kernel's tuples for ``guide: search``: its lattice (``CONSERVATIVE``'s
    controls, the guide's pruning cells, ``guide_nodes`` states) over the MPC's horizon,
    ending there (``oracle.receding``), bodies growing by ``guide_growth`` beyond
    ``guide_margin``."""
    spec = replace(CONSERVATIVE, margin=p.guide_margin, max_nodes=int(p.guide_nodes),
                   h_weight=SEARCH_H_WEIGHT, check=CHECK, cell=CELL_M, n_theta=N_THETA)
    chair = chair_tuple(vp, p, 1, spec, np.zeros(2), p.switch_radius, p.guide_growth)
    return chair, lattice_tuple(p, vp, spec, p.horizon, horizon_goal=True)


def oracle_search(p: MpcParams, vp: VehicleParams, pose: np.ndarray, u_last: np.ndarray,
                  cr: gk.Crowd) -> tuple[np.ndarray, bool, int]:
    """``guide: search``: the oracle's A* over the crowd's constant-velocity future to the
    horizon (time there plus time to the goal); (commands (n, 2), clear over the
    horizon, states made)."""
    chair, lat = oracle_tables(p, vp)
    chair = chair._replace(goal_x=float(cr.goal[0]), goal_y=float(cr.goal[1]))
    bodies = cv_bodies(cr.pos, cr.vel, cr.wall_xy, cr.wall_ptr, p.horizon, p.tau)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    v = c * u_last[0] + s * u_last[1]
    i0 = int(min(max(round(v / lat.dv), lat.v_lo), lat.v_hi))
    out, node, n, _, parent, vidx, widx = okernel.astar(
        float(pose[0]), float(pose[1]), float(pose[2]), i0, bodies, chair, lat)
    return (commands(node, parent, vidx, widx, lat.dv, lat.omegas), out == okernel.FOUND,
            int(n))


def _guide(p: MpcParams, pose: np.ndarray, cmd: np.ndarray, chair: gk.Chair, reached: bool,
           nodes: int, age: int, reference: bool = True) -> Guide:
    """The guide of commands ``cmd`` (n, 2) from ``pose``: poses, P's reference over the
    horizon (held at the end) and its velocity (``reference``: :attr:`Guide.reference`)."""
    poses = replay(pose, cmd, chair)
    N, eps = p.horizon, p.eps
    k = np.minimum(np.arange(N + 1), len(poses) - 1)
    q = poses[k]
    p_ref = q[:, :2] + eps * np.stack([np.cos(q[:, 2]), np.sin(q[:, 2])], axis=1)
    u_ref = np.diff(p_ref, axis=0) / p.tau
    return Guide(poses, p_ref, u_ref, bool(reached), nodes, cmd, age, reference)


def replay(pose: np.ndarray, cmd: np.ndarray, chair: gk.Chair) -> np.ndarray:
    """C's poses (n + 1, 3) under the commands ``cmd`` (n, 2) (v, w) from ``pose``, as the
    search integrates them (``chair.check`` sub-steps, heading unwrapped)."""
    x, y, th = (float(a) for a in pose[:3])
    out = [(x, y, th)]
    h = chair.tau / chair.check
    for v, w in cmd:
        for _ in range(chair.check):
            dth = w * h
            chord = v * h * (1.0 if dth == 0.0 else math.sin(dth / 2) / (dth / 2))
            x += chord * math.cos(th + dth / 2)
            y += chord * math.sin(th + dth / 2)
            th += dth
        out.append((x, y, th))
    return np.array(out)


def threatened(p: MpcParams, vp: VehicleParams, pose: np.ndarray, u_last: np.ndarray,
               u_prev: np.ndarray, ped_pos: np.ndarray, ped_vel: np.ndarray) -> bool:
    """Whether the previous plan ``u_prev`` (N, 2) [m/s] of P, shifted one step and
    rolled out as the loop moves the chair (``mpc.evade``), brings the footprint within
    ``guide_margin`` of a person's constant-velocity body within the horizon."""
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    ok = np.isfinite(pp).all(axis=1) & np.isfinite(pv).all(axis=1)
    pp, pv = pp[ok], pv[ok]
    if not len(pp):
        return False
    N = p.horizon
    u = np.asarray(u_prev, float)[np.minimum(np.arange(N) + 1, N - 1)]
    ro = mevade.rollout(np.asarray(pose, float), np.asarray(u_last, float), u[None], p, vp)
    people, _, _ = mevade.clearance(ro.pose, vp, pp, pv, p.tau, THREAT_GROWTH * p.guide_growth,
                                    np.zeros((0, 2)))
    return bool(people[0, 1:].min() < p.guide_margin + THREAT_GAP * p.guide_gap)


def steer(ws: mws.ControllerWorkspace, pose: np.ndarray, obs, ref: np.ndarray,
          u_ref: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """P's reference for this step: the guide given from outside (``ws.passing.external``,
    this step only), else the guide's (``mpc.guide: near``) while the previous plan is
    threatened (:func:`threatened`) and ``HOLD_STEPS`` after, else ``ref``, ``u_ref`` as
    they are; the guide is kept in ``ws.passing.guide``."""
    p = ws.params
    state = ws.passing
    if state.external is not None:  # given from outside (``oracle.guided``)
        g, state.guide, state.external = state.external, state.external, None
        if not g.reference:
            return ref, u_ref
        return (g.p_ref, g.u_ref) if g.blend >= 1.0 else blended(g, ref, u_ref)
    pp, pv = np.asarray(obs.ped_pos), np.asarray(obs.ped_vel)
    if p.guide == "off" or len(pp) != len(pv):  # (a mismatch is the slots' error)
        state.guide = None
        return ref, u_ref
    if threatened(p, ws.vehicle, pose, ws.u_last, ws.u_prev, pp, pv):
        state.guide_until = ws.steps + HOLD_STEPS
    if ws.steps > state.guide_until:
        state.guide = None
        return ref, u_ref
    g = plan(p, ws.vehicle, pose, ws.u_last, pp, pv, mws.wall_segments(ws, obs.walls),
             ws.waypoints[ws.waypoint_index, :2], p.switch_radius, state.guide,
             lattice(p, ws.vehicle))
    if g is None or (REACHED_ONLY and not g.reached):
        state.guide = None  # no way through: the candidates' own sides, wait, evasion
        return ref, u_ref
    state.guide = g
    if not REFERENCE:
        return ref, u_ref
    return g.p_ref, g.u_ref


def blended(g: Guide, ref: np.ndarray, u_ref: np.ndarray | None
            ) -> tuple[np.ndarray, np.ndarray]:
    """P's reference (N+1, 2) [m] and velocity (N, 2) [m/s]: ``g.blend`` of the guide's
    and the rest of the controller's own ``ref`` (a point (2,) [m] or (N+1, 2)) and
    ``u_ref`` (None: no feed-forward)."""
    a = float(g.blend)
    own = np.broadcast_to(np.asarray(ref, float), g.p_ref.shape)
    u_own = np.zeros_like(g.u_ref) if u_ref is None else np.asarray(u_ref, float)
    return a * g.p_ref + (1.0 - a) * own, a * g.u_ref + (1.0 - a) * u_own


def side(g: Guide, centre: np.ndarray, e_l: np.ndarray) -> int:
    """The side (+1 left, -1 right in the relative-motion frame ``e_l`` (2,)) on which
    the guide ``g`` passes a person predicted at ``centre`` (N+1, 2) (``mpc.passing``);
    0 when it does not pass them within the horizon (its closest approach is its end)
    or runs straight at them (no side yet)."""
    r = g.p_ref - centre
    i = int(np.argmin(np.hypot(r[:, 0], r[:, 1])))
    if i == len(r) - 1:
        return 0
    d = -e_l[1] * r[i, 0] + e_l[0] * r[i, 1]
    return mpass.LEFT if d > SIDE_M else mpass.RIGHT if d < -SIDE_M else 0
