"""Compiled position rows of one MPC step (numba; the fast path of ``footprint: rectangle``).

One call does, per active slot and horizon step, what ``constraints.halfplanes``,
``rows.footprint_rows`` and ``problem.QpStructure.set_position_rows`` do with ~150 small
numpy calls (thesis 4.4.1's edge choice and activation, the footprint support, the
tightening, the QP values ``tau h`` on u, ``-dl_soft`` on s_pos, ``-1`` on e and the
bound); the maths is in those functions' docstrings. The loops repeat numpy's own
arithmetic element by element (its complex product and modulus, OpenBLAS's gemv dot
products, the C library's ``cos``/``sin``), so the QP inputs equal the numpy path's
to the bit on this machine (``tests/mpc/test_rows_kernel.py``); without FMA the two
differ by rounding only.

The arithmetic matched: ``docs/internals.md`` (Compiled position rows).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import llvmlite.ir as llir
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from hawheel_core.jit import entry_point, njit

_INF = np.inf
_SINGULAR = 1e-9  # constraints._SINGULAR
_KIND_PED, _KIND_WALL = 0, 2  # rows.KIND_PED, KIND_WALL


class Points(NamedTuple):
    """The point obstacles (pedestrians, fixed obstacles) kept in a step, each a slot."""

    slot: np.ndarray
    """(k,) int64 slot of each."""
    pos: np.ndarray
    """(k, 2) [m] centres now."""
    vel: np.ndarray
    """(k, 2) [m/s] velocities."""
    offsets: np.ndarray
    """(k, V, 2) [m] box vertex offsets."""
    kind: np.ndarray
    """(k,) int64 slot kinds (``rows.KIND_*``)."""
    index: np.ndarray
    """(k,) int64 indices into the ``Obstacles`` arrays."""


class Walls(NamedTuple):
    """The wall pieces kept in a step, each a slot."""

    slot: np.ndarray
    """(w,) int64 slot of each."""
    vertices: np.ndarray
    """(w, V', 2) [m] polygon vertices."""
    centre: np.ndarray
    """(w, 2) [m] centroids."""
    source: np.ndarray
    """(w,) int64 index of the source wall."""


class Slots(NamedTuple):
    """Slot geometry of a step (S slots, V vertices, N+1 steps): ``constraints.SlotGeometry``
    and the slot kinds."""

    offsets: np.ndarray
    """(S, V, 2) [m] vertex offsets about the centre."""
    centre: np.ndarray
    """(S, N+1, 2) [m] predicted centres."""
    velocity: np.ndarray
    """(S, 2) [m/s]."""
    activation: np.ndarray
    """(S,) bool: the cone test applies (point obstacles)."""
    active: np.ndarray
    """(S,) bool: the slot is used."""
    kind: np.ndarray
    """(S,) int64 kinds (``rows.KIND_*``; -1 unused)."""


class Motion(NamedTuple):
    """P's prediction of a step (from the previous plan, shifted)."""

    robot: np.ndarray
    """(N+1, 2) [m] positions."""
    rvel: np.ndarray
    """(N+1, 2) [m/s] velocities."""
    xi0: np.ndarray
    """(2,) [m] P now."""
    u_sh: np.ndarray
    """(N, 2) [m/s] inputs."""


class Chair(NamedTuple):
    """What every step's rows share (``rows.RowsCache``)."""

    corners: np.ndarray
    """(C, 2) [m] footprint corners about P."""
    reach: np.ndarray
    """(N+1,) [m] ``a_max (k tau)^2 / 2``."""
    fpar: np.ndarray
    """(8,): cone_inflation, pass_bias, eps, tau, w_max, wall_margin, dl, grow."""


class RowsOut(NamedTuple):
    """The rows of every slot and step (S, N+1)."""

    h: np.ndarray
    """(S, N+1, 2) unit normals."""
    lim: np.ndarray
    """(S, N+1) [m] limits ``h' xi <= lim``."""
    inside: np.ndarray
    """(S, N+1) bool: P inside the polygon."""


class QpBlock(NamedTuple):
    """The QP's position block (``problem.QpStructure``) the rows are written into."""

    values: np.ndarray
    """(nnz,) entries of A in the structure's order (u first, s_pos, e)."""
    ubound: np.ndarray
    """(m,) upper bounds (the position rows first)."""



_f1, _f2, _f3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
_i1, _b1, _b2 = types.int64[::1], types.boolean[::1], types.boolean[:, ::1]
POINTS_T = types.NamedTuple((_i1, _f2, _f2, _f3, _i1, _i1), Points)
WALLS_T = types.NamedTuple((_i1, _f3, _f2, _i1), Walls)
SLOTS_T = types.NamedTuple((_f3, _f3, _f2, _b1, _b1, _i1), Slots)
MOTION_T = types.NamedTuple((_f2, _f2, _f1, _f2), Motion)
CHAIR_T = types.NamedTuple((_f2, _f1, _f1), Chair)
ROWSOUT_T = types.NamedTuple((_f3, _f2, _b2), RowsOut)
QPBLOCK_T = types.NamedUniTuple(_f1, 2, QpBlock)
#: Explicit signatures of the kernels the controller calls (compiled once, at import).
_ro2 = types.Array(types.float64, 2, "C", readonly=True)  # rows.unused_offsets (cached)
FILL_SLOTS_SIG = types.void(_f1, _f1, POINTS_T, WALLS_T, _ro2, SLOTS_T, _i1)
POSITION_ROWS_SIG = types.int64(SLOTS_T, MOTION_T, types.float64, CHAIR_T, types.boolean,
                                types.boolean, ROWSOUT_T, QPBLOCK_T, types.int64, types.int64)


@intrinsic
def _fma(typingctx, a, b, c):  # noqa: ARG001 - numba intrinsic signature
    """Fused multiply-add ``a b + c`` rounded once (LLVM ``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # noqa: ARG001
        fnty = llir.FunctionType(llir.DoubleType(), [llir.DoubleType()] * 3)
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True, error_model="numpy")
def _mul_re(ar, ai, br, bi):
    """Re(a b) as numpy computes it."""
    return _fma(ar, br, -(ai * bi))


@njit(cache=True, error_model="numpy")
def _mul_im(ar, ai, br, bi):
    """Im(a b) as numpy computes it."""
    return _fma(ar, bi, ai * br)


@njit(cache=True, error_model="numpy")
def _cabs(re, im):
    """|re + i im| as numpy computes it."""
    a, b = abs(re), abs(im)
    big = a if a > b else b
    small = b if b < a else a
    ratio = 0.0 if (big == 0.0 or small == _INF) else small / big
    return math.sqrt(_fma(ratio, ratio, 1.0)) * big


@njit(cache=True, error_model="numpy")
def _div_re(ar, ai, b):
    """Re(a / b) for a real b > 0 as numpy computes it (Smith's method)."""
    rat = 0.0 / b
    scl = 1.0 / (b + 0.0 * rat)
    return (ar + ai * rat) * scl


@njit(cache=True, error_model="numpy")
def _div_im(ar, ai, b):
    rat = 0.0 / b
    scl = 1.0 / (b + 0.0 * rat)
    return (ai - ar * rat) * scl


@njit(cache=True, error_model="numpy")
def _dot2(hx, hy, x0, x1):
    """h' x of a 2-vector as numpy's matmul (OpenBLAS gemv) computes it."""
    return _fma(hx, x0, hy * x1)


@njit(cache=True, error_model="numpy")
def _maxf(a, b):
    return a if a >= b else b


@njit(cache=True, error_model="numpy")
def _minf(a, b):
    return a if a <= b else b


@njit(cache=True, error_model="numpy")
def headings(theta0, u, eps, tau, w_max, first_turn, lo, hi):
    """Predicted headings' intervals ``lo, hi`` (N+1,) [rad] (``footprint.predicted_headings``
    then ``heading_intervals``); returns the headings (N+1,)."""
    n = u.shape[0]
    th = np.empty(n + 1)
    t = theta0
    th[0] = t
    for k in range(n):
        w = (-math.sin(t) * u[k, 0] + math.cos(t) * u[k, 1]) / eps
        t += tau * min(max(w, -w_max), w_max)
        th[k + 1] = t
    for k in range(n + 1):
        p = th[k - 1] if k > 0 else th[0]
        q = th[k + 1] if k < n else th[n]
        lo[k] = _minf(_minf(p, th[k]), q)
        hi[k] = _maxf(_maxf(p, th[k]), q)
    if n >= 1 and first_turn > 0.0:
        lo[1] = min(lo[1], th[0] - first_turn)
        hi[1] = max(hi[1], th[0] + first_turn)
    return th


@njit(cache=True, error_model="numpy")
def robot_prediction(u_prev, xi0, tau, robot, rvel, u_sh):
    """The previous inputs shifted one step (last repeated): ``u_sh`` (N, 2) =
    u_prev(1..N-1), u_prev(N-1); velocities ``rvel`` (N+1, 2) at steps 0..N; positions
    ``robot`` (N+1, 2) = ``xi0 + tau sum_{t<i} u_sh(t)`` (the controller's numpy
    prediction: a running sum, times tau, plus xi0)."""
    n = u_prev.shape[0]
    for i in range(n + 1):
        j = min(i + 1, n - 1)
        rvel[i, 0] = u_prev[j, 0]
        rvel[i, 1] = u_prev[j, 1]
        if i < n:
            u_sh[i, 0] = u_prev[j, 0]
            u_sh[i, 1] = u_prev[j, 1]
    positions(u_sh, xi0, tau, robot)


@njit(FILL_SLOTS_SIG, cache=True, error_model="numpy")
def fill_slots(xi0, steps, pts, walls, unused, out, sindex):
    """Slot geometry of one step (``slots._fill_slots`` after the obstacle selection;
    ``rows.fill_slots_numpy`` in numpy) written into ``out`` (:class:`Slots`) and
    ``sindex`` (S,). Unused slots: the square ``unused`` (V, 2) centred at ``xi0 + 1e4``.
    Point obstacle j (``pts``) goes to slot ``pts.slot[j]``: its offsets, centre
    ``pos[j] + steps[i] vel[j]`` at step i (constant velocity), cone test on. Wall piece
    j goes to slot ``walls.slot[j]``: offsets ``vertices[j] - centre[j]`` (the last
    vertex repeated up to V), centre ``centre[j]`` at every step, kind 2."""
    offsets, centre = out.offsets, out.centre
    S, V = offsets.shape[0], offsets.shape[1]
    n1 = centre.shape[1]
    fx, fy = xi0[0] + 1e4, xi0[1] + 1e4
    for s in range(S):
        for v in range(V):
            offsets[s, v, 0] = unused[v, 0]
            offsets[s, v, 1] = unused[v, 1]
        for i in range(n1):
            centre[s, i, 0] = fx
            centre[s, i, 1] = fy
        out.velocity[s, 0] = 0.0
        out.velocity[s, 1] = 0.0
        out.activation[s] = False
        out.active[s] = False
        out.kind[s] = -1
        sindex[s] = -1
    kp, kv = pts.pos, pts.vel
    for j in range(pts.slot.shape[0]):
        s = pts.slot[j]
        for v in range(V):
            offsets[s, v, 0] = pts.offsets[j, v, 0]
            offsets[s, v, 1] = pts.offsets[j, v, 1]
        for i in range(n1):
            centre[s, i, 0] = kp[j, 0] + steps[i] * kv[j, 0]
            centre[s, i, 1] = kp[j, 1] + steps[i] * kv[j, 1]
        out.velocity[s, 0] = kv[j, 0]
        out.velocity[s, 1] = kv[j, 1]
        out.activation[s] = True
        out.active[s] = True
        out.kind[s] = pts.kind[j]
        sindex[s] = pts.index[j]
    wv, wc = walls.vertices, walls.centre
    nw = wv.shape[1]
    for j in range(walls.slot.shape[0]):
        s = walls.slot[j]
        for v in range(V):
            u = v if v < nw else nw - 1
            offsets[s, v, 0] = wv[j, u, 0] - wc[j, 0]
            offsets[s, v, 1] = wv[j, u, 1] - wc[j, 1]
        for i in range(n1):
            centre[s, i, 0] = wc[j, 0]
            centre[s, i, 1] = wc[j, 1]
        out.active[s] = True
        out.kind[s] = _KIND_WALL
        sindex[s] = walls.source[j]


@njit(cache=True, error_model="numpy")
def select_walls(vertices, point, wall_range, max_walls):
    """Indices (<= max_walls,) of the wall pieces ``vertices`` (W, V, 2) within
    ``wall_range`` [m] of ``point`` (2,), nearest first, ties in index order: the numpy
    ``constraints.select_walls``. Distance to a piece: the least over its edges of
    ``|ap - t ab|``, ``t = clip(ap'ab / max(ab'ab, 1e-18), 0, 1)``, 0 inside a ccw piece
    of 3 or more vertices (on the left of every edge longer than ~3e-9 m); the 2-vector
    dot products as numpy's einsum computes them, ``x0 y0 + x1 y1``."""
    W, V = vertices.shape[0], vertices.shape[1]
    px, py = point[0], point[1]
    dist = np.empty(W)
    for w in range(W):
        best = np.inf
        inside = V >= 3
        for v in range(V):
            u = v + 1 if v + 1 < V else 0
            ax, ay = vertices[w, v, 0], vertices[w, v, 1]
            abx, aby = vertices[w, u, 0] - ax, vertices[w, u, 1] - ay
            apx, apy = px - ax, py - ay
            den = _maxf(abx * abx + aby * aby, 1e-18)
            t = (apx * abx + apy * aby) / den
            t = t if t > 0.0 else 0.0
            t = t if t < 1.0 else 1.0
            dx, dy = apx - t * abx, apy - t * aby
            d = math.sqrt(dx * dx + dy * dy)
            if v == 0 or d < best:
                best = d
            crs = abx * apy - aby * apx
            if not (crs >= 0.0 or den <= 1e-17):
                inside = False
        dist[w] = 0.0 if inside else best
    order = np.empty(W, np.int64)
    n = 0
    for w in range(W):  # stable insertion by distance
        if not dist[w] <= wall_range:
            continue
        k = n
        while k > 0 and dist[order[k - 1]] > dist[w]:
            order[k] = order[k - 1]
            k -= 1
        order[k] = w
        n += 1
    return order[:min(n, max_walls)].copy()


@njit(cache=True, error_model="numpy")
def positions(u, xi0, tau, out):
    """P positions ``out`` (N+1, 2) [m] under inputs ``u`` (N, 2) [m/s] from ``xi0``:
    ``xi0 + tau sum_{t<i} u(t)``, as numpy's ``cumsum``, ``*= tau``, ``+= xi0``."""
    out[0, 0], out[0, 1] = xi0[0], xi0[1]
    sx, sy = 0.0, 0.0
    for i in range(u.shape[0]):
        sx = u[i, 0] if i == 0 else sx + u[i, 0]
        sy = u[i, 1] if i == 0 else sy + u[i, 1]
        out[i + 1, 0] = sx * tau + xi0[0]
        out[i + 1, 1] = sy * tau + xi0[1]


@njit(cache=True, error_model="numpy")
def solution_parts(x, active, i_spos, i_sacc, i_e, s_pos, s_acc, l1):
    """Slacks of a solution ``x``: ``s_pos`` clipped to [0, 1], ``s_acc`` and ``l1`` at
    least 0 (written in place); returns the largest l1 and s_pos over the ``active``
    slots and the largest s_acc."""
    S = s_pos.shape[0]
    l1_max, sp_max = -np.inf, -np.inf
    for j in range(S):
        v = x[i_spos + j]
        v = v if v >= 0.0 else 0.0
        s_pos[j] = v if v <= 1.0 else 1.0
        v = x[i_e + j]
        l1[j] = v if v >= 0.0 else 0.0
        a = 1.0 if active[j] else 0.0
        l1_max = max(l1_max, l1[j] * a)
        sp_max = max(sp_max, s_pos[j] * a)
    sa_max = -np.inf
    for j in range(s_acc.shape[0]):
        v = x[i_sacc + j]
        s_acc[j] = v if v >= 0.0 else 0.0
        sa_max = max(sa_max, s_acc[j])
    return l1_max, sp_max, sa_max


@njit(cache=True, error_model="numpy")
def _footprint_frame(theta0, u_sh, corners, fpar, lo, hi, elo, ehi, rho):
    """The footprint's heading intervals ``lo, hi`` (N+1,), ``e^{i lo}``, ``e^{i hi}``
    (N+1, 2) and the corner radii ``rho`` (C,)."""
    eps, tau, w_max = fpar[2], fpar[3], fpar[4]
    headings(theta0, u_sh, eps, tau, w_max, w_max * tau, lo, hi)
    for c in range(corners.shape[0]):
        rho[c] = _cabs(corners[c, 0], corners[c, 1])
    for i in range(lo.shape[0]):
        # numpy's exp(1j * x): Im(1j x) = fma(0, 0, x) (x + 0: -0 becomes +0), Re = +-0
        zi = _fma(0.0, 0.0, lo[i])
        elo[i, 0], elo[i, 1] = math.cos(zi), math.sin(zi)
        zi = _fma(0.0, 0.0, hi[i])
        ehi[i, 0], ehi[i, 1] = math.cos(zi), math.sin(zi)


@njit(cache=True, error_model="numpy")
def _edge_normals(offsets, s, on, o2, kk):
    """Slot s's edge normals ``on`` = -1j (o2 - o) / |.| (V, 2), next vertices ``o2`` and
    ``kk`` = n' o (inf for a degenerate edge)."""
    V = offsets.shape[1]
    for v in range(V):
        w = v + 1 if v + 1 < V else 0
        o2[v, 0], o2[v, 1] = offsets[s, w, 0], offsets[s, w, 1]
        dx = o2[v, 0] - offsets[s, v, 0]
        dy = o2[v, 1] - offsets[s, v, 1]
        nr = _mul_re(-0.0, -1.0, dx, dy)
        ni = _mul_im(-0.0, -1.0, dx, dy)
        nrm = _cabs(nr, ni)
        valid = nrm > 1e-12
        den = nrm if valid else 1.0
        on[v, 0], on[v, 1] = _div_re(nr, ni, den), _div_im(nr, ni, den)
        kk[v] = _mul_re(on[v, 0], on[v, 1], offsets[s, v, 0], -offsets[s, v, 1]) \
            if valid else _INF


@njit(cache=True, error_model="numpy")
def _facing_edge(on, kk, dcr, dci):
    """(the edge of largest signed distance to P's offset ``dc``, P inside the polygon)."""
    e = 0
    best = -_INF
    for v in range(on.shape[0]):
        sd = _mul_re(on[v, 0], on[v, 1], dcr, -dci) - kk[v]
        if v == 0 or sd > best:
            best = sd
            e = v
    return e, best <= 0.0


@njit(cache=True, error_model="numpy")
def _cone_row(offsets, o2, s, e, c, r, d, vrel, ci, keep):
    """Thesis 4.4.1's alternative row when the relative velocity ``vrel`` points outside
    the cone from P (offset ``d`` = P - centre ``c``, P at ``r``) over edge e's ends
    (inflated by ``ci``) and the slot needs no edge row (``keep``): the nearest end's
    direction, through the polygon's support (``ci > 0``) or that end. Returns (used,
    h, lim)."""
    cr, cim = c
    rr, ri = r
    dr, di = d
    vrr, vri = vrel
    e1r, e1i = offsets[s, e, 0], offsets[s, e, 1]
    e2r, e2i = o2[e, 0], o2[e, 1]
    v1r, v1i = e1r - dr, e1i - di
    v2r, v2i = e2r - dr, e2i - di
    n1_ = _cabs(v1r, v1i)
    n2_ = _cabs(v2r, v2i)
    if ci > 0.0:
        m1 = _maxf(_cabs(e1r, e1i), 1e-12)
        m2 = _maxf(_cabs(e2r, e2i), 1e-12)
        t1r, t1i = _mul_re(ci, 0.0, e1r, e1i), _mul_im(ci, 0.0, e1r, e1i)
        t2r, t2i = _mul_re(ci, 0.0, e2r, e2i), _mul_im(ci, 0.0, e2r, e2i)
        w1r, w1i = v1r + _div_re(t1r, t1i, m1), v1i + _div_im(t1r, t1i, m1)
        w2r, w2i = v2r + _div_re(t2r, t2i, m2), v2i + _div_im(t2r, t2i, m2)
        a_n1, a_n2 = _cabs(w1r, w1i), _cabs(w2r, w2i)
    else:
        w1r, w1i, w2r, w2i = v1r, v1i, v2r, v2i
        a_n1, a_n2 = n1_, n2_
    det = _mul_im(w1r, -w1i, w2r, w2i)
    singular = abs(det) <= _SINGULAR * a_n1 * a_n2
    a1 = _mul_im(vrr, -vri, w2r, w2i) * det
    a2 = _mul_im(w1r, -w1i, vrr, vri) * det
    danger = singular or (a1 > 0.0 and a2 > 0.0)
    keep = danger or keep
    near1 = n1_ <= n2_
    pmr, pmi = (v1r, v1i) if near1 else (v2r, v2i)
    pn = n1_ if near1 else n2_
    if keep or not pn > 1e-12:
        return False, 0.0, 0.0, 0.0
    hur, hui = _div_re(pmr, pmi, pn), _div_im(pmr, pmi, pn)
    if ci > 0.0:
        sup = _INF
        for v in range(offsets.shape[1]):
            x = _mul_re(hur, hui, offsets[s, v, 0], -offsets[s, v, 1])
            if x < sup:
                sup = x
        return True, hur, hui, _mul_re(hur, hui, cr, -cim) + sup
    return True, hur, hui, _mul_re(hur, hui, pmr + rr, -(pmi + ri))


@njit(cache=True, error_model="numpy")
def _wall_row(offsets, o2, s, r, d):
    """A wall's row through its point nearest to P (offset ``d``, P at ``r``), normal
    from that point towards P; returns (used, h, lim), unused when the point is P."""
    rr, ri = r
    dr, di = d
    bestq = _INF
    qnr, qni = 0.0, 0.0
    for v in range(offsets.shape[1]):
        ar_, ai_ = offsets[s, v, 0] - dr, offsets[s, v, 1] - di
        br_, bi_ = o2[v, 0] - dr, o2[v, 1] - di
        abr, abi = br_ - ar_, bi_ - ai_
        abab = _mul_re(abr, abi, abr, -abi)
        den = _maxf(abab, 1e-18)
        t = -_mul_re(ar_, ai_, abr, -abi) / den
        t = t if t > 0.0 else 0.0
        t = t if t < 1.0 else 1.0
        qr = ar_ + _mul_re(t, 0.0, abr, abi)
        qi = ai_ + _mul_im(t, 0.0, abr, abi)
        cand = _cabs(qr, qi) if abab > 1e-18 else _INF
        if v == 0 or cand < bestq:
            bestq = cand
            qnr, qni = qr, qi
    qa = _cabs(qnr, qni)
    if not qa > 1e-9:
        return False, 0.0, 0.0, 0.0
    hqr, hqi = _div_re(qnr, qni, qa), _div_im(qnr, qni, qa)
    return True, hqr, hqi, _mul_re(hqr, hqi, qnr + rr, -(qni + ri))


@njit(cache=True, error_model="numpy")
def _slot_rows(sl, s, mo, fpar, nearest_walls, on, o2, kk, out):
    """Slot s's row at every step (edge choice, cone test, walls' nearest point) into
    ``out``; returns whether P is inside its polygon at step 0."""
    ci, pb = fpar[0], fpar[1]
    # pass_bias * (-1j) as Python computes it: (pb * -0.0 - 0.0 * -1.0, pb * -1.0 + 0.0 * -0.0)
    pbr = pb * -0.0 - 0.0 * -1.0
    pbi = pb * -1.0 + 0.0 * -0.0
    act_s = sl.activation[s]
    walls_s = nearest_walls and not act_s
    vsr = sl.velocity[s, 0]
    vsi = sl.velocity[s, 1]
    inside0 = False
    for i in range(sl.centre.shape[1]):
        cr, cim = sl.centre[s, i, 0], sl.centre[s, i, 1]
        rr, ri = mo.robot[i, 0], mo.robot[i, 1]
        dr, di = rr - cr, ri - cim
        if pb > 0.0:
            ad = _maxf(_cabs(dr, di), 1e-12)
            lr, li = _div_re(-dr, -di, ad), _div_im(-dr, -di, ad)
            if act_s:
                br, bi = _mul_re(pbr, pbi, lr, li), _mul_im(pbr, pbi, lr, li)
            else:
                br, bi = 0.0, 0.0
            dcr, dci = dr + br, di + bi
        else:
            dcr, dci = dr, di
        e, inside = _facing_edge(on, kk, dcr, dci)
        ner, nei = on[e, 0], on[e, 1]
        hr, hi_ = -ner, -nei
        lim = -(_mul_re(ner, nei, cr, -cim) + kk[e])
        vrel = (mo.rvel[i, 0] - vsr, mo.rvel[i, 1] - vsi)
        used, h0, h1, l2 = _cone_row(sl.offsets, o2, s, e, (cr, cim), (rr, ri), (dr, di),
                                     vrel, ci, (not act_s) or inside)
        if used:
            hr, hi_, lim = h0, h1, l2
        if walls_s and not inside:
            used, h0, h1, l2 = _wall_row(sl.offsets, o2, s, (rr, ri), (dr, di))
            if used:
                hr, hi_, lim = h0, h1, l2
        sgn = -1.0 if (_mul_re(hr, hi_, rr, -ri) > lim and not inside) else 1.0
        out.h[s, i, 0] = _mul_re(sgn, 0.0, hr, hi_)
        out.h[s, i, 1] = _mul_im(sgn, 0.0, hr, hi_)
        out.lim[s, i] = sgn * lim
        out.inside[s, i] = inside
        if i == 0:
            inside0 = inside
    return inside0


@njit(cache=True, error_model="numpy")
def _support(h, lo, hi, elo, ehi, corners, rho):
    """The footprint's support along ``-h`` (2,) over the heading interval [lo, hi]
    (``footprint.support`` for one row): the corners' extreme along it, or a corner's
    radius where the interval sweeps it past the normal."""
    hcr, hci = h[0], -h[1]
    span = hi - lo >= np.pi
    best = -_INF
    for c in range(corners.shape[0]):
        fr, fi = corners[c, 0], corners[c, 1]
        er, ei = elo[0], elo[1]
        tr, ti = _mul_re(er, ei, fr, fi), _mul_im(er, ei, fr, fi)
        zlr, zli = _mul_re(hcr, hci, tr, ti), _mul_im(hcr, hci, tr, ti)
        er, ei = ehi[0], ehi[1]
        tr, ti = _mul_re(er, ei, fr, fi), _mul_im(er, ei, fr, fi)
        zhr, zhi = _mul_re(hcr, hci, tr, ti), _mul_im(hcr, hci, tr, ti)
        peak = span or (zli <= 0.0 and zhi >= 0.0 and (zlr > 0.0 or zhr > 0.0))
        val = rho[c] if peak else _maxf(zlr, zhr)
        if c == 0 or val > best:
            best = val
    return best


@njit(cache=True, error_model="numpy")
def _lane_rows(sl, s, mo, out, sigma, lo, hi, elo, ehi, corners, rho, lane):
    """Slot s's lane lines (``footprint.lane_rows`` for one slot): rows (and their
    supports ``sigma``) the footprint crosses more than the line parallel to the
    relative velocity through the polygon's extreme point on P's side; ``lane`` (N+1,)
    marks them."""
    half = 0.0
    for c in range(corners.shape[0]):
        half = _maxf(half, abs(corners[c, 1])) if c > 0 else abs(corners[c, 1])
    hv = np.empty(2)
    for i in range(out.lim.shape[1]):
        lane[i] = False
        if out.inside[s, i]:
            continue
        px, py = mo.robot[i, 0], mo.robot[i, 1]
        cx, cy = sl.centre[s, i, 0], sl.centre[s, i, 1]
        vx = mo.rvel[i, 0] - sl.velocity[s, 0]
        vy = mo.rvel[i, 1] - sl.velocity[s, 1]
        nr = math.sqrt(vx * vx + vy * vy)
        if not nr > 1e-6:
            continue
        sg = 1.0 if vx * (py - cy) - vy * (px - cx) >= 0.0 else -1.0
        hx = (sg * vy) / nr
        hy = -(sg * vx) / nr
        near = _INF
        for v in range(sl.offsets.shape[1]):
            near = _minf(near, hx * sl.offsets[s, v, 0] + hy * sl.offsets[s, v, 1])
        ll = (hx * cx + hy * cy) + near
        if i < 2:
            hv[0], hv[1] = hx, hy
            sup = _maxf(_support(hv, lo[i], hi[i], elo[i], ehi[i], corners, rho), 0.0)
        else:
            sup = half
        crossed = out.lim[s, i] - (out.h[s, i, 0] * px + out.h[s, i, 1] * py) - sigma[i]
        if ll - (hx * px + hy * py) - sup > crossed:
            out.h[s, i, 0], out.h[s, i, 1] = hx, hy
            out.lim[s, i] = ll
            sigma[i] = sup
            lane[i] = True


@njit(cache=True, error_model="numpy")
def _qp_entries(s, out, sigma, xi0, dlb, tau, qp, o_spos, o_e):
    """Slot s's QP entries of rows i = 1..N: ``tau h`` on u(t < i), ``-soft`` on s_pos,
    ``-1`` on e, the bound ``lim - soft - h' xi0``."""
    n1 = out.lim.shape[1]
    N = n1 - 1
    base = s * N * (N + 1)
    values, ubound = qp.values, qp.ubound
    for i in range(1, n1):
        hx, hy = out.h[s, i, 0], out.h[s, i, 1]
        soft = _maxf(dlb - sigma[i], 0.0)
        off = base + i * (i - 1)
        vx, vy = tau * hx, tau * hy
        for t in range(i):
            values[off + 2 * t] = vx
            values[off + 2 * t + 1] = vy
        values[o_spos + s * N + i - 1] = -soft
        values[o_e + s * N + i - 1] = -1.0
        ubound[s * N + i - 1] = out.lim[s, i] - soft - _dot2(hx, hy, xi0[0], xi0[1])


@njit(cache=True, error_model="numpy")
def _unused_entries(s, N, qp, o_spos, o_e):
    """An unused slot's QP entries: zeros and infinite bounds."""
    base = s * N * (N + 1)
    for j in range(N * (N + 1)):
        qp.values[base + j] = 0.0
    for i in range(N):
        qp.values[o_spos + s * N + i] = 0.0
        qp.values[o_e + s * N + i] = 0.0
        qp.ubound[s * N + i] = _INF


@njit(POSITION_ROWS_SIG, cache=True, error_model="numpy")
def position_rows(sl, mo, theta0, chair, nearest_walls, lanes, out, qp, o_spos, o_e):
    """Rows of every active slot (``sl``, :class:`Slots`) and step for P's prediction
    ``mo`` (:class:`Motion`) at heading ``theta0``, written into ``out``
    (:class:`RowsOut`) and the QP's ``qp`` (:class:`QpBlock`: entries of
    ``QpStructure``'s position block; s_pos at ``o_spos``, e at ``o_e``).

    ``chair``: the footprint (:class:`Chair`); ``lanes``: point obstacles' rows the
    footprint crosses become lane lines (``footprint.lane_rows``), each capped at P's
    clearance to its own line. Inactive slots' ``out`` rows are left as they are
    (unspecified), their QP entries zero with an infinite bound. Returns the number of
    active slots with P inside their polygon at step 0."""
    S, V = sl.offsets.shape[0], sl.offsets.shape[1]
    n1 = sl.centre.shape[1]
    N = n1 - 1
    fpar, corners = chair.fpar, chair.corners
    tau, wall_margin, dl, grow = fpar[3], fpar[5], fpar[6], fpar[7]
    lo = np.empty(n1)
    hi = np.empty(n1)
    elo = np.empty((n1, 2))
    ehi = np.empty((n1, 2))
    rho = np.empty(corners.shape[0])
    _footprint_frame(theta0, mo.u_sh, corners, fpar, lo, hi, elo, ehi, rho)
    on = np.empty((V, 2))
    o2 = np.empty((V, 2))
    kk = np.empty(V)
    sigma = np.empty(n1)
    lane = np.zeros(n1, dtype=np.bool_)
    xi0 = mo.xi0
    n_inside = 0
    for s in range(S):
        if not sl.active[s]:
            _unused_entries(s, N, qp, o_spos, o_e)
            continue
        _edge_normals(sl.offsets, s, on, o2, kk)
        if _slot_rows(sl, s, mo, fpar, nearest_walls, on, o2, kk, out):
            n_inside += 1
        wall = sl.kind[s] == _KIND_WALL
        for i in range(n1):  # the footprint's support along each row's normal
            sig = _maxf(_support(out.h[s, i], lo[i], hi[i], elo[i], ehi[i], corners, rho), 0.0)
            if wall and wall_margin > 0.0:
                sig = _maxf(sig, wall_margin)
            sigma[i] = sig
        if lanes and not wall:
            _lane_rows(sl, s, mo, out, sigma, lo, hi, elo, ehi, corners, rho, lane)
        # Hard move: walls capped at P's step-0 clearance; pedestrians and fixed
        # obstacles at that clearance plus a_max (k tau)^2 / 2 (a lane line: P's
        # clearance to it moved back to the obstacle's place now).
        cap = _maxf(out.lim[s, 0] - _dot2(out.h[s, 0, 0], out.h[s, 0, 1], xi0[0], xi0[1]), 0.0)
        for i in range(n1):
            if wall:
                out.lim[s, i] = out.lim[s, i] - _minf(_maxf(sigma[i], 0.0), cap)
            elif lanes and lane[i]:
                hx, hy = out.h[s, i, 0], out.h[s, i, 1]
                own = (out.lim[s, i] - (hx * (sl.centre[s, i, 0] - sl.centre[s, 0, 0])
                                        + hy * (sl.centre[s, i, 1] - sl.centre[s, 0, 1]))
                       - (hx * xi0[0] + hy * xi0[1]))
                out.lim[s, i] = out.lim[s, i] - _minf(sigma[i], _maxf(own, 0.0) + chair.reach[i])
            else:
                out.lim[s, i] = out.lim[s, i] - _minf(sigma[i], cap + chair.reach[i])
        dlb = dl - grow if sl.kind[s] == _KIND_PED else dl
        _qp_entries(s, out, sigma, xi0, dlb, tau, qp, o_spos, o_e)
    return n_inside


#: Compiled entries of :func:`fill_slots` and :func:`position_rows` (``jit.entry_point``:
#: no argument typing; for callers whose arrays have exactly the signatures' types).
fill_slots_entry = entry_point(fill_slots)
position_rows_entry = entry_point(position_rows)
