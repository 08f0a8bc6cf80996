"""Obstacle slots and position rows of one MPC step: the compiled path and its numpy reference.

The controller (``mpc.controller``) selects the obstacles of a step and gives each a
slot; this module fills the slots' geometry (centres over the horizon, vertex offsets,
velocities; unused slots a small square far away) and builds the position rows of
``footprint: rectangle`` (``constraints.halfplanes``, moved in by the footprint's swept
support :func:`footprint_rows`, ``constraints.tighten``) into the QP's values and bounds.
:func:`compiled_rows` and ``rows_kernel.fill_slots`` do it with the numba kernels of
``mpc.rows_kernel``, which repeat numpy's arithmetic; :func:`numpy_rows` and
:func:`fill_slots_numpy` are the numpy functions they must equal to the bit (the
reference; ``footprint: point`` always uses them). The maths of the rows is in the
``constraints`` and ``footprint`` module docstrings.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import footprint as fp
from hawheel_core.mpc import rows_kernel as rk
from hawheel_core.mpc.problem import QpStructure
from hawheel_core.params import MpcParams, VehicleParams

#: Slot kinds (``ControlOutput.slot_kind``).
KIND_UNUSED, KIND_PED, KIND_FIXED, KIND_WALL = -1, 0, 1, 2
_UNUSED_SQUARE = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
#: No wall slots: slot indices, vertices, centres and sources of zero pieces.
NO_WALLS = rk.Walls(np.zeros(0, np.int64), np.zeros((0, 2, 2)), np.zeros((0, 2)),
                    np.zeros(0, np.int64))



@dataclass
class RowsCache:
    """What the position rows of every step share (owned by this module)."""

    corners: np.ndarray
    """Footprint corners (4, 2) [m] about P (``footprint.corners_about_p``)."""
    fpar: np.ndarray
    """``rows_kernel.position_rows``'s footprint parameters (8,): half length, half
    width [m], eps [m], tau [s], w_max [rad/s], wall margin [m], soft dl [m], the
    pedestrian box's apothem growth [m]."""
    act_key: bytes | None = None
    """The active-slot mask the rows in ``act`` belong to."""
    act: tuple = ()
    """:func:`active_rows`' last answer."""
    _chair: rk.Chair | None = None

    def chair(self, n1: int, tau: float, a_max: float) -> rk.Chair:
        """``rows_kernel.Chair`` for n1 = N+1 steps (built once)."""
        if self._chair is None or len(self._chair.reach) != n1:
            self._chair = rk.Chair(np.array(self.corners, float), np.array(escape(n1, tau, a_max)),
                                   np.array(self.fpar, float))
        return self._chair


_FLOAT, _INT, _BOOL = np.dtype(float), np.dtype(np.int64), np.dtype(bool)


def _exact(slots: rk.Slots, motion: rk.Motion) -> bool:
    """Whether every array is C-contiguous with ``rows_kernel.position_rows``'s dtypes."""
    return (all(a.flags.c_contiguous and a.dtype == _FLOAT for a in motion)
            and all(a.flags.c_contiguous for a in slots)
            and slots.offsets.dtype == slots.centre.dtype == slots.velocity.dtype == _FLOAT
            and slots.activation.dtype == slots.active.dtype == _BOOL
            and slots.kind.dtype == _INT)


def make_cache(params: MpcParams, vehicle: VehicleParams) -> RowsCache:
    """The rows cache of a controller with ``params`` and ``vehicle``."""
    fpar = np.array([vehicle.length / 2.0, vehicle.width / 2.0, params.eps, params.tau,
                     vehicle.w_max, params.wall_margin,
                     params.dl_sl if params.soft_position else 0.0,
                     params.ped_margin * math.cos(math.pi / params.ped_sides)])
    return RowsCache(fp.corners_about_p(vehicle, params.eps), fpar)


class RowsWorkspace(Protocol):
    """What this module reads of the controller's workspace (``mpc.controller``)."""

    params: MpcParams
    vehicle: VehicleParams
    struct: QpStructure
    u_prev: np.ndarray
    rows_cache: RowsCache


