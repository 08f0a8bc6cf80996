"""Compiled space-time search of the guide (``mpc.guide``, issue 15).

The oracle's A* (``oracle/kernel.py``) over *predicted* motion: person j at ``pos_j +
vel_j t`` (constant velocity, thesis 3.2.1) with a body of radius ``radius + growth t``;
the chair as the loop moves it (constant (v, w) per step, exact chords, ``check``
instants per step, footprint rectangle). State: C's pose, speed and turn-rate index,
depth; per step the speed index changes by at most one (``a_max tau``), the turn rate
by ``max_dw`` indices, P's speed <= ``vp_max``; the first state per space-time cell is
kept. Cost: time, ``gap_weight tau max(0, gap - clearance)^2`` per step, ``hold_weight
tau`` per step off the previous guide (hysteresis). Ends at depth ``depth`` or the goal
disc, f = g + ``h_weight`` x the time to the goal; else the deepest state (the longest
clear motion). Named tuples: :class:`Chair`, :class:`Lattice` (per controller) and
:class:`Crowd` (per step).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hawheel_core.jit import njit
from hawheel_core.oracle.kernel import _insert, _pop, _push, _wrap, hits_wall, time_to_go


class Chair(NamedTuple):
    """Footprint and loop timing (constant per controller)."""

    half_l: float
    """Footprint half-length [m]."""
    half_w: float
    """Footprint half-width [m]."""
    offset: float
    """Footprint centre ahead of C [m]."""
    reach: float
    """Largest distance [m] of a footprint point from C."""
    eps: float
    """Distance of P ahead of C [m]."""
    tau: float
    """Control period [s]."""
    check: int
    """Contact instants per step."""
    wall_margin: float
    """Footprint growth [m] against walls."""


class Lattice(NamedTuple):
    """Controls, limits, resolution and cost weights (constant per controller)."""

    dv: float
    """Speed quantum [m/s] (= a_max tau)."""
    v_lo: int
    v_hi: int
    """Speed index bounds (v = i dv)."""
    omegas: np.ndarray
    """(b,) float64 turn rates [rad/s], ascending."""
    max_dw: int
    """Largest turn-rate index change per step."""
    vp_max: float
    """Cap on P's speed [m/s]."""
    v_h: float
    a_h: float
    """Speed [m/s] and acceleration [m/s^2] of the heuristic."""
    cell: float
    """Pruning cell side [m]."""
    n_theta: int
    """Pruning heading bins."""
    depth: int
    """Steps searched."""
    max_nodes: int
    """Node budget."""
    h_weight: float
    """Weight of the heuristic (> 1: weighted A*)."""
    gap: float
    """Preferred clearance [m] of the footprint from a predicted body."""
    gap_weight: float
    """Weight [1/m^2] of the personal-space cost per second."""
    hold_weight: float
    """Cost [-] per second of the time spent farther than ``hold_radius`` from the
    previous guide."""
    hold_radius: float
    """[m]."""


class Crowd(NamedTuple):
    """What the guide sees at one step."""

    pos: np.ndarray
    """(J, 2) [m] people's centres now."""
    vel: np.ndarray
    """(J, 2) [m/s] their velocities."""
    radius: float
    """Body radius plus contact margin [m] at t = 0."""
    growth: float
    """Growth of the body radius [m/s]."""
    wall_xy: np.ndarray
    """(n, 2) [m] vertices of convex wall polygons (a segment: 2 vertices)."""
    wall_ptr: np.ndarray
    """(w + 1,) int64: polygon q is ``wall_xy[wall_ptr[q]:wall_ptr[q + 1]]``."""
    goal: np.ndarray
    """(3,) goal x, y [m] and radius [m] (C in the disc ends the search)."""
    prev: np.ndarray
    """(depth + 1, 2) [m] the previous guide's C positions at this step's times (NaN:
    none; no hysteresis cost)."""


#: Search outcomes: the depth (or the goal) was reached, or only the deepest state.
REACHED, DEEPEST = 0, 1


