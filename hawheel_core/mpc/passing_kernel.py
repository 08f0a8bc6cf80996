"""Compiled side rows of the passing candidates (numba; the fast path of ``mpc.decide``).

One call builds a candidate's rows for all its threats, what ``passing.side_rows`` and
``passing.hard_moves`` do with ~40 small numpy calls per threat (the box's tangent
facing the guide, the footprint's swept support, the caps, the soft gaps), another
writes them into the QP (``passing.write_slot_rows``), and :func:`guide` re-anchors a
candidate's previous solution (``decide._Candidates.rows_of``). The loops repeat
numpy's own arithmetic element by element (OpenBLAS's fused gemv and gemm products,
einsum's and dot's plain sums, the C library's ``hypot``), so the rows equal the numpy
path's to the bit on this machine (``tests/mpc/test_passing_kernel.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types

from hawheel_core.jit import entry_point, njit
from hawheel_core.mpc.rows_kernel import (
    _cabs,
    _dot2,
    _fma,
    _maxf,
    _minf,
    _support,
    headings,
    positions,
)


class Threats(NamedTuple):
    """The threats of a step (K people in QP slots, V box vertices, N+1 steps)."""

    centre: np.ndarray
    """(K, N+1, 2) [m] predicted box centres."""
    offsets: np.ndarray
    """(K, V, 2) [m] box vertex offsets about the centre."""
    frame: np.ndarray
    """(K, 2) unit relative-motion frames ``e_l``."""
    growth: np.ndarray
    """(K, N+1) [m] the prediction's growth (zeros for a standing person)."""
    soft: np.ndarray
    """(K, N) [m] soft gaps of rows 1..N."""
    slot: np.ndarray
    """(K,) int64 their QP slots."""


class Guide(NamedTuple):
    """A candidate's linearisation point: P's plan and its heading intervals."""

    robot: np.ndarray
    """(N+1, 2) [m] P positions."""
    lo: np.ndarray
    """(N+1,) [rad] heading intervals' lower ends."""
    hi: np.ndarray
    """(N+1,) [rad] upper ends."""


class Chair(NamedTuple):
    """What the candidates of a step share."""

    corners: np.ndarray
    """(C, 2) [m] footprint corners about P."""
    reach: np.ndarray
    """(N+1,) [m] ``a_max (k tau)^2 / 2``."""
    xi0: np.ndarray
    """(2,) [m] P now."""
    fpar: np.ndarray
    """(5,): clearance [m], tau [s], eps [m], w_max [rad/s], theta0 [rad]."""


class SideRows(NamedTuple):
    """A candidate's rows (after the hard moves) of every threat."""

    h: np.ndarray
    """(K, N+1, 2) unit normals."""
    lim: np.ndarray
    """(K, N+1) [m] limits ``h' xi <= lim``."""
    soft: np.ndarray
    """(K, N) [m] soft tightening of rows 1..N."""


_f1, _f2, _f3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
_i1 = types.int64[::1]
THREATS_T = types.NamedTuple((_f3, _f3, _f2, _f2, _f2, _i1), Threats)
GUIDE_T = types.NamedTuple((_f2, _f1, _f1), Guide)
CHAIR_T = types.NamedTuple((_f2, _f1, _f1, _f1), Chair)
SIDEROWS_T = types.NamedTuple((_f3, _f2, _f2), SideRows)
SIDE_ROWS_SIG = types.void(THREATS_T, _i1, GUIDE_T, CHAIR_T, SIDEROWS_T)
WRITE_ROWS_SIG = types.void(_i1, SIDEROWS_T, CHAIR_T, _f1, _f1, types.int64, types.int64)
GUIDE_SIG = types.void(_f1, CHAIR_T, GUIDE_T)
PROXEMIC_SIG = types.float64(_f2, _f1, types.float64, _f3, types.float64, types.float64)
QP_COST_SIG = types.UniTuple(types.float64, 2)(_f1, _f1, _f1, _i1, _f1, types.float64)
INTERVALS_SIG = types.void(types.float64, _f2, types.float64, types.float64, types.float64,
                           _f1, _f1)


@njit(GUIDE_SIG, cache=True, error_model="numpy")
def guide(x, chair, out):
    """``out`` (:class:`Guide`) from a candidate's last solution ``x`` (its first 2N
    entries P's inputs), shifted one step (``workspace.shift_index``) and re-anchored at
    P now: ``xi0 + tau cumsum(u)`` and the headings' intervals
    (``footprint.predicted_headings``, ``heading_intervals``)."""
    n1 = out.robot.shape[0]
    N = n1 - 1
    tau, eps, w_max, theta0 = chair.fpar[1], chair.fpar[2], chair.fpar[3], chair.fpar[4]
    u = np.empty((N, 2))
    for i in range(N):
        j = min(i + 1, N - 1)
        u[i, 0], u[i, 1] = x[2 * j], x[2 * j + 1]
    out.robot[0, 0], out.robot[0, 1] = chair.xi0[0], chair.xi0[1]
    c0 = c1 = 0.0
    for i in range(N):
        c0 = c0 + u[i, 0] if i > 0 else u[i, 0]
        c1 = c1 + u[i, 1] if i > 0 else u[i, 1]
        out.robot[i + 1, 0] = chair.xi0[0] + tau * c0
        out.robot[i + 1, 1] = chair.xi0[1] + tau * c1
    headings(theta0, u, eps, tau, w_max, w_max * tau, out.lo, out.hi)


