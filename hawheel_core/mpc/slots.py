"""Which obstacles enter the QP at one step, and in which slot (thesis 4.3, 4.4).

People and fixed obstacles within ``obstacle_range`` of P (people also through the
reach filter, ``mpc.reach``), the nearest visible wall pieces (``wall_select``); the
slot capacities grow on demand (a new QP setup). An obstacle keeps its slot while it
stays in the QP (a person by their key, ``mpc.person_memory``), so the warm start's
multipliers stay with it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hawheel_core import wall_index, wall_select
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import reach as mreach
from hawheel_core.mpc import rows as mrows
from hawheel_core.mpc import rows_kernel as rk
from hawheel_core.mpc.obstacles import Obstacles, cov_growth
from hawheel_core.mpc.workspace import MAX_SLOTS, ControllerWorkspace, setup

KIND_PED, KIND_FIXED, KIND_WALL = mrows.KIND_PED, mrows.KIND_FIXED, mrows.KIND_WALL


class _Points(NamedTuple):
    """People then fixed obstacles of one step (n = people + fixed)."""

    pos: np.ndarray
    """Centres (n, 2) [m]."""
    vel: np.ndarray
    """Velocities (n, 2) [m/s] (0 for fixed obstacles)."""
    kind: np.ndarray
    """Slot kind (n,)."""
    index: np.ndarray
    """Index (n,) into the :class:`Obstacles` array of its kind."""
    radius: np.ndarray
    """Box circumradii (n,) [m]."""
    sides: np.ndarray
    """Box vertex counts (n,)."""
    n_ped: int
    n_fix: int


def assign_slots(prev: dict, keys: list, capacity: int) -> dict:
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


def _people(ws: ControllerWorkspace, obs: Obstacles
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Seen people's positions, velocities, indices and covariance growth [m]; a NaN
    detection is no detection (its index is kept), a NaN velocity is zero."""
    pp = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    pv = np.asarray(obs.ped_vel, float).reshape(-1, 2)
    if len(pv) != len(pp):
        raise ValueError("Obstacles.ped_pos and ped_vel disagree in length")
    ped_index = mrows.cached_arange(len(pp))
    grow_cov = None if obs.ped_pos_cov is None else cov_growth(obs.ped_pos_cov)
    if grow_cov is not None and len(grow_cov) != len(pp):
        raise ValueError("Obstacles.ped_pos and ped_pos_cov disagree in length")
    # One sum tells that all are finite (a NaN or inf makes it non-finite; an overflow
    # only sends finite values through the checks).
    if len(pp) and not math.isfinite(float(pp.sum()) + float(pv.sum())):
        if not np.isfinite(pp).all():
            seen = np.isfinite(pp).all(axis=1)
            ped_index = ped_index[seen]
            pp, pv = pp[seen], pv[seen]
            grow_cov = None if grow_cov is None else grow_cov[seen]
        if not np.isfinite(pv).all():
            pv = np.nan_to_num(pv)
    return pp, pv, ped_index, grow_cov


def _point_obstacles(ws: ControllerWorkspace, obs: Obstacles) -> _Points:
    """People (boxes of ``ped_radius + ped_margin``) followed by the fixed obstacles."""
    p = ws.params
    pp, pv, ped_index, grow_cov = _people(ws, obs)
    n_ped, n_fix = len(pp), len(obs.fixed_pos)
    if not n_fix:
        kind, radius, sides = mrows.ped_constants(n_ped, p.ped_radius + p.ped_margin, p.ped_sides)
        if grow_cov is not None:
            radius = radius + grow_cov
        return _Points(pp, pv, kind, ped_index, radius, sides, n_ped, 0)
    fpos = np.asarray(obs.fixed_pos, float).reshape(-1, 2)
    fr = np.asarray(obs.fixed_radius, float).reshape(-1)
    fs = np.asarray(obs.fixed_sides, int).reshape(-1)
    if len(fr) != len(fpos) or len(fs) != len(fpos):
        raise ValueError("Obstacles fixed_* arrays disagree in length")
    if np.any(fs < 2):
        raise ValueError("obstacle polygons need at least 2 vertices")
    radius = np.concatenate([np.full(n_ped, p.ped_radius + p.ped_margin), fr])
    if grow_cov is not None:
        radius[:n_ped] += grow_cov
    return _Points(np.vstack([pp, fpos]), np.vstack([pv, np.zeros_like(fpos)]),
                   np.concatenate([np.full(n_ped, KIND_PED), np.full(n_fix, KIND_FIXED)]),
                   np.concatenate([ped_index, np.arange(n_fix)]), radius,
                   np.concatenate([np.full(n_ped, p.ped_sides), fs]), n_ped, n_fix)


