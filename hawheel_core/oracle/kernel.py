"""Compiled space-time A* of the oracle (issue 22) and its contact test.

The chair moves as the benchmark's loop moves it (a constant (v, w) per step, exact
chord integration in ``substeps`` sub-steps, thesis 3.1.1) and contacts are decided at
every sub-step as ``bench/episode.py`` decides them, with a signed ``margin`` on the
bodies and the footprint; the conservative check (``sweep``) also covers the time in
between (:func:`step_free`). State: exact (x, y, theta) of C, speed index and depth;
successors change the speed by one of ``dvi`` and turn at one of ``omegas`` with P's
speed <= ``vp_max``; pruned to the first state per hybrid-A* cell. Cost = arrival time,
heuristic = the time to the goal disc at acceleration ``a_h`` up to ``v_h``
(admissible), so the first goal state popped is the lattice's fastest. Kernels take
three named tuples: :class:`Bodies`, :class:`Chair` and :class:`Lattice`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hawheel_core.jit import njit
from hawheel_core.params import INTIMATE_M


class Bodies(NamedTuple):
    """The scene's obstacles."""

    ped: np.ndarray
    """(K + 1, J, 2) [m] people's centres at the steps, NaN while absent."""
    wall_xy: np.ndarray
    """(n, 2) [m] vertices of the convex wall polygons, concatenated."""
    wall_ptr: np.ndarray
    """(w + 1,) int64: polygon q is ``wall_xy[wall_ptr[q]:wall_ptr[q + 1]]``."""
    speed: np.ndarray
    """(K, J) [m/s] person j's speed over step k (0 while absent)."""


class Chair(NamedTuple):
    """Footprint, contact margin, loop timing and goal."""

    half_l: float
    """Footprint half-length [m]."""
    half_w: float
    """Footprint half-width [m]."""
    offset: float
    """Footprint centre ahead of C [m]."""
    body_r: float
    """Body disc radius [m]."""
    margin: float
    """Signed contact margin [m] (> 0 conservative, < 0 relaxed)."""
    tau: float
    """Control period [s]."""
    check: int
    """Contact instants per step (the loop integrates and checks at ``substeps``; a
    multiple of it keeps its instants among the checked ones)."""
    sweep: bool
    """Also the step's start, and margins that cover the time between instants."""
    reach: float
    """Largest distance [m] of a footprint point from C."""
    eps: float
    """Distance of P ahead of C [m]."""
    goal_x: float
    goal_y: float
    goal_r: float
    """C must come within goal_r [m] of the goal."""
    growth: float = 0.0
    """Growth [m/s] of every body's radius with the time into the search (a predicted
    future's uncertainty; 0 for a known one)."""
    lane_w: float = 0.0
    """Cost [s per s] of C's footprint centre in a person's lane (0: cost = time only)."""
    lane_s: float = 0.0
    """A person's lane: the segment they walk in the next ``lane_s`` [s] at their speed
    of the step (:func:`lane_cost`)."""
    lane_r: float = 0.5
    """Width [m] of the lane cost's ramp beyond contact (the cost falls from 1 to 0)."""
    near_w: float = 0.0
    """Cost [s per s] of a person's predicted body touching the footprint (0: none;
    :func:`near_cost`)."""
    near_r: float = INTIMATE_M
    """Clearance [m] below which a person costs (Hall's intimate zone); the cost falls
    linearly from ``near_w`` at contact to 0 there."""