@njit(INTERVALS_SIG, cache=True, error_model="numpy")
def intervals(theta0, u, eps, tau, w_max, lo, hi):
    """The heading intervals ``lo, hi`` (N+1,) [rad] of P's inputs ``u`` (N, 2) [m/s] from
    ``theta0`` (``footprint.predicted_headings`` then ``heading_intervals`` with one
    step's largest turn ``w_max tau``; the same bits)."""
    headings(theta0, u, eps, tau, w_max, w_max * tau, lo, hi)


@njit(cache=True, error_model="numpy")
def _tangent_rows(th, k, side, g, clearance, h, lim):
    """Threat k's rows passed on ``side`` (``passing.side_rows``): ``h`` (N+1, 2),
    ``lim`` (N+1,) before the hard moves."""
    el0, el1 = th.frame[k, 0], th.frame[k, 1]
    en0, en1 = side * -el1, side * el0
    for i in range(h.shape[0]):
        c0, c1 = th.centre[k, i, 0], th.centre[k, i, 1]
        r0, r1 = g[i, 0] - c0, g[i, 1] - c1
        s = _dot2(r0, r1, el0, el1)
        d = _dot2(r0, r1, en0, en1)
        d = d if (d >= clearance or math.isnan(d)) else clearance  # np.maximum
        g0 = (c0 + s * el0) + d * en0
        g1 = (c1 + s * el1) + d * en1
        h0, h1 = c0 - g0, c1 - g1
        nr = math.hypot(h0, h1)
        h0, h1 = h0 / nr, h1 / nr
        near = np.inf
        for v in range(th.offsets.shape[1]):
            near = _minf(near, _fma(h1, th.offsets[k, v, 1], h0 * th.offsets[k, v, 0]))
        h[i, 0], h[i, 1] = h0, h1
        lim[i] = (h0 * c0 + h1 * c1) + near


@njit(SIDE_ROWS_SIG, cache=True, error_model="numpy")
def side_rows(th, sides, gd, chair, out):
    """The rows of every threat k passed on ``sides[k]`` (+1 / -1) about the guide ``gd``
    into ``out`` (:class:`SideRows`): ``passing.side_rows`` then ``passing.hard_moves``
    (the limits moved in by the footprint's support over the guide's heading intervals
    plus the growth, capped at P's step-0 clearance plus the reach)."""
    n1 = gd.robot.shape[0]
    clearance = chair.fpar[0]
    corners = chair.corners
    elo = np.empty((n1, 2))
    ehi = np.empty((n1, 2))
    rho = np.empty(corners.shape[0])
    for c in range(corners.shape[0]):
        rho[c] = _cabs(corners[c, 0], corners[c, 1])
    for i in range(n1):
        # numpy's exp(1j * x) (rows_kernel._footprint_frame)
        zi = _fma(0.0, 0.0, gd.lo[i])
        elo[i, 0], elo[i, 1] = math.cos(zi), math.sin(zi)
        zi = _fma(0.0, 0.0, gd.hi[i])
        ehi[i, 0], ehi[i, 1] = math.cos(zi), math.sin(zi)
    x0, x1 = chair.xi0[0], chair.xi0[1]
    for k in range(sides.shape[0]):
        h, lim = out.h[k], out.lim[k]
        _tangent_rows(th, k, float(sides[k]), gd.robot, clearance, h, lim)
        clear0 = _maxf(lim[0] - (h[0, 0] * x0 + h[0, 1] * x1), 0.0)
        for i in range(n1):
            sig = _maxf(_support(h[i], gd.lo[i], gd.hi[i], elo[i], ehi[i], corners, rho), 0.0)
            lim[i] = lim[i] - _minf(sig + th.growth[k, i], clear0 + chair.reach[i])
        for i in range(n1 - 1):
            out.soft[k, i] = th.soft[k, i]


@njit(WRITE_ROWS_SIG, cache=True, error_model="numpy")
def write_rows(slot, rows, chair, values, ubound, o_spos, o_e):
    """Rows i = 1..N of every threat into the QP's ``values`` / ``ubound`` at its slot
    (``passing.write_slot_rows``): ``tau h`` on u(t < i), ``-soft`` on s_pos, ``-1`` on
    e, the bound ``lim - soft - h' xi0``."""
    n1 = rows.lim.shape[1]
    N = n1 - 1
    tau, x0, x1 = chair.fpar[1], chair.xi0[0], chair.xi0[1]
    for k in range(slot.shape[0]):
        s = slot[k]
        base = s * N * (N + 1)
        for i in range(1, n1):
            hx, hy = rows.h[k, i, 0], rows.h[k, i, 1]
            off = base + i * (i - 1)
            vx, vy = tau * hx, tau * hy
            for t in range(i):
                values[off + 2 * t] = vx
                values[off + 2 * t + 1] = vy
            soft = rows.soft[k, i - 1]
            values[o_spos + s * N + i - 1] = -soft
            values[o_e + s * N + i - 1] = -1.0
            ubound[s * N + i - 1] = (rows.lim[k, i] - soft) - _dot2(hx, hy, x0, x1)