def fill_slots_numpy(shape: tuple, xi0: np.ndarray, steps: np.ndarray, pts: rk.Points,
                     walls: rk.Walls) -> tuple[rk.Slots, np.ndarray]:
    """``rows_kernel.fill_slots`` in numpy (the reference): the slots' geometry and kinds
    (``rows_kernel.Slots``) and their sindex (S,), for ``shape`` = the shapes of the
    offsets (S, V, 2), centres (S, N+1, 2) and velocities (S, 2)."""
    S, nv = shape[0][:2]
    offsets = unused_offsets(nv)[None].repeat(S, axis=0)
    velocity = np.zeros(shape[2])
    activation = np.zeros(S, dtype=bool)
    active = np.zeros(S, dtype=bool)
    skind = np.full(S, KIND_UNUSED)
    sindex = np.full(S, -1)
    # Unused slots: a small square far away (keeps every number finite).
    centre = np.empty(shape[1])
    centre[:] = xi0 + 1e4
    sl = pts.slot
    if len(sl):
        offsets[sl] = pts.offsets
        centre[sl] = pts.pos[:, None, :] + steps[None, :, None] * pts.vel[:, None, :]
        velocity[sl] = pts.vel
        activation[sl] = True
        active[sl] = True
        skind[sl] = pts.kind
        sindex[sl] = pts.index
    wsl, wv, wc = walls.slot, walls.vertices, walls.centre
    if len(wsl):
        if wv.shape[1] < nv:
            wv = np.concatenate([wv, np.repeat(wv[:, -1:], nv - wv.shape[1], axis=1)], axis=1)
        offsets[wsl] = wv - wc[:, None, :]
        centre[wsl] = wc[:, None, :]
        active[wsl] = True
        skind[wsl] = KIND_WALL
        sindex[wsl] = walls.source
    return rk.Slots(offsets, centre, velocity, activation, active, skind), sindex


def empty_slots(S: int, nv: int, n1: int) -> rk.Slots:
    """Uninitialised slot arrays for ``rows_kernel.fill_slots``: S slots, nv vertices,
    n1 = N+1 steps."""
    return rk.Slots(np.empty((S, nv, 2)), np.empty((S, n1, 2)), np.empty((S, 2)),
                    np.empty(S, dtype=bool), np.empty(S, dtype=bool), np.empty(S, dtype=np.int64))


@functools.lru_cache(maxsize=8)
def cached_arange(n: int) -> np.ndarray:
    """``np.arange(n)`` (read-only, cached)."""
    a = np.arange(n)
    a.setflags(write=False)
    return a