class Lattice(NamedTuple):
    """The search's controls, limits and resolution."""

    dv: float
    """Speed quantum [m/s]."""
    v_lo: int
    v_hi: int
    """Speed index bounds (v = i dv)."""
    dvi: np.ndarray
    """(a,) int64 speed-index changes per step."""
    omegas: np.ndarray
    """(b,) float64 turn rates [rad/s]."""
    vp_max: float
    """Cap on P's speed [m/s] (inf: none)."""
    v_h: float
    a_h: float
    """Speed [m/s] and acceleration [m/s^2] of the heuristic (>= the chair's)."""
    cell: float
    """Pruning cell side [m]."""
    n_theta: int
    """Pruning heading bins."""
    max_depth: int
    """Last step index at which the goal may be reached."""
    max_nodes: int
    """Node budget (the search stops undecided when it is spent)."""
    h_weight: float
    """Weight of the heuristic in f (1: A*, the fastest; > 1: weighted A*, a solution
    within that factor of the fastest, found sooner)."""
    horizon_goal: bool = False
    """States at ``max_depth`` end the search too (a receding horizon: cost = the time
    there plus the heuristic's time to the goal)."""
    hold_from: int = 1 << 30
    """From this depth on a successor holds its turn rate for ``hold`` steps (coarser
    time far ahead; the speed ramps by the successor's change every step of it)."""
    hold: int = 1
    """Steps a successor spans from ``hold_from`` on (the last ones end at
    ``max_depth``)."""
    w_step: int = 1 << 20
    """Largest change of the turn-rate index (into ``omegas``) from a step to the next
    (1: turn rates change by one quantum a step; large: any)."""
    a_step: int = 1 << 20
    """Largest change of the speed-change index (into ``dvi``) from a step to the next
    (1: the acceleration changes by one quantum a step; large: any)."""
    w0: int = -1
    """Turn-rate index of the step before the start (-1: unknown, the first step free)."""
    a0: int = -1
    """Speed-change index of the step before the start (-1: unknown)."""


#: Search outcomes.
FOUND, EXHAUSTED, BUDGET = 0, 1, 2