@njit(cache=True, error_model="numpy")
def _block_sum(a, lo, n):
    """``sum(a[lo:lo + n])`` for n <= 128 in numpy's order (8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = a[lo + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


def _split_level(inner):
    """numpy's pairwise split over ``inner`` (no recursion: numba's cache cannot load a
    recursive kernel): blocks of 128 summed by ``inner``'s halves beyond that."""

    def level(a, lo, n):
        if n <= 128:
            return _block_sum(a, lo, n)
        n2 = n // 2
        n2 -= n2 % 8
        return inner(a, lo, n2) + inner(a, lo + n2, n - n2)

    return njit(cache=True, error_model="numpy")(level)


_sum_256 = _split_level(_block_sum)
_sum_512 = _split_level(_sum_256)
_sum_1024 = _split_level(_sum_512)
_pairwise_sum = _split_level(_sum_1024)
#: Most elements :func:`proxemic_cost` sums in numpy's order (its pairwise tree is at
#: most four splits deep up to here).
MAX_SUM = 1928


@njit(PROXEMIC_SIG, cache=True, error_model="numpy")
def proxemic_cost(u, xi0, tau, centres, reach, personal):
    """``passing.proxemic_cost`` of the plan from P's inputs ``u`` (N, 2) [m/s] at
    ``xi0``: ``sum max(0, personal - gap)^2`` over steps 1..N and the people ``centres``
    (m, N+1, 2), gap = distance - ``reach`` [m]; m N <= ``MAX_SUM``."""
    N = u.shape[0]
    pred = np.empty((N + 1, 2))
    positions(u, xi0, tau, pred)
    m = centres.shape[0]
    val = np.empty(m * N)
    for j in range(m):
        for i in range(N):
            gap = math.hypot(pred[i + 1, 0] - centres[j, i + 1, 0],
                             pred[i + 1, 1] - centres[j, i + 1, 1]) - reach
            d = personal - gap
            d = d if (d >= 0.0 or math.isnan(d)) else 0.0  # np.maximum(d, 0)
            val[j * N + i] = d * d
    return _pairwise_sum(val, 0, m * N)


@njit(cache=True, error_model="numpy")
def _dot(x, y):
    """``x @ y`` of two vectors, summed in order."""
    dot = 0.0
    for i in range(x.shape[0]):
        dot += x[i] * y[i]
    return dot


@njit(QP_COST_SIG, cache=True, error_model="numpy")
def qp_cost(x, w, q, idx, s_p, s_a):
    """``decide.score``'s QP cost of the solution ``x`` with the true linear cost ``q``:
    ``w @ u + q_u @ u + (s_p sp) @ sp + (s_a sa) @ sa + q_e @ e + e @ e`` (``s_p`` (S,):
    the slots' position-slack prices; ``w = (u / 2) P_uu``, from numpy), plus ``q @ x``
    over the executed step's own slack when ``idx[5] >= 0``; ``idx`` = (2N, i_spos, S,
    i_sacc, i_e, i_sacc0). Returns (cost, max(0, e))."""
    n2, i_spos, S, i_sacc, i_e, i_sacc0 = idx[0], idx[1], idx[2], idx[3], idx[4], idx[5]
    u = x[:n2]
    sp = x[i_spos:i_spos + S]
    sa = x[i_sacc:i_e]
    e = x[i_e:]
    cost = _dot(w, u) + _dot(q[:n2], u)
    for j in range(S):
        cost += s_p[j] * sp[j] * sp[j]
    for j in range(sa.shape[0]):
        cost += s_a * sa[j] * sa[j]
    cost = cost + _dot(q[i_e:], e) + _dot(e, e)
    if i_sacc0 >= 0:
        cost += _dot(q[i_sacc0:i_sacc0 + 2], x[i_sacc0:i_sacc0 + 2])
    emax = 0.0
    for i in range(e.shape[0]):
        emax = e[i] if (e[i] > emax or math.isnan(e[i])) else emax
    return cost, emax


#: Compiled entries (``jit.entry_point``: no argument typing; for callers whose arrays
#: have exactly the signatures' types).
guide_entry = entry_point(guide)
intervals_entry = entry_point(intervals)
side_rows_entry = entry_point(side_rows)
write_rows_entry = entry_point(write_rows)
proxemic_cost_entry = entry_point(proxemic_cost)
qp_cost_entry = entry_point(qp_cost)