@njit
def step_clearance(x: float, y: float, th: float, v: float, w: float, k: int,
                   chair: Chair, crowd: Crowd, near: np.ndarray, n_near: int
                   ) -> tuple[float, float, float, float]:
    """Integrate step k with (v, w) in ``chair.check`` sub-steps: (least clearance [m] of
    the footprint to a predicted body over the step's instants, negative on contact or
    a wall hit; end pose). Only the people ``near[:n_near]`` are looked at."""
    n = chair.check
    h = chair.tau / n
    hl, hw, off = chair.half_l, chair.half_w, chair.offset
    half = w * h / 2.0
    sinc = 1.0 if half == 0.0 else math.sin(half) / half
    chord = v * h * sinc
    ch, sh = math.cos(half), math.sin(half)
    cf, sf = math.cos(2.0 * half), math.sin(2.0 * half)
    c, sn = math.cos(th), math.sin(th)
    best = np.inf
    for s in range(1, n + 1):
        mc, ms = c * ch - sn * sh, sn * ch + c * sh
        x += chord * mc
        y += chord * ms
        c, sn = c * cf - sn * sf, sn * cf + c * sf
        t = (k + s / n) * chair.tau
        r = crowd.radius + crowd.growth * t
        for q in range(n_near):
            j = near[q]
            dx = crowd.pos[j, 0] + t * crowd.vel[j, 0] - x
            dy = crowd.pos[j, 1] + t * crowd.vel[j, 1] - y
            ex = max(abs(c * dx + sn * dy - off) - hl, 0.0)
            ey = max(abs(-sn * dx + c * dy) - hw, 0.0)
            g = math.sqrt(ex * ex + ey * ey) - r
            if g < best:
                best = g
            if g < 0.0:
                return g, x, y, th
        if crowd.wall_ptr.shape[0] > 1 and hits_wall(
                x, y, th + s * 2.0 * half, chair.wall_margin, chair, crowd):
            return -1.0, x, y, th
    return best, x, y, _wrap(th + n * 2.0 * half)


@njit
def near_people(x: float, y: float, k: int, v_top: float, chair: Chair, crowd: Crowd,
                near: np.ndarray) -> int:
    """Write into ``near`` the people who can touch the footprint of a chair at C = (x,
    y) during step k (C moves at most ``v_top tau``); their count."""
    t0, t1 = k * chair.tau, (k + 1) * chair.tau
    base = abs(chair.offset) + chair.reach + crowd.radius + crowd.growth * t1
    m = 0
    for j in range(crowd.pos.shape[0]):
        sp = math.sqrt(crowd.vel[j, 0] ** 2 + crowd.vel[j, 1] ** 2)
        r = base + (v_top + sp) * chair.tau
        dx = crowd.pos[j, 0] + t0 * crowd.vel[j, 0] - x
        dy = crowd.pos[j, 1] + t0 * crowd.vel[j, 1] - y
        if abs(dx) <= r and abs(dy) <= r:
            near[m] = j
            m += 1
    return m


@njit
def _key(x: float, y: float, th: float, i: int, j: int, k: int, lat: Lattice) -> np.int64:
    """Space-time cell of a state: C's cell, heading bin, speed and turn-rate index,
    depth (the turn rate is part of the state: siblings differ by less than a cell)."""
    ix = int(math.floor(x / lat.cell)) + 4096
    iy = int(math.floor(y / lat.cell)) + 4096
    it = int(math.floor((th + math.pi) / (2.0 * math.pi) * lat.n_theta)) % lat.n_theta
    nv = lat.v_hi - lat.v_lo + 1
    nw = lat.omegas.shape[0]
    cell = (((k * 8192) + ix) * 8192 + iy) * lat.n_theta + it
    return np.int64((cell * nv + (i - lat.v_lo)) * nw + j)


@njit
def step_cost(clear: float, x: float, y: float, k: int, chair: Chair, lat: Lattice,
              crowd: Crowd) -> float:
    """Cost [s] of step k ending at C = (x, y) with least clearance ``clear`` [m]."""
    g = chair.tau
    if clear < lat.gap:
        g += lat.gap_weight * chair.tau * (lat.gap - clear) ** 2
    px, py = crowd.prev[k + 1, 0], crowd.prev[k + 1, 1]
    if np.isfinite(px) and math.hypot(x - px, y - py) > lat.hold_radius:
        g += lat.hold_weight * chair.tau
    return g