@njit
def _wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi] as ``vehicle.wrap_angle``."""
    a = math.pi - ((math.pi - a) % (2.0 * math.pi))
    if a <= -math.pi:
        a += 2.0 * math.pi
    return a


@njit
def integrate(x: float, y: float, th: float, v: float, w: float, h: float
              ) -> tuple[float, float, float]:
    """Exact unicycle step (``vehicle.integrate_unicycle``, heading wrapped)."""
    dth = w * h
    half = dth / 2.0
    sinc = 1.0 if half == 0.0 else math.sin(half) / half
    chord = v * h * sinc
    mid = th + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), _wrap(th + dth)


@njit
def body_gap(x: float, y: float, th: float, px: float, py: float, hl: float, hw: float,
             off: float) -> float:
    """Distance [m] from point (px, py) to the footprint at pose (x, y, th), 0 inside."""
    c, s = math.cos(th), math.sin(th)
    dx, dy = px - x, py - y
    lx = c * dx + s * dy - off
    ly = -s * dx + c * dy
    ex = max(abs(lx) - hl, 0.0)
    ey = max(abs(ly) - hw, 0.0)
    return math.sqrt(ex * ex + ey * ey)


@njit
def _extent(ax: float, ay: float, cx: float, cy: float, hl: float, hw: float, c: float,
            s: float) -> tuple[float, float]:
    """Projection interval of the rectangle (centre, half-sizes, axes) on (ax, ay)."""
    mid = cx * ax + cy * ay
    r = hl * abs(c * ax + s * ay) + hw * abs(-s * ax + c * ay)
    return mid - r, mid + r


@njit
def hits_wall(x: float, y: float, th: float, grow: float, chair: Chair, bodies: Bodies
              ) -> bool:
    """Footprint grown by ``grow`` [m] overlaps a convex wall polygon (separating axes:
    the footprint's two axes and the polygon's edge normals)."""
    nw = bodies.wall_ptr.shape[0] - 1
    if nw <= 0:
        return False
    xy = bodies.wall_xy
    c, s = math.cos(th), math.sin(th)
    hl, hw = chair.half_l + grow, chair.half_w + grow
    cx, cy = x + chair.offset * c, y + chair.offset * s
    rad = math.sqrt(hl * hl + hw * hw)
    for q in range(nw):
        a, b = bodies.wall_ptr[q], bodies.wall_ptr[q + 1]
        lo_x, hi_x, lo_y, hi_y = np.inf, -np.inf, np.inf, -np.inf
        for i in range(a, b):
            lo_x, hi_x = min(lo_x, xy[i, 0]), max(hi_x, xy[i, 0])
            lo_y, hi_y = min(lo_y, xy[i, 1]), max(hi_y, xy[i, 1])
        if cx + rad < lo_x or cx - rad > hi_x or cy + rad < lo_y or cy - rad > hi_y:
            continue
        m = b - a
        separated = False
        for e in range(2 + m):
            if e == 0:
                ax, ay = c, s
            elif e == 1:
                ax, ay = -s, c
            else:
                i0 = a + e - 2
                i1 = a + (e - 1) % m
                ax = -(xy[i1, 1] - xy[i0, 1])
                ay = xy[i1, 0] - xy[i0, 0]
                if abs(ax) + abs(ay) < 1e-12:
                    continue
            r0, r1 = _extent(ax, ay, cx, cy, hl, hw, c, s)
            p0, p1 = np.inf, -np.inf
            for i in range(a, b):
                d = xy[i, 0] * ax + xy[i, 1] * ay
                p0, p1 = min(p0, d), max(p1, d)
            if r1 < p0 or p1 < r0:
                separated = True
                break
        if not separated:
            return True
    return False


@njit
def step_free(x: float, y: float, th: float, v: float, w: float, k: int, chair: Chair,
              bodies: Bodies, near: np.ndarray, n_near: int
              ) -> tuple[bool, float, float, float]:
    """Integrate step k with (v, w) in ``chair.check`` sub-steps; (no contact, end pose).

    With ``chair.sweep`` the pose at the step's start is checked too and each instant's
    margin grows by the most the gap can shrink within half a sub-step: (|v| + |w| R +
    the person's speed over the step) h / 2, R the footprint's reach from C -- so no
    contact at any instant of the step, not only at the checked ones. Only the people
    ``near[:n_near]`` are looked at (:func:`near_people`).
    """
    n = chair.check
    h = chair.tau / n
    ped, spd = bodies.ped, bodies.speed
    hl, hw, off = chair.half_l, chair.half_w, chair.offset
    own = (abs(v) + abs(w) * chair.reach) * h / 2.0 if chair.sweep else 0.0
    far = abs(chair.offset) + chair.reach  # no contact beyond far + lim (a cheap skip)
    # the chord form of ``integrate`` by rotations: e(theta_s) = e(theta_0) e(w h)^s and
    # the chord's direction e(theta_{s-1} + w h / 2)
    half = w * h / 2.0
    sinc = 1.0 if half == 0.0 else math.sin(half) / half
    chord = v * h * sinc
    ch, sh = math.cos(half), math.sin(half)
    cf, sf = math.cos(2.0 * half), math.sin(2.0 * half)
    c, sn = math.cos(th), math.sin(th)
    th0 = th
    s0 = 0 if chair.sweep else 1
    for s in range(s0, n + 1):
        if s > 0:
            mc, ms = c * ch - sn * sh, sn * ch + c * sh
            x += chord * mc
            y += chord * ms
            c, sn = c * cf - sn * sf, sn * cf + c * sf
        a = s / n
        for q in range(n_near):
            j = near[q]
            px = ped[k, j, 0] + a * (ped[k + 1, j, 0] - ped[k, j, 0])
            py = ped[k, j, 1] + a * (ped[k + 1, j, 1] - ped[k, j, 1])
            if not (np.isfinite(px) and np.isfinite(py)):
                continue
            lim = chair.body_r + chair.margin + chair.growth * (k + a) * chair.tau
            if chair.sweep:
                lim += own + spd[k, j] * h / 2.0
            dx, dy = px - x, py - y
            if abs(dx) > far + lim or abs(dy) > far + lim:
                continue
            ex = max(abs(c * dx + sn * dy - off) - hl, 0.0)
            ey = max(abs(-sn * dx + c * dy) - hw, 0.0)
            if ex * ex + ey * ey < lim * lim:
                return False, x, y, th
        if bodies.wall_ptr.shape[0] > 1:
            th_s = th0 + s * 2.0 * half
            if hits_wall(x, y, th_s, chair.margin + own, chair, bodies):
                return False, x, y, th
    th = th0
    for _ in range(n):  # the heading as the loop wraps it, sub-step by sub-step
        th = _wrap(th + 2.0 * half)
    return True, x, y, th


@njit
def near_people(x: float, y: float, k: int, v_top: float, w_top: float, chair: Chair,
                bodies: Bodies, near: np.ndarray) -> int:
    """Write into ``near`` the people who can touch a chair at (x, y) during step k with
    |v| <= v_top, |w| <= w_top (farther ones cannot: the chair's point moves at most
    (v_top + w_top R) tau, the person spd tau); their count."""
    ped, spd = bodies.ped, bodies.speed
    h = chair.tau / chair.check
    base = (abs(chair.offset) + chair.reach + chair.body_r + abs(chair.margin)
            + chair.growth * (k + 1) * chair.tau)
    move = (v_top + w_top * chair.reach) * (chair.tau + h / 2.0)
    m = 0
    for j in range(ped.shape[1]):
        px, py = ped[k, j, 0], ped[k, j, 1]
        if not (np.isfinite(px) and np.isfinite(py)):
            continue  # absent at the step's start: the loop's interpolation skips them
        r = base + move + spd[k, j] * (chair.tau + h / 2.0)
        if abs(px - x) <= r and abs(py - y) <= r:
            near[m] = j
            m += 1
    return m


@njit
def lane_cost(x: float, y: float, th: float, k: int, chair: Chair, bodies: Bodies) -> float:
    """The lane cost of C at (x, y, th) at step k: ``lane_w tau`` times the sum over people
    of ``max(0, 1 - c / lane_r)``, c the distance of the footprint centre from the
    segment the person walks in the next ``lane_s`` at its step-(k-1) velocity, less the
    footprint's half-width and the body radius."""
    ped = bodies.ped
    K = ped.shape[0] - 1
    ka = min(k, K)
    kb = max(ka - 1, 0)
    cx = x + chair.offset * math.cos(th)
    cy = y + chair.offset * math.sin(th)
    far = chair.lane_r + chair.half_w + chair.body_r
    tot = 0.0
    for j in range(ped.shape[1]):
        px, py = ped[ka, j, 0], ped[ka, j, 1]
        if not (np.isfinite(px) and np.isfinite(py)):
            continue
        vx, vy = 0.0, 0.0
        if ka > kb and np.isfinite(ped[kb, j, 0]):
            vx = (px - ped[kb, j, 0]) / chair.tau
            vy = (py - ped[kb, j, 1]) / chair.tau
        ex, ey = vx * chair.lane_s, vy * chair.lane_s
        if (min(px, px + ex) - far > cx or max(px, px + ex) + far < cx
                or min(py, py + ey) - far > cy or max(py, py + ey) + far < cy):
            continue
        dx, dy = cx - px, cy - py
        ll = ex * ex + ey * ey
        a = 0.0 if ll <= 0.0 else min(max((dx * ex + dy * ey) / ll, 0.0), 1.0)
        d = math.hypot(dx - a * ex, dy - a * ey) - chair.half_w - chair.body_r
        if d < chair.lane_r:
            tot += 1.0 - max(d, 0.0) / chair.lane_r
    return chair.lane_w * chair.tau * tot


@njit
def near_cost(x: float, y: float, th: float, k: int, chair: Chair, bodies: Bodies) -> float:
    """The personal-space cost of the chair at (x, y, th) at step k: ``near_w tau`` times
    the sum over people of ``max(0, 1 - g / near_r)``, g the clearance of their
    predicted body (centre at step k, no growth) from the footprint."""
    ped = bodies.ped
    ka = min(k, ped.shape[0] - 1)
    far = chair.reach + chair.body_r + chair.near_r  # reach: from C, the offset in it
    tot = 0.0
    for j in range(ped.shape[1]):
        px, py = ped[ka, j, 0], ped[ka, j, 1]
        if not (np.isfinite(px) and np.isfinite(py)):
            continue
        if abs(px - x) > far or abs(py - y) > far:
            continue
        g = body_gap(x, y, th, px, py, chair.half_l, chair.half_w, chair.offset) - chair.body_r
        if g < chair.near_r:
            tot += 1.0 - max(g, 0.0) / chair.near_r
    return chair.near_w * chair.tau * tot


@njit
def step_cost(x: float, y: float, th: float, k: int, chair: Chair, bodies: Bodies) -> float:
    """The cost [s] beyond the time of ending step k - 1 at (x, y, th): the lane cost and
    the personal-space cost, each only when weighted."""
    c = 0.0
    if chair.lane_w > 0.0:
        c += lane_cost(x, y, th, k, chair, bodies)
    if chair.near_w > 0.0:
        c += near_cost(x, y, th, k, chair, bodies)
    return c


@njit
def span(k: int, lat: Lattice) -> int:
    """Steps spanned by a successor of a depth-k state (``Lattice.hold``)."""
    if k < lat.hold_from or lat.hold <= 1:
        return 1
    return max(1, min(lat.hold, lat.max_depth - k))


@njit
def held_step(x: float, y: float, th: float, i0: int, di: int, w: float, k: int, hs: int,
              chair: Chair, bodies: Bodies, lat: Lattice, near: np.ndarray
              ) -> tuple[bool, float, float, float, int, float]:
    """``hs`` steps from speed index i0, changing it by ``di`` each step (within the
    lattice's bounds) at turn rate w: (no contact at any, end pose, end speed index,
    lane cost along them)."""
    v_top = max(abs(lat.v_lo), abs(lat.v_hi)) * lat.dv
    w_top = np.max(np.abs(lat.omegas))
    i, lane = i0, 0.0
    for s in range(hs):
        i = min(max(i + di, lat.v_lo), lat.v_hi)
        v = i * lat.dv
        if math.sqrt(v * v + chair.eps * chair.eps * w * w) > lat.vp_max + 1e-12:
            return False, x, y, th, i, lane
        m = near_people(x, y, k + s, v_top, w_top, chair, bodies, near)
        ok, x, y, th = step_free(x, y, th, v, w, k + s, chair, bodies, near, m)
        if not ok:
            return False, x, y, th, i, lane
        lane += step_cost(x, y, th, k + s + 1, chair, bodies)
    return True, x, y, th, i, lane


@njit
def time_to_go(d: float, v: float, v_h: float, a_h: float) -> float:
    """Least time [s] to cover d [m] from speed v at acceleration a_h up to speed v_h."""
    if d <= 0.0:
        return 0.0
    v = min(abs(v), v_h)
    t1 = (v_h - v) / a_h
    d1 = 0.5 * (v + v_h) * t1
    if d <= d1:
        return (-v + math.sqrt(v * v + 2.0 * a_h * d)) / a_h
    return t1 + (d - d1) / v_h


@njit
def _key(x: float, y: float, th: float, i: int, k: int, lat: Lattice) -> np.int64:
    ix = int(math.floor(x / lat.cell)) + 32768
    iy = int(math.floor(y / lat.cell)) + 32768
    it = int(math.floor((th + math.pi) / (2.0 * math.pi) * lat.n_theta)) % lat.n_theta
    nv = lat.v_hi - lat.v_lo + 1
    return np.int64(((((k * 65536) + ix) * 65536 + iy) * lat.n_theta + it) * nv + (i - lat.v_lo))


@njit
def _insert(table: np.ndarray, key: np.int64) -> bool:
    """Add key (open addressing); False when it was there."""
    mask = table.shape[0] - 1
    slot = ((int(key) * 0x5851F42D4C957F2D) >> 20) & mask
    while True:
        cur = table[slot]
        if cur == 0:
            table[slot] = key + 1
            return True
        if cur == key + 1:
            return False
        slot = (slot + 1) & mask


@njit
def _push(hf: np.ndarray, hn: np.ndarray, size: int, f: float, node: int) -> int:
    i = size
    hf[i], hn[i] = f, node
    while i > 0:
        p = (i - 1) // 2
        if hf[p] <= hf[i]:
            break
        hf[p], hf[i] = hf[i], hf[p]
        hn[p], hn[i] = hn[i], hn[p]
        i = p
    return size + 1


@njit
def _pop(hf: np.ndarray, hn: np.ndarray, size: int) -> tuple[int, int]:
    top = hn[0]
    size -= 1
    hf[0], hn[0] = hf[size], hn[size]
    i = 0
    while True:
        lft, best = 2 * i + 1, i
        if lft < size and hf[lft] < hf[best]:
            best = lft
        if lft + 1 < size and hf[lft + 1] < hf[best]:
            best = lft + 1
        if best == i:
            break
        hf[best], hf[i] = hf[i], hf[best]
        hn[best], hn[i] = hn[i], hn[best]
        i = best
    return top, size


@njit
def astar(x0: float, y0: float, th0: float, i0: int, bodies: Bodies, chair: Chair,
          lat: Lattice) -> tuple[int, int, int, float, np.ndarray, np.ndarray, np.ndarray]:
    """Fastest lattice trajectory to the goal disc (module docstring).

    Returns (outcome FOUND / EXHAUSTED / BUDGET, goal node (otherwise the deepest node
    made, the least f among those), nodes made, the largest f popped (with ``h_weight``
    1 a lower bound [s] on the lattice's fastest arrival), parent, speed index, turn-rate
    index per node); node 0 is the start. With ``lat.horizon_goal`` a state at
    ``max_depth`` is a goal state too.
    """
    cap = lat.max_nodes
    parent = np.full(cap, -1, np.int32)
    vidx = np.zeros(cap, np.int16)
    widx = np.full(cap, -1, np.int8)
    aidx = np.full(cap, -1, np.int8)  # the speed change into each node (``a_step``)
    depth = np.zeros(cap, np.int16)
    extra = np.zeros(cap)  # lane and personal-space cost [s] accumulated from the start
    px, py, pth = np.empty(cap), np.empty(cap), np.empty(cap)
    goal = np.zeros(cap, np.bool_)
    size = 1
    while size < 2 * cap:
        size *= 2
    table = np.zeros(size, np.int64)
    hf, hn = np.empty(cap), np.empty(cap, np.int32)
    near = np.empty(bodies.ped.shape[1], np.int64)
    near2 = np.empty(bodies.ped.shape[1], np.int64)
    v_top = max(abs(lat.v_lo), abs(lat.v_hi)) * lat.dv
    w_top = np.max(np.abs(lat.omegas))
    px[0], py[0], pth[0], vidx[0] = x0, y0, th0, i0
    _insert(table, _key(x0, y0, th0, i0, 0, lat))
    d0 = math.hypot(x0 - chair.goal_x, y0 - chair.goal_y) - chair.goal_r
    nh = _push(hf, hn, 0, lat.h_weight * time_to_go(d0, i0 * lat.dv, lat.v_h, lat.a_h), 0)
    goal[0] = d0 <= 0.0
    n = 1
    f_top = 0.0
    best, best_k, best_f = 0, 0, hf[0]
    while nh > 0:
        f_top = max(f_top, hf[0])
        node, nh = _pop(hf, hn, nh)
        if goal[node]:
            return (FOUND, node, n, f_top, parent[:n].copy(), vidx[:n].copy(),
                    widx[:n].copy())
        k = int(depth[node])
        if k >= lat.max_depth:
            continue
        hs = span(k, lat)
        k1 = k + hs
        n_near = near_people(px[node], py[node], k, v_top, w_top, chair, bodies, near)
        wb = lat.w0 if node == 0 else int(widx[node])
        ab = lat.a0 if node == 0 else int(aidx[node])
        for a in range(lat.dvi.shape[0]):
            i = int(vidx[node]) + int(lat.dvi[a])
            if hs == 1 and (i < lat.v_lo or i > lat.v_hi):
                continue
            if ab >= 0 and abs(a - ab) > lat.a_step:
                continue
            v = i * lat.dv
            for b in range(lat.omegas.shape[0]):
                if wb >= 0 and abs(b - wb) > lat.w_step:
                    continue
                w = lat.omegas[b]
                lane = 0.0
                if hs == 1:
                    if math.sqrt(v * v + chair.eps * chair.eps * w * w) > lat.vp_max + 1e-12:
                        continue
                    ok, x, y, th = step_free(px[node], py[node], pth[node], v, w, k, chair,
                                             bodies, near, n_near)
                    if ok:
                        lane = step_cost(x, y, th, k1, chair, bodies)
                else:
                    ok, x, y, th, i, lane = held_step(px[node], py[node], pth[node],
                                                      int(vidx[node]), int(lat.dvi[a]), w, k,
                                                      hs, chair, bodies, lat, near2)
                    v = i * lat.dv
                if not ok:
                    continue
                if not _insert(table, _key(x, y, th, i, k1, lat)):
                    continue
                if n >= cap:
                    return (BUDGET, best, n, f_top, parent[:n].copy(), vidx[:n].copy(),
                            widx[:n].copy())
                px[n], py[n], pth[n] = x, y, th
                parent[n], vidx[n], widx[n], depth[n] = node, i, b, k1
                aidx[n] = a
                extra[n] = extra[node] + lane
                d = math.hypot(x - chair.goal_x, y - chair.goal_y) - chair.goal_r
                goal[n] = d <= 0.0 or (lat.horizon_goal and k1 >= lat.max_depth)
                g = k1 * chair.tau + extra[n]
                # equal f: the deeper state first (1e-9 s per step, far below a step)
                f = g + lat.h_weight * time_to_go(d, v, lat.v_h, lat.a_h) - 1e-9 * k1
                if k1 > best_k or (k1 == best_k and f < best_f):
                    best, best_k, best_f = n, k1, f
                nh = _push(hf, hn, nh, f, n)
                n += 1
    return EXHAUSTED, best, n, f_top, parent[:n].copy(), vidx[:n].copy(), widx[:n].copy()


def commands(node: int, parent: np.ndarray, vidx: np.ndarray, widx: np.ndarray, dv: float,
             omegas: np.ndarray, lat: Lattice | None = None) -> np.ndarray:
    """The (v, w) commands (n, 2) [m/s, rad/s] from the start (node 0) to ``node``: the
    parent chain of a search's node arrays, each node's speed index times ``dv`` and its
    turn rate ``omegas[widx]``; with ``lat``'s holds (``Lattice.hold``) one per step, the
    speed ramping by a quantum a step from the parent's to the node's."""
    if lat is not None and lat.hold > 1:
        return _held_commands(node, parent, vidx, widx, omegas, lat)
    chain = []
    while node > 0:
        chain.append(node)
        node = int(parent[node])
    chain.reverse()
    return np.array([[vidx[c] * dv, omegas[widx[c]]] for c in chain]).reshape(-1, 2)


def _held_commands(node: int, parent: np.ndarray, vidx: np.ndarray, widx: np.ndarray,
                   omegas: np.ndarray, lat: Lattice) -> np.ndarray:
    """:func:`commands` of a lattice with holds: each node's span of steps."""
    chain = []
    while node > 0:
        chain.append(node)
        node = int(parent[node])
    chain.reverse()
    rows, k, prev = [], 0, int(vidx[0])
    for c in chain:
        hs, end = int(span(k, lat)), int(vidx[c])
        step = (end > prev) - (end < prev)
        for s in range(hs):
            i = prev + step * (s + 1)
            i = min(i, end) if step > 0 else max(i, end)
            rows.append([i * lat.dv, omegas[widx[c]]])
        k, prev = k + hs, end
    return np.array(rows, float).reshape(-1, 2)