def _near_walls(ws: ControllerWorkspace, xi0: np.ndarray, walls_in: tuple[np.ndarray, ...],
                fast: bool) -> tuple[cons.PreparedWalls, np.ndarray]:
    """The prepared walls (once per wall tuple) and the pieces chosen for the QP:
    candidates within ``wall_range``'s box from the spatial index, in index order (the
    same choice as over all pieces), visible ones first."""
    p = ws.params
    src = ws._walls_src
    if src is None or len(src) != len(walls_in) or any(
            a is not b for a, b in zip(src, walls_in, strict=True)):
        ws._walls = cons.prepare_walls(walls_in)
        ws._walls_src = tuple(walls_in)
    walls = ws._walls
    assert walls is not None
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
    return walls, widx


def _grow_capacity(ws: ControllerWorkspace, n_points: int, n_walls: int) -> None:
    """Double a slot capacity that is too small (a new QP setup)."""
    grow = False
    if n_points > ws.max_obstacles and ws.max_obstacles < MAX_SLOTS:
        ws.max_obstacles = min(MAX_SLOTS, max(2 * ws.max_obstacles, n_points))
        grow = True
    if n_walls > ws.wall_slots:
        ws.wall_slots = min(ws.params.max_walls, max(2 * ws.wall_slots, n_walls))
        grow = True
    if grow:
        setup(ws)


def select_slots(ws: ControllerWorkspace, xi0: np.ndarray, obs: Obstacles
                 ) -> tuple[cons.SlotGeometry, np.ndarray, np.ndarray]:
    """Slot geometry and the (kind, index) of every slot."""
    p = ws.params
    pts = _point_obstacles(ws, obs)
    dist = np.hypot(pts.pos[:, 0] - xi0[0], pts.pos[:, 1] - xi0[1]) - pts.radius
    keep = np.flatnonzero(dist <= ws.obstacle_range)
    if p.people_filter == "reach" and pts.n_ped:
        keep = np.concatenate([
            reach_filter(ws, xi0, pts.pos[:pts.n_ped], pts.vel[:pts.n_ped],
                         keep[keep < pts.n_ped],
                         None if obs.ped_future is None
                         else _future_paths(obs.ped_future, pts.index[:pts.n_ped], pts.pos)),
            keep[keep >= pts.n_ped]])
    fast = p.footprint == "rectangle" and ws.compiled_rows
    walls, widx = _near_walls(ws, xi0, obs.walls, fast)
    _grow_capacity(ws, len(keep), len(widx))
    if len(keep) > ws.max_obstacles:
        keep = np.sort(keep[np.argsort(dist[keep], kind="stable")[: ws.max_obstacles]])
    # Stable slots: an obstacle keeps its slot while it stays in the QP (a person by key).
    kind_k, index_k = pts.kind[keep], pts.index[keep]
    who = index_k.copy()
    is_ped = kind_k == KIND_PED
    if is_ped.any():
        who[is_ped] = ws.person_ids[index_k[is_ped]]
    pslot = assign_slots(ws._slot_of, list(zip(kind_k.tolist(), who.tolist(), strict=True)),
                         ws.max_obstacles)
    wslot = assign_slots(ws._wall_slot_of, [(KIND_WALL, i) for i in widx.tolist()],
                         ws.wall_slots)
    ws._slot_of, ws._wall_slot_of = pslot, wslot
    geom, kind, sindex = _fill_slots(ws, xi0, pts, keep, walls, widx, pslot, wslot, fast)
    if obs.ped_future is not None:
        future_centres(geom.centre, kind, sindex, obs.ped_future)
    return geom, kind, sindex