@functools.lru_cache(maxsize=16)
def ped_constants(n: int, radius: float, sides: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kinds, radii [m] and vertex counts (n,) of n pedestrian slots (read-only, cached)."""
    out = (np.full(n, KIND_PED), np.full(n, radius), np.full(n, sides))
    for a in out:
        a.setflags(write=False)
    return out


@functools.lru_cache(maxsize=8)
def unused_offsets(nv: int) -> np.ndarray:
    """Offsets (nv, 2) [m] of an unused slot's square (read-only, cached)."""
    o = _UNUSED_SQUARE[np.minimum(np.arange(nv), 3)]
    o.setflags(write=False)
    return o


@functools.lru_cache(maxsize=8)
def step_times(horizon: int, tau: float) -> np.ndarray:
    """Times (N+1,) [s] of the horizon steps."""
    return tau * np.arange(horizon + 1)


@functools.lru_cache(maxsize=8)
def escape(n1: int, tau: float, a_max: float) -> np.ndarray:
    """Distances (n1,) [m] P gains from rest at a_max over steps 0..n1-1: a (k tau)^2 / 2."""
    return 0.5 * a_max * (tau * np.arange(n1)) ** 2


def footprint_rows(ws: RowsWorkspace, hp: cons.HalfPlanes, geom: cons.SlotGeometry,
                   skind: np.ndarray, robot: np.ndarray, rvel: np.ndarray, xi0: np.ndarray,
                   theta0: float, u_sh: np.ndarray, dl: float, lanes: bool = False
                   ) -> tuple[cons.HalfPlanes, np.ndarray]:
    """Rows moved in by the footprint's swept support (``mpc.footprint``; walls by at
    least ``wall_margin``; capped as in the comment below) and
    the soft tightening per row (S, N): what is left of dl beyond the hard move (and
    the box growth of ``ped_margin``), so dl stays P's total preferred distance.
    ``lanes``: point obstacles' rows the predicted footprint crosses become lane lines
    (``footprint.lane_rows``), each capped at P's clearance to its own line."""
    p, vp, active = ws.params, ws.vehicle, geom.active
    theta = fp.predicted_headings(theta0, u_sh, p.eps, p.tau, vp.w_max)
    lo, hi = fp.heading_intervals(theta, vp.w_max * p.tau)
    sigma = fp.support(hp.h, lo, hi, ws.rows_cache.corners)
    wall = skind == KIND_WALL
    if lanes:
        h, lim, sigma, lane = fp.lane_rows(hp.h, hp.l, sigma, robot, rvel, geom.centre,
                                           geom.offsets, geom.velocity, lo, hi,
                                           ws.rows_cache.corners,
                                           (active & ~wall)[:, None] & ~hp.inside)
        hp = cons.HalfPlanes(h, lim, hp.edge, hp.dangerous, hp.inside)
    if p.wall_margin > 0.0:
        sigma = np.where(wall[:, None], np.maximum(sigma, p.wall_margin), sigma)
    # Walls: capped at P's clearance (a start near a wall stays feasible). Pedestrians
    # and fixed obstacles: capped at P's clearance plus what P can gain from rest at
    # a_max, a_max (k tau)^2 / 2, so a footprint over a (moving) line is pushed out as
    # fast as the chair can, not allowed to stay over it (a constant cap was: measured
    # contact in 6.1.5b) nor asked to jump out (no cap: acceleration slack at its
    # bound, and the applied velocity over it after the w_max saturation, in 6.1.5c).
    # A lane line's clearance is P's to that line moved back to the obstacle's place now.
    hp = cons.tighten(hp, active & wall, sigma, xi0)
    clear0 = np.maximum(hp.l[:, 0] - hp.h[:, 0] @ xi0, 0.0)
    reach = escape(hp.l.shape[1], p.tau, p.a_max)
    base = clear0[:, None]
    if lanes:
        hx, hy, c = hp.h[..., 0], hp.h[..., 1], geom.centre
        own = (hp.l - (hx * (c[..., 0] - c[:, :1, 0]) + hy * (c[..., 1] - c[:, :1, 1]))
               - (hx * xi0[0] + hy * xi0[1]))
        base = np.where(lane, np.maximum(own, 0.0), base)
    m = np.minimum(sigma, base + reach[None, :])
    hp = cons.HalfPlanes(hp.h, hp.l - np.where((active & ~wall)[:, None], m, 0.0),
                         hp.edge, hp.dangerous, hp.inside)
    grow = p.ped_margin * math.cos(math.pi / p.ped_sides)  # apothem growth [m]
    base = np.where(skind == KIND_PED, dl - grow, dl)
    soft = np.maximum(base[:, None] - sigma[:, 1:], 0.0)
    return hp, soft


def compiled_rows(ws: RowsWorkspace, geom: cons.SlotGeometry, skind: np.ndarray,
                  robot: np.ndarray, rvel: np.ndarray, xi0: np.ndarray, theta0: float,
                  u_sh: np.ndarray, values: np.ndarray, ubound: np.ndarray,
                  lanes: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``footprint: rectangle`` rows by ``rows_kernel.position_rows``: the same rows as
    ``halfplanes`` + :func:`footprint_rows` (with ``lanes``) + ``set_position_rows``,
    written into the QP's ``values`` / ``ubound``; returns the rows' h (S, N+1, 2),
    l (S, N+1), the inside flags (S, N+1) (unused slots' h and l unspecified) and the
    number of active slots with P inside at step 0."""
    S, n1 = geom.centre.shape[:2]
    h = np.empty((S, n1, 2))
    lim = np.empty((S, n1))
    inside = np.empty((S, n1), dtype=bool)
    st, p = ws.struct, ws.params
    slots = rk.Slots(geom.offsets, geom.centre, geom.velocity, geom.activation, geom.active,
                     skind)
    motion = rk.Motion(robot, rvel, xi0, u_sh)
    # the entry skips numba's typing: only for arrays of exactly the signature's types
    kernel = rk.position_rows_entry if _exact(slots, motion) else rk.position_rows
    n_inside = kernel(slots, motion, theta0, ws.rows_cache.chair(n1, p.tau, p.a_max), True,
                      bool(lanes), rk.RowsOut(h, lim, inside), rk.QpBlock(values, ubound),
                      st.o_spos, st.o_e)
    return h, lim, inside, int(n_inside)


def active_rows(ws: RowsWorkspace, active: np.ndarray) -> tuple[np.ndarray, ...]:
    """``act`` (S, N) bool (the slot's rows are used), their flat row indices (K,), each
    row's slot and horizon step i in 1..N (K,), and its index into (S, N+1) arrays (K,)
    (read-only, kept while the active slots stay the same)."""
    key, cache = active.tobytes(), ws.rows_cache
    if cache.act_key != key:
        N = ws.params.horizon
        act = np.repeat(active[:, None], N, axis=1)
        rows = np.flatnonzero(act.reshape(-1))
        slot, step = rows // N, rows % N + 1
        out = (act, rows, slot, step, slot * (N + 1) + step)
        for a in out:
            a.setflags(write=False)
        cache.act_key, cache.act = key, out
    return cache.act


def numpy_rows(ws: RowsWorkspace, geom: cons.SlotGeometry, skind: np.ndarray,
               robot: np.ndarray, rvel: np.ndarray, xi0: np.ndarray, theta0: float,
               u_sh: np.ndarray, act: np.ndarray, lanes: bool = False) -> cons.HalfPlanes:
    """Position rows with the numpy functions (the reference of :func:`compiled_rows`;
    ``footprint: point`` always), written into the QP by ``set_position_rows``;
    ``lanes``: see :func:`footprint_rows`."""
    p, st, N = ws.params, ws.struct, ws.params.horizon
    if p.footprint == "rectangle":  # chair-sized cone and edge choice, nearest-point walls
        vp = ws.vehicle
        hp = cons.halfplanes(geom, robot, rvel, vp.length / 2.0, vp.width / 2.0, True)
    else:
        hp = cons.halfplanes(geom, robot, rvel)
    dl: float | np.ndarray = p.dl_sl if p.soft_position else 0.0
    if p.footprint == "rectangle":
        hp, dl = footprint_rows(ws, hp, geom, skind, robot, rvel, xi0, theta0, u_sh, dl, lanes)
    elif p.wall_margin > 0.0 or p.ped_margin > 0.0:
        # The margins are hard; the soft tightening keeps the rest of dl (SPEC's dl is
        # the total preferred distance, the margins move part of it into the hard row).
        wall = skind == KIND_WALL
        if p.wall_margin > 0.0:
            hp = cons.tighten(hp, wall, p.wall_margin, xi0)
        grow = p.ped_margin * math.cos(math.pi / p.ped_sides)  # apothem growth [m]
        per = np.where(wall, max(dl - p.wall_margin, 0.0),
                       np.where(skind == KIND_PED, max(dl - grow, 0.0), dl))
        dl = np.repeat(per[:, None], N, axis=1)
    st.set_position_rows(xi0, hp.h[:, 1:], hp.l[:, 1:], act, dl)
    return hp


def warm_kernels(ws: RowsWorkspace) -> None:
    """Compile (or load from numba's cache) the ``rows_kernel`` functions outside any
    timed step (each footprint mode uses ``positions`` and ``solution_parts``)."""
    st, N = ws.struct, ws.params.horizon
    S = st.layout.slots
    values, u = st.values.copy(), st.u.copy()
    geom = cons.SlotGeometry(np.zeros((S, N + 1, 2)), np.tile(unused_offsets(4), (S, 1, 1)),
                             np.zeros((S, 2)), np.zeros(S, bool), np.ones(S, bool))
    robot = np.zeros((N + 1, 2)) + 5.0
    rk.robot_prediction(ws.u_prev, np.zeros(2), ws.params.tau, robot, np.empty((N + 1, 2)),
                        np.empty((N, 2)))
    rk.positions(ws.u_prev, np.zeros(2), ws.params.tau, robot)
    rk.select_walls(np.zeros((1, 2, 2)), np.zeros(2), 1.0, 1)
    one, nv = np.zeros(1, np.int64), 4
    rk.fill_slots(np.zeros(2), step_times(N, ws.params.tau),
                  rk.Points(one, np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, nv, 2)), one,
                            one), NO_WALLS, unused_offsets(nv), empty_slots(S, nv, N + 1),
                  np.empty(S, np.int64))
    lay = st.layout
    rk.solution_parts(np.zeros(lay.n), np.ones(S, bool), lay.i_spos, lay.i_sacc, lay.i_e,
                      np.empty(S), np.empty(2), np.empty(S))
    compiled_rows(ws, geom, np.full(S, KIND_PED), robot, np.zeros((N + 1, 2)), np.zeros(2),
                   0.0, np.zeros((N, 2)), values, u)