@njit
def search(x0: float, y0: float, th0: float, i0: int, j0: int, chair: Chair, lat: Lattice,
           crowd: Crowd) -> tuple[int, int, int, np.ndarray, np.ndarray, np.ndarray,
                                  np.ndarray, np.ndarray]:
    """The cheapest lattice motion over ``lat.depth`` steps (module docstring).

    Returns (outcome REACHED / DEEPEST, end node, nodes made, parent, speed index,
    turn-rate index, depth, cost f of each node); node 0 is the start.
    """
    cap = lat.max_nodes
    parent = np.full(cap, -1, np.int32)
    vidx = np.zeros(cap, np.int16)
    widx = np.zeros(cap, np.int16)
    depth = np.zeros(cap, np.int16)
    px, py, pth, gg = np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap)
    ff = np.empty(cap)
    size = 1
    while size < 2 * cap:
        size *= 2
    table = np.zeros(size, np.int64)
    hf, hn = np.empty(cap), np.empty(cap, np.int32)
    near = np.empty(crowd.pos.shape[0], np.int64)
    v_top = max(abs(lat.v_lo), abs(lat.v_hi)) * lat.dv
    gx, gy, gr = crowd.goal[0], crowd.goal[1], crowd.goal[2]
    px[0], py[0], pth[0], vidx[0], widx[0], gg[0] = x0, y0, th0, i0, j0, 0.0
    _insert(table, _key(x0, y0, th0, i0, j0, 0, lat))
    d0 = math.hypot(x0 - gx, y0 - gy) - gr
    ff[0] = lat.h_weight * time_to_go(d0, i0 * lat.dv, lat.v_h, lat.a_h)
    nh = _push(hf, hn, 0, ff[0], 0)
    n = 1
    deep = 0
    nb = lat.omegas.shape[0]
    while nh > 0:
        node, nh = _pop(hf, hn, nh)
        k = int(depth[node])
        if k > depth[deep] or (k == depth[deep] and ff[node] < ff[deep]):
            deep = node
        d = math.hypot(px[node] - gx, py[node] - gy) - gr
        if k >= lat.depth or d <= 0.0:
            return (REACHED, node, n, parent[:n].copy(), vidx[:n].copy(), widx[:n].copy(),
                    depth[:n].copy(), ff[:n].copy())
        n_near = near_people(px[node], py[node], k, v_top, chair, crowd, near)
        for a in range(-1, 2):
            i = int(vidx[node]) + a
            if i < lat.v_lo or i > lat.v_hi:
                continue
            v = i * lat.dv
            for b in range(max(0, int(widx[node]) - lat.max_dw),
                           min(nb, int(widx[node]) + lat.max_dw + 1)):
                w = lat.omegas[b]
                if math.sqrt(v * v + chair.eps * chair.eps * w * w) > lat.vp_max + 1e-12:
                    continue
                clear, x, y, th = step_clearance(px[node], py[node], pth[node], v, w, k,
                                                 chair, crowd, near, n_near)
                if clear < 0.0:
                    continue
                if not _insert(table, _key(x, y, th, i, b, k + 1, lat)):
                    continue
                if n >= cap:
                    return (DEEPEST, deep, n, parent[:n].copy(), vidx[:n].copy(),
                            widx[:n].copy(), depth[:n].copy(), ff[:n].copy())
                g = gg[node] + step_cost(clear, x, y, k, chair, lat, crowd)
                dg = math.hypot(x - gx, y - gy) - gr
                px[n], py[n], pth[n], gg[n] = x, y, th, g
                parent[n], vidx[n], widx[n], depth[n] = node, i, b, k + 1
                # equal f: the deeper state first
                ff[n] = g + lat.h_weight * time_to_go(dg, v, lat.v_h, lat.a_h) - 1e-9 * (k + 1)
                nh = _push(hf, hn, nh, ff[n], n)
                n += 1
    return (DEEPEST, deep, n, parent[:n].copy(), vidx[:n].copy(), widx[:n].copy(),
            depth[:n].copy(), ff[:n].copy())


@njit
def straight_clear(x0: float, y0: float, th0: float, v: np.ndarray, w: np.ndarray,
                   chair: Chair, crowd: Crowd) -> float:
    """Least clearance [m] of the command sequence (v, w) (n,) from (x0, y0, th0)
    (negative: a contact or a wall hit)."""
    near = np.empty(crowd.pos.shape[0], np.int64)
    v_top = np.max(np.abs(v)) if v.shape[0] else 0.0
    x, y, th = x0, y0, th0
    best = np.inf
    for k in range(v.shape[0]):
        n_near = near_people(x, y, k, v_top, chair, crowd, near)
        c, x, y, th = step_clearance(x, y, th, v[k], w[k], k, chair, crowd, near, n_near)
        best = min(best, c)
        if c < 0.0:
            return c
    return best


#: Helpers the pure-Python reference swaps for their ``py_func`` (``guide.run_search``).
KERNELS = ("_wrap", "hits_wall", "time_to_go", "_insert", "_push", "_pop", "step_clearance",
           "near_people", "_key", "step_cost")