def future_centres(centre: np.ndarray, kind: np.ndarray, sindex: np.ndarray,
                   future: np.ndarray) -> None:
    """Replace the people's constant-velocity centres in ``centre`` (S, N+1, 2) by a
    predictor's ``future`` (m, N+1, 2) (``Obstacles.ped_future``), where finite."""
    fut = np.asarray(future, float)
    if fut.ndim != 3 or fut.shape[1:] != centre.shape[1:]:
        raise ValueError(f"Obstacles.ped_future has shape {fut.shape}; expected "
                         f"(people, {centre.shape[1]}, 2)")
    for s in np.flatnonzero(kind == KIND_PED):
        f = fut[sindex[s]]
        ok = np.isfinite(f).all(axis=1)
        centre[s, ok] = f[ok]


def _fill_slots(ws: ControllerWorkspace, xi0: np.ndarray, pts: _Points, keep: np.ndarray,
                walls: cons.PreparedWalls, widx: np.ndarray, pslot: dict, wslot: dict,
                fast: bool) -> tuple[cons.SlotGeometry, np.ndarray, np.ndarray]:
    """Each slot's box offsets, predicted centres and velocity (``rows_kernel.fill_slots``
    or its numpy twin)."""
    p = ws.params
    N, tau = p.horizon, p.tau
    n_pt = len(keep)
    nv_pt = (int(pts.sides[keep].max()) if pts.n_fix else p.ped_sides) if n_pt else 2
    nv = max(nv_pt, walls.vertices.shape[1] if len(widx) else 2)
    S = ws.max_obstacles + ws.wall_slots
    kind_k, index_k = pts.kind[keep], pts.index[keep]
    sl = np.fromiter(pslot.values(), np.int64, n_pt)  # dict order = keep order
    kp, kv = pts.pos[keep], pts.vel[keep]
    if n_pt:
        phi0 = cons.phi0_rule(kp, kv, xi0, p.v_still)
        offs_pt = cons.point_offsets(pts.radius[keep], pts.sides[keep], phi0, nv)
    else:
        offs_pt = np.zeros((0, nv, 2))
    nw = len(widx)
    if nw:
        wsl = ws.max_obstacles + np.fromiter(wslot.values(), np.int64, nw)
        wall_slots = rk.Walls(wsl, walls.vertices[widx], walls.centre[widx], walls.source[widx])
    else:
        wall_slots = mrows.NO_WALLS
    points = rk.Points(sl, kp, kv, offs_pt, kind_k, index_k)
    steps = mrows.step_times(N, tau)
    if fast:
        out, sindex = mrows.empty_slots(S, nv, N + 1), np.empty(S, dtype=np.int64)
        # the arrays are built above with the kernel's types: its entry skips the typing
        rk.fill_slots_entry(np.ascontiguousarray(xi0, float), steps, points, wall_slots,
                            mrows.unused_offsets(nv), out, sindex)
    else:
        out, sindex = mrows.fill_slots_numpy(((S, nv, 2), (S, N + 1, 2), (S, 2)), xi0, steps,
                                             points, wall_slots)
    geom = cons.SlotGeometry(out.centre, out.offsets, out.velocity, out.activation, out.active)
    return geom, out.kind, sindex


def _future_paths(future: np.ndarray, index: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """The seen people's predicted paths (n, N+1, 2) from ``Obstacles.ped_future`` (rows
    ``index``), their present position ``pos`` where the prediction is missing."""
    f = np.asarray(future, float)[index]
    return np.where(np.isfinite(f), f, pos[: len(index), None, :])


def reach_filter(ws: ControllerWorkspace, xi0: np.ndarray, pp: np.ndarray, pv: np.ndarray,
                 cand: np.ndarray, paths: np.ndarray | None = None) -> np.ndarray:
    """The people among ``cand`` whose grown box can reach the chair's reachable
    footprint within the horizon, at most ``max_people`` (``mpc.reach``); ``paths``
    (n, N+1, 2): a predictor's centres instead of constant velocity."""
    p, vp = ws.params, ws.vehicle
    c0 = xi0 - p.eps * np.array([math.cos(ws.heading), math.sin(ws.heading)])
    a = vp.circumradius + p.ped_radius + p.ped_margin
    sel = mreach.select_people(pp[cand], pv[cand], c0, p.horizon * p.tau, a,
                               p.v_max + p.ped_growth, p.max_people,
                               None if paths is None else (paths[cand], p.tau),
                               compiled=ws.compiled_rows)
    return cand[sel]
