"""Compiled (numba) kernels of the dual active-set QP backend (``mpc.activeset``).

The loops of the method in ``mpc.activeset`` on preallocated arrays, passed as three
named tuples grouped by lifetime: :class:`Factor` (``P = L L'``, per setup),
:class:`Rows` (``A`` in CSR, ``q``, ``l``, ``u``: per update) and :class:`Work` (the
working set ``G_W = Q R``, per solve; ``mpc.qrupdate``). :func:`seed` (equalities, then
the warm rows, dependent ones left out, negative multipliers dropped by
:func:`_drop_choice`); :func:`iterate` (Goldfarb-Idnani steps, the entering row the
violated one farthest from x in x-space), resumable after ``stop_at`` steps so that the caller
reads the clock between chunks without changing the arithmetic. No BLAS, ``fastmath``
or ``parallel``: the same inputs give bitwise the same answer. Explicit signatures
compile each kernel once into numba's disk cache. Status codes: :data:`K_SOLVED`,
:data:`K_INFEASIBLE`, :data:`K_MAX_ITER`, :data:`K_PAUSED`, :data:`K_ERROR`. Details:
``docs/internals.md`` (Active-set kernels).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types

from hawheel_core.jit import F1, F2, I1, INNER, entry_point, njit
from hawheel_core.mpc.qrupdate import (
    append,
    downdate,
    inv_gram,
    orth,
    qr_delete,
    solve_upper,
    solve_upper_t,
)

K_SOLVED = 0
K_INFEASIBLE = 1
K_MAX_ITER = 2
K_PAUSED = 3
K_ERROR = 4

PIVOT = 1e-8  # relative |g_perp| below which a seed row counts as dependent

# istate slots
I_K, I_NEQ, I_ITERS, I_P, I_HAVE_P, I_STATUS, I_ORTH, I_LIVE = 0, 1, 2, 3, 4, 5, 6, 7
# fstate slots
F_SP, F_UP, F_DD, F_THR, F_SIGN, F_NZ = 0, 1, 2, 3, 4, 5
# rows of the work array (5, n)
W_D, W_DPERP, W_W, W_R, W_T = 0, 1, 2, 3, 4
# rows of the row buffer (3, m): masked lower/upper bounds, 1/|a_i| (< 0: unknown)
B_LB, B_UB, B_NINV = 0, 1, 2




class Factor(NamedTuple):
    """The Cholesky factor of ``P = L L'`` (n, n), set once per setup."""

    Linv: np.ndarray
    """``L^-1`` (lower triangular)."""
    LinvT: np.ndarray
    """``L^-T`` (upper triangular)."""
    x0_map: np.ndarray
    """``-P^-1``: the unconstrained minimiser is ``x0_map @ q``."""
    TLinvT: np.ndarray
    """Row g: ``(L^-1 T[g, :]')'``, the y-space normal of the running sum ``t_g`` of
    :class:`Rows`'s chains (``t = T x``; ``LinvT``'s row g where g is in no chain)."""
    lrows: np.ndarray
    """(n + 1 + nnz,) int64: the non-zero columns of each row of ``Linv``, ascending
    (:func:`pattern`); the loops over ``L^-1`` skip its exact zeros (P's x and y
    components and its slack columns are decoupled: ~1/6 of the triangle is non-zero)."""
    lcols: np.ndarray
    """The non-zero columns of each row of ``LinvT`` (:func:`pattern`)."""
    trows: np.ndarray
    """The non-zero columns of each row of ``TLinvT`` (:func:`pattern`)."""


def pattern(M: np.ndarray) -> np.ndarray:
    """The non-zero columns of each row of ``M`` (r, c) in one int64 array: row i's are
    ``out[out[i]:out[i + 1]]``, ascending (``out[:r + 1]`` the offsets)."""
    rows, cols = np.nonzero(M)
    ptr = len(M) + 1 + np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=len(M)))])
    return np.ascontiguousarray(np.concatenate([ptr, cols]), dtype=np.int64)


def factor(Linv: np.ndarray, LinvT: np.ndarray, x0_map: np.ndarray, TLinvT: np.ndarray
           ) -> Factor:
    """:class:`Factor` with its patterns. Skipping an exact zero leaves every sum as it
    was (a sum started at +0 is never -0, so adding +-0 changes nothing): the same bits
    as the dense loops. ``update_diagonal`` keeps the patterns (a separable column's
    diagonal stays non-zero)."""
    return Factor(Linv, LinvT, x0_map, TLinvT, pattern(Linv), pattern(LinvT), pattern(TLinvT))


class Rows(NamedTuple):
    """The QP's rows and cost: CSR pattern per setup, values per update."""

    indptr: np.ndarray
    """(m + 1,) int64 CSR row pointers of ``A``."""
    indices: np.ndarray
    """(nnz,) int64 column indices."""
    data: np.ndarray
    """(nnz,) values of ``A``."""
    q: np.ndarray
    """(n,) linear cost."""
    l: np.ndarray  # noqa: E741 - the QP's name
    """(m,) lower bounds (-inf: none)."""
    u: np.ndarray
    """(m,) upper bounds (inf: none)."""
    prev: np.ndarray
    """(n,) int64 column chains, per setup: ``t_c = x_c + t_prev[c]`` (``prev[c] < c``;
    -1: ``t_c = x_c``), the running sums a row may be evaluated through."""
    mv_indptr: np.ndarray
    """(m + 1,) int64 where row i of ``A`` over ``[x; t]`` starts: ``2 indptr[i] + i``
    (:func:`product_form`)."""
    mv_end: np.ndarray
    """(m,) int64 where it ends."""
    mv_indices: np.ndarray
    """(nnz,) int64 columns over ``[x; t]``: c < n is ``x_c``, n + c is ``t_c``."""
    mv_data: np.ndarray
    """(nnz,) its values: a row as it stands, or through the sums where that is shorter
    (``a_c - a_next(c)`` on ``t_c``: a row of running sums has a few entries)."""
    mv_seen: np.ndarray
    """(nnz,) ``data`` as the form was last written (NaN: never; per row, rows whose
    values did not change are not rewritten)."""
    pk_col: np.ndarray
    """(m, 4) int64: row i's form over ``[x; t]`` in four slots when it has at most four
    entries (padding: coefficient 0 on ``Work.xt``'s zero slot 2n); ``pk_col[i, 0] < 0``:
    longer, read ``mv_*``. :func:`_farthest` reads it without a loop per row, summing
    ``(s0 + s1) + (s2 + s3)`` as the loop over ``mv_*`` does (the same bits)."""
    pk_dat: np.ndarray
    """(m, 4) its coefficients."""


class Work(NamedTuple):
    """A solve's state, preallocated per setup and rewritten by every solve."""

    QT: np.ndarray
    """(n, n): rows 0..k-1 hold Q' of the working set's ``G_W = Q R``."""
    R: np.ndarray
    """(n, n): leading k x k upper triangular."""
    lam: np.ndarray
    """(n + 1,) multipliers of the working rows."""
    rows: np.ndarray
    """(n + 1,) int64 row index of each working row."""
    sign: np.ndarray
    """(n + 1,) +1: lower bound, -1: upper bound."""
    x: np.ndarray
    """(n,) the primal iterate."""
    rowbuf: np.ndarray
    """(3, m): masked lower / upper bounds, 1/|a_i| (< 0: unknown) (``B_*``)."""
    work: np.ndarray
    """(5, n): d, d_perp, w, r, scratch (``W_*``)."""
    istate: np.ndarray
    """(8,) int64 (``I_*``): k, equalities, iterations, entering row, status, ..."""
    fstate: np.ndarray
    """(8,) float (``F_*``): entering row's slack, multiplier, |d|^2, threshold, ..."""
    xt: np.ndarray
    """(2n + 1,): ``[x; t; 0]``, the iterate, its running sums (``Rows.prev``) and a zero
    (``Rows.pk_col``'s padding)."""
    live: np.ndarray
    """(m,) int64: the rows with a finite bound, in order (``istate[I_LIVE]`` of them):
    the only ones that can be violated."""


# Explicit signatures (C-contiguous float64 / int64 arrays): compiled once, at import,
# and no extra specialisations (e.g. for a literal 0 argument).
# helpers are only called from the kernels (jit.INNER: no Python/C entry points)
_F1, _F2, _I1, _INNER = F1, F2, I1, INNER
_f1, _f2, _i1 = types.float64[::1], types.float64[:, ::1], types.int64[::1]
FACTOR_T = types.NamedTuple((_f2, _f2, _f2, _f2, _i1, _i1, _i1), Factor)
_i2 = types.int64[:, ::1]
ROWS_T = types.NamedTuple((_i1, _i1, _f1, _f1, _f1, _f1, _i1, _i1, _i1, _i1, _f1, _f1, _i2, _f2),
                         Rows)
WORK_T = types.NamedTuple((_f2, _f2, _f1, _i1, _f1, _f1, _f2, _f2, _i1, _f1, _f1, _i1),
                         Work)
_i8, _f8, _b1 = types.int64, types.float64, types.boolean
_sig = {
    "_normal": types.void(_f1, ROWS_T, FACTOR_T, _i8, _f8),
    "product_form": _i8(ROWS_T),
    "_drop_choice": f"i8({_F2}, i8, {_F1}, i8, i8, f8, {_F1})",
    "_argmin_from": f"Tuple((i8, f8))({_F1}, i8, i8)",
    "_seed_candidates": types.Tuple((_i8, _i8))(ROWS_T, _f1, _b1, _i1, _f1),
    "_seed_append": types.Tuple((_i8, _i8))(ROWS_T, FACTOR_T, WORK_T, _i1, _f1, _i8, _i8,
                                            _f1, _f1),
    "_seed_drop": _i8(WORK_T, _i8, _i8, _f1, _f8),
    "_seed_x": _f8(ROWS_T, FACTOR_T, WORK_T, _i8, _f1),
    "seed": _i8(ROWS_T, FACTOR_T, _f1, _b1, _f8, WORK_T),
    "_step_x": f"void({_F1}, {_F2}, {_I1}, {_F1}, f8, {_F1})",
    "_sums": types.void(ROWS_T, WORK_T),
    "_row_ninv": f"f8({_F1}, {_I1}, {_F1}, i8)",
    "_farthest": types.Tuple((_i8, _f8, _i8, _f8))(ROWS_T, FACTOR_T, WORK_T),
    "_entering": _i8(ROWS_T, FACTOR_T, WORK_T, _f8),
    "_ratio_test": types.Tuple((_i8, _f8))(_f1, _f1, _i8, _i8),
    "_full_step": _i8(FACTOR_T, WORK_T, _i8, _f8, _f8),
    "_partial_step": _i8(ROWS_T, FACTOR_T, WORK_T, _i8, _i8, _f8, _f8, _f8),
    "_step": _i8(ROWS_T, FACTOR_T, WORK_T, _i8, _i8),
    "iterate": _i8(ROWS_T, FACTOR_T, _f8, _i8, _i8, WORK_T),
    "duals": f"{_F1}({_I1}, {_F1}, {_F1}, i8, i8)",
}


@njit(_sig["_normal"], **_INNER)
def _normal(out, qp, fac, row, sgn):
    """out = sgn L^-1 a_row (y-space normal of a signed row), from the row's form over
    ``[x; t]`` (:func:`product_form`)."""
    LinvT, TLinvT, lcols, trows = fac.LinvT, fac.TLinvT, fac.lcols, fac.trows
    n = LinvT.shape[0]
    for i in range(n):
        out[i] = 0.0
    for t in range(qp.mv_indptr[row], qp.mv_end[row]):
        a = sgn * qp.mv_data[t]
        if a != 0.0:
            j = qp.mv_indices[t]
            if j < n:
                for e in range(lcols[j], lcols[j + 1]):  # (L^-T)[j, :]'s non-zeros
                    i = lcols[e]
                    out[i] += a * LinvT[j, i]
            else:
                g = j - n
                for e in range(trows[g], trows[g + 1]):
                    i = trows[e]
                    out[i] += a * TLinvT[g, i]


@njit(_sig["product_form"], cache=True, error_model="numpy")
def product_form(qp):
    """Write ``A``'s rows over ``[x; t]`` into ``qp.mv_*`` (``t`` the running sums of
    ``qp.prev``): a row as it stands, or, where that has fewer entries, with
    ``x_c = t_c - t_prev[c]``, i.e. ``a_c - a_next(c)`` on ``t_c`` (exact zeros left out:
    a row over the sums of a chain has one entry per chain). Row i lives in
    ``[mv_indptr[i], mv_end[i])`` (room for 2 nnz_i + 1: it is written over the sums
    before it is judged); a row whose values equal ``mv_seen`` (the last call's) is
    left as it is. Returns the entries."""
    indptr, indices, data, prev = qp.indptr, qp.indices, qp.data, qp.prev
    optr, oend, oind, odat, seen = qp.mv_indptr, qp.mv_end, qp.mv_indices, qp.mv_data, qp.mv_seen
    pcol, pdat = qp.pk_col, qp.pk_dat
    n = prev.shape[0]
    m = indptr.shape[0] - 1
    if pcol.shape[0] != m or pcol.shape[1] != 4 or pdat.shape[0] != m or pdat.shape[1] != 4:
        raise ValueError("product_form: pk_col / pk_dat must be (m, 4)")
    for i in range(m + 1):
        if optr[i] != 2 * indptr[i] + i:
            raise ValueError("product_form: mv_indptr must be 2 indptr[i] + i")
    if oind.shape[0] < optr[m] or odat.shape[0] < optr[m] or seen.shape[0] < indptr[m]:
        raise ValueError("product_form: mv_indices / mv_data need 2 nnz(A) + m entries")
    nxt = np.full(n, -1, dtype=np.int64)
    for c in range(n):
        if prev[c] >= 0:
            nxt[prev[c]] = c
    dense = np.zeros(n)
    mark = np.full(n, -1, dtype=np.int64)  # mark[c] == i: column c is in row i
    total = 0
    for i in range(m):
        a, b = indptr[i], indptr[i + 1]
        same = True
        for t in range(a, b):
            if data[t] != seen[t]:  # NaN (the initial mv_seen) never equals
                same = False
                break
        if same:
            total += oend[i] - optr[i]
            continue
        chained = False
        for t in range(a, b):
            c = indices[t]
            v = data[t]
            seen[t] = v
            dense[c] = v
            mark[c] = i
            chained |= prev[c] >= 0 or nxt[c] >= 0
        out = optr[i]
        o = out
        if chained:  # over the sums: a_c - a_next(c) on t_c, -a_c on t_prev(c) if absent
            for t in range(a, b):
                c = indices[t]
                nc, pc = nxt[c], prev[c]
                v = dense[c]
                if pc < 0 and nc < 0:
                    oind[o] = c
                else:
                    if pc >= 0 and mark[pc] != i:
                        oind[o] = n + pc
                        odat[o] = -v
                        o += 1
                    if nc >= 0 and mark[nc] == i:
                        v -= dense[nc]
                    oind[o] = n + c
                odat[o] = v
                o += v != 0.0
        if not chained or o - out >= b - a:  # as it stands
            o = out
            for t in range(a, b):
                oind[o] = indices[t]
                odat[o] = data[t]
                o += 1
        oend[i] = o
        total += o - out
        if o - out <= 4:  # the four-slot copy (padding: 0 on the zero slot 2n)
            for r in range(4):
                pcol[i, r] = oind[out + r] if out + r < o else 2 * n
                pdat[i, r] = odat[out + r] if out + r < o else 0.0
        else:
            pcol[i, 0] = -1
    return total


@njit(_sig["_drop_choice"], **_INNER)
def _drop_choice(M, k, lam, n_eq, j, tol, worst):
    """Which seed row to drop while the seed's multipliers are not all >= 0.

    Dropping row c of an equality-constrained working set changes the other
    multipliers to ``lam - lam_c M[:, c] / M[c, c]`` (``M = (G'G)^-1``), so every
    inequality row is tried at once: a row whose removal leaves all others
    non-negative (the most negative such), else the negative row leaving the least
    negative minimum; ``j`` (the most negative) when nothing is better. A single wrong
    row in the seed (a face of the speed polygon left behind by a turn) then leaves
    alone instead of dragging its neighbours out with it.
    """
    for c in range(n_eq, k):
        if not M[c, c] > 0.0:
            return j
    for c in range(n_eq, k):
        f = lam[c] / M[c, c]
        wv = np.inf
        for a in range(n_eq, k):
            v = 0.0 if a == c else lam[a] - M[a, c] * f
            if v < wv:
                wv = v
        worst[c] = wv
    best_ok = -1
    for c in range(n_eq, k):
        if worst[c] >= -tol and (best_ok < 0 or lam[c] < lam[best_ok]):
            best_ok = c
    if best_ok >= 0:
        return best_ok
    best = -1
    for c in range(n_eq, k):
        if lam[c] < -tol and (best < 0 or worst[c] > worst[best]):
            best = c
    if best >= 0 and worst[best] > worst[j]:
        return best
    return j


@njit(_sig["_argmin_from"], **_INNER)
def _argmin_from(v, a, b):
    """(first index of the minimum of v[a:b], the minimum)."""
    j = a
    for c in range(a + 1, b):
        if v[c] < v[j]:
            j = c
    return j, v[j]


@njit(_sig["_seed_candidates"], **_INNER)
def _seed_candidates(qp, warm_y, use_warm, cand, csgn):
    """The seed's candidate rows ``cand`` and signs ``csgn``: equalities, then (with
    ``use_warm``) the warm rows by decreasing |y| (stable), at most n; returns (count,
    equalities)."""
    l, u = qp.l, qp.u
    m = l.shape[0]
    nc = 0
    for i in range(m):
        if l[i] == u[i]:
            cand[nc] = i
            csgn[nc] = 1.0
            nc += 1
    n_eq_c = nc
    if use_warm:
        idx = np.empty(m, dtype=np.int64)
        nw = 0
        for i in range(m):
            if abs(warm_y[i]) > 1e-9:
                idx[nw] = i
                nw += 1
        # stable insertion sort by decreasing |y| (a few dozen rows; np.argsort would
        # add seconds of compilation)
        key = np.empty(nw)
        for t in range(nw):
            kt = abs(warm_y[idx[t]])
            it = idx[t]
            c = t
            while c > 0 and key[c - 1] < kt:
                key[c] = key[c - 1]
                idx[c] = idx[c - 1]
                c -= 1
            key[c] = kt
            idx[c] = it
        for t in range(nw):
            i = idx[t]
            s = 1.0 if warm_y[i] < 0.0 else -1.0
            bnd = l[i] if s > 0.0 else u[i]
            if math.isfinite(bnd) and l[i] != u[i]:
                cand[nc] = i
                csgn[nc] = s
                nc += 1
    return nc, n_eq_c


@njit(_sig["_seed_append"], **_INNER)
def _seed_append(qp, fac, ws, cand, csgn, nc, n_eq_c, xu, rhs):
    """Append the candidates to the factorisation, leaving out dependent ones, with each
    row's right-hand side ``rhs`` (``b_i - a_i' x_unc``); returns (k, equalities), k < 0
    for a dependent equality."""
    indptr, indices, data = qp.indptr, qp.indices, qp.data
    QT, R = ws.QT, ws.R
    d = ws.work[W_D]
    dperp = ws.work[W_DPERP]
    w = ws.work[W_W]
    tmp = ws.work[W_T]
    n = fac.LinvT.shape[0]
    k = 0
    n_eq = 0
    rmax = 1.0
    for t in range(nc):
        i = cand[t]
        s = csgn[t]
        _normal(d, qp, fac, i, s)
        dd = 0.0
        for c in range(n):
            dd += d[c] * d[c]
        nz = orth(QT, k, d, dd, dperp, w, tmp)
        rho = math.sqrt(nz)
        if not rho > PIVOT * max(rmax, rho):
            if t < n_eq_c:
                return -1, n_eq
            continue
        if rho > rmax:
            rmax = rho
        append(QT, R, k, w, dperp, nz)
        ws.rows[k] = i
        ws.sign[k] = s
        ai = 0.0
        for tt in range(indptr[i], indptr[i + 1]):
            ai += data[tt] * xu[indices[tt]]
        rhs[k] = (qp.l[i] - ai) if s > 0.0 else (-qp.u[i] + ai)
        k += 1
        if t < n_eq_c:
            n_eq += 1
    return k, n_eq


@njit(_sig["_seed_drop"], **_INNER)
def _seed_drop(ws, k, n_eq, rhs, tol):
    """Multipliers ``R'R lam = rhs``; rows leave until the inequality ones are >= -tol
    (choice and multipliers from ``M = (G'G)^-1``, downdated per drop; then solved
    again); returns the rows left."""
    R, lam, rows, sign = ws.R, ws.lam, ws.rows, ws.sign
    w = ws.work[W_W]
    tmp = ws.work[W_T]
    n = R.shape[0]
    M = np.empty((n, n))
    worst = np.empty(n)
    while k > 0:
        solve_upper_t(R, k, rhs, tmp)
        solve_upper(R, k, tmp, lam)
        if k == n_eq or _argmin_from(lam, n_eq, k)[1] >= -tol:
            break
        inv_gram(R, k, M)
        while k > n_eq:
            j, lj = _argmin_from(lam, n_eq, k)
            if lj >= -tol:
                break
            j = _drop_choice(M, k, lam, n_eq, j, tol, worst)
            downdate(M, k, lam, j)
            qr_delete(ws.QT, R, k, j, w, False)
            for c in range(j, k - 1):
                rows[c] = rows[c + 1]
                sign[c] = sign[c + 1]
                rhs[c] = rhs[c + 1]
            k -= 1
    return k


@njit(_sig["_seed_x"], **_INNER)
def _seed_x(qp, fac, ws, k, xu):
    """``x = x_unc + L^-T Q R lam`` and the bounds masked by the working set; returns
    ``|x|_inf``."""
    QT, R, lam, x = ws.QT, ws.R, ws.lam, ws.x
    tmp = ws.work[W_T]
    lbm = ws.rowbuf[B_LB]
    ubm = ws.rowbuf[B_UB]
    LinvT = fac.LinvT
    n = LinvT.shape[0]
    m = qp.l.shape[0]
    for i in range(n):
        tmp[i] = 0.0
    for c in range(k):
        s = 0.0
        for b in range(c, k):
            s += R[c, b] * lam[b]
        for i in range(n):
            tmp[i] += s * QT[c, i]
    lcols = fac.lcols
    xmax = 0.0
    for i in range(n):
        s = xu[i]
        for e in range(lcols[i], lcols[i + 1]):  # (L^-T)[i, :]'s non-zeros, ascending
            s += LinvT[i, lcols[e]] * tmp[lcols[e]]
        x[i] = s
        if abs(s) > xmax:
            xmax = abs(s)
    for i in range(m):
        lbm[i] = qp.l[i]
        ubm[i] = qp.u[i]
    for c in range(k):
        if ws.sign[c] > 0.0:
            lbm[ws.rows[c]] = -np.inf
        else:
            ubm[ws.rows[c]] = np.inf
    return xmax


@njit(_sig["seed"], cache=True, error_model="numpy")
def seed(qp, fac, warm_y, use_warm, tol, ws):
    """Phase 0: factorised, dual-feasible working set and its x (see the docstring).

    Sets ``ws.istate`` (k, n_eq, iters = 0, no entering row, status) and
    ``ws.fstate[F_THR]``; returns the status (:data:`K_PAUSED`: go on with
    :func:`iterate`, or :data:`K_ERROR`).
    """
    n = fac.LinvT.shape[0]
    m = qp.l.shape[0]
    ist = ws.istate
    ninv = ws.rowbuf[B_NINV]
    if ws.xt.shape[0] != 2 * n + 1:
        raise ValueError("seed: Work.xt must have 2n + 1 entries")
    # x_unc = x0_map @ q
    xu = np.empty(n)
    for i in range(n):
        s = 0.0
        for c in range(n):
            s += fac.x0_map[i, c] * qp.q[c]
        xu[i] = s
    n_live = 0
    for i in range(m):
        ninv[i] = -1.0  # not computed yet
        if qp.l[i] > -np.inf or qp.u[i] < np.inf:
            ws.live[n_live] = i
            n_live += 1
    ist[I_LIVE] = n_live
    cand = np.empty(m, dtype=np.int64)
    csgn = np.empty(m)
    nc, n_eq_c = _seed_candidates(qp, warm_y, use_warm, cand, csgn)
    if nc > n:  # more rows than variables: the equalities and the first ones
        nc = n
    rhs = np.empty(n)
    k, n_eq = _seed_append(qp, fac, ws, cand, csgn, nc, n_eq_c, xu, rhs)
    if k < 0:
        ist[I_STATUS] = K_ERROR
        return K_ERROR
    k = _seed_drop(ws, k, n_eq, rhs, tol)
    xmax = _seed_x(qp, fac, ws, k, xu)
    ist[I_K] = k
    ist[I_NEQ] = n_eq
    ist[I_ITERS] = 0
    ist[I_HAVE_P] = 0
    ist[I_STATUS] = K_PAUSED
    ist[I_ORTH] = 0
    ws.fstate[F_THR] = tol * (1.0 + xmax)
    return K_PAUSED


@njit(_sig["_step_x"], **_INNER)
def _step_x(x, Linv, lrows, v, t, z):
    """x += t L^-T v, as z = sum_c v_c (L^-1)[c, :] over the non-zeros of each row
    (``lrows``); each z[i] adds rows c >= i in order."""
    n = x.shape[0]
    for i in range(n):
        z[i] = 0.0
    for c in range(n):
        vc = v[c]
        for e in range(lrows[c], lrows[c + 1]):
            i = lrows[e]
            z[i] += vc * Linv[c, i]
    for i in range(n):
        x[i] += t * z[i]


@njit(_sig["_sums"], **_INNER)
def _sums(qp, ws):
    """``ws.xt = [x; t]``: the iterate and its running sums (``qp.prev``)."""
    x, xt, prev = ws.x, ws.xt, qp.prev
    n = x.shape[0]
    for c in range(n):
        xc = x[c]
        xt[c] = xc
        pc = prev[c]
        xt[n + c] = xc + xt[n + pc] if pc >= 0 else xc
    xt[2 * n] = 0.0


@njit(_sig["_row_ninv"], **_INNER)
def _row_ninv(ninv, indptr, data, i):
    """1 / max(|a_i|, 1e-12) (x-space norm of row i), cached in ninv (negative: not
    computed)."""
    v = ninv[i]
    if v >= 0.0:
        return v
    s = 0.0
    for t in range(indptr[i], indptr[i + 1]):
        s += data[t] * data[t]
    v = 1.0 / max(math.sqrt(s), 1e-12)
    ninv[i] = v
    return v


@njit(_sig["_farthest"], **_INNER)
def _farthest(qp, fac, ws):
    """(the violated row farthest from x in x-space, i.e. the largest violation over
    ``|a_i|``, its violation, the most violated row, its violation): flat indices over
    [lower sides, upper sides], first index on ties (numpy's argmax); -1 and -inf when
    no row is violated."""
    indptr, data = qp.indptr, qp.data
    optr, oend, oind, odat = qp.mv_indptr, qp.mv_end, qp.mv_indices, qp.mv_data
    pcol, pdat = qp.pk_col, qp.pk_dat
    lbm = ws.rowbuf[B_LB]
    ubm = ws.rowbuf[B_UB]
    ninv = ws.rowbuf[B_NINV]
    xt, live = ws.xt, ws.live
    m = lbm.shape[0]
    bw0 = bw1 = bv0 = bv1 = -np.inf
    vw0 = vw1 = -np.inf
    pw0 = pw1 = pv0 = pv1 = -1
    _sums(qp, ws)
    for e in range(ws.istate[I_LIVE]):  # a row without a finite bound is never violated
        i = live[e]
        lo = lbm[i]
        hi = ubm[i]
        if lo == -np.inf and hi == np.inf:  # its bound in the working set: not violated
            continue
        # (A x)_i over [x; t], four partial sums (long rows: no single chain)
        if pcol[i, 0] >= 0:  # at most four entries: one per sum, padded with +0
            s0 = 0.0 + pdat[i, 0] * xt[pcol[i, 0]]
            s1 = 0.0 + pdat[i, 1] * xt[pcol[i, 1]]
            s2 = 0.0 + pdat[i, 2] * xt[pcol[i, 2]]
            s3 = 0.0 + pdat[i, 3] * xt[pcol[i, 3]]
        else:
            t = optr[i]
            t1 = oend[i]
            s0 = s1 = s2 = s3 = 0.0
            while t + 4 <= t1:
                s0 += odat[t] * xt[oind[t]]
                s1 += odat[t + 1] * xt[oind[t + 1]]
                s2 += odat[t + 2] * xt[oind[t + 2]]
                s3 += odat[t + 3] * xt[oind[t + 3]]
                t += 4
            while t < t1:
                s0 += odat[t] * xt[oind[t]]
                t += 1
        axi = (s0 + s1) + (s2 + s3)
        v0 = lo - axi
        v1 = axi - hi
        # Only a violated row can enter: the most violated one is asked for only when it
        # is violated, so rows within their bounds are left out of both maxima.
        if v0 > 0.0 or v1 > 0.0:
            if v0 > bv0:
                bv0 = v0
                pv0 = i
            if v1 > bv1:
                bv1 = v1
                pv1 = i
            g = _row_ninv(ninv, indptr, data, i)
            if v0 > 0.0 and v0 * g > bw0:
                bw0 = v0 * g
                vw0 = v0
                pw0 = i
            if v1 > 0.0 and v1 * g > bw1:
                bw1 = v1 * g
                vw1 = v1
                pw1 = i
    if pw0 >= 0 and (pw1 < 0 or bw0 >= bw1):
        pf, vpf = pw0, vw0
    elif pw1 >= 0:
        pf, vpf = pw1 + m, vw1
    else:
        pf, vpf = -1, -np.inf
    if bv0 >= bv1:
        return pf, vpf, pv0, bv0
    return pf, vpf, pv1 + m, bv1


@njit(_sig["_entering"], **_INNER)
def _entering(qp, fac, ws, tol):
    """Choose the entering row: ``ws.istate[I_P]``, its sign, slack, multiplier and
    ``|d|^2`` in ``ws.fstate``, ``d`` its y-space normal. The farthest violated row (in
    x-space: nearly parallel rows of a person's neighbouring steps then enter and leave
    far less often than by the y-space distance ``|L^-1 a_i|``); the
    most violated one when that is within the threshold, which is then renewed for the
    current ``|x|_inf``. Returns :data:`K_SOLVED` when no row is violated beyond it,
    else :data:`K_PAUSED`."""
    fst = ws.fstate
    m = qp.l.shape[0]
    pf, vpf, pm, vpm = _farthest(qp, fac, ws)
    if pf < 0 or vpf <= fst[F_THR]:
        pf, vpf = pm, vpm
        x = ws.x
        xmax = 0.0
        for i in range(x.shape[0]):
            if abs(x[i]) > xmax:
                xmax = abs(x[i])
        fst[F_THR] = tol * (1.0 + xmax)
        if vpf <= fst[F_THR]:
            return K_SOLVED
    if pf < m:
        p = pf
        sp_ = 1.0
    else:
        p = pf - m
        sp_ = -1.0
    d = ws.work[W_D]
    _normal(d, qp, fac, p, sp_)
    dd = 0.0
    for i in range(d.shape[0]):
        dd += d[i] * d[i]
    ws.istate[I_P] = p
    ws.istate[I_HAVE_P] = 1
    fst[F_SP] = -vpf
    fst[F_UP] = 0.0
    fst[F_DD] = dd
    fst[F_SIGN] = sp_
    return K_PAUSED


@njit(_sig["_ratio_test"], **_INNER)
def _ratio_test(lam, r, n_eq, k):
    """(the blocking row, its step ``t2 = min_{r_j > 0} lam_j / r_j``) over the
    inequality rows; (-1, inf) when none blocks."""
    jd = -1
    t2 = np.inf
    for j in range(n_eq, k):
        rj = r[j]
        ratio = lam[j] / rj if rj > 1e-12 else np.inf
        if ratio < t2:
            t2 = ratio
            jd = j
    return jd, t2


@njit(_sig["_full_step"], **_INNER)
def _full_step(fac, ws, k, t1, nz):
    """Full step ``t1``: the entering row joins the working set; returns the new k."""
    p = ws.istate[I_P]
    sp_ = ws.fstate[F_SIGN]
    lam, r = ws.lam, ws.work[W_R]
    dperp = ws.work[W_DPERP]
    _step_x(ws.x, fac.Linv, fac.lrows, dperp, t1, ws.work[W_T])
    for c in range(k):
        lam[c] -= t1 * r[c]
    lam[k] = ws.fstate[F_UP] + t1
    append(ws.QT, ws.R, k, ws.work[W_W], dperp, nz)
    ws.rows[k] = p
    ws.sign[k] = sp_
    if sp_ > 0.0:
        ws.rowbuf[B_LB, p] = -np.inf
    else:
        ws.rowbuf[B_UB, p] = np.inf
    ws.istate[I_HAVE_P] = 0
    return k + 1


@njit(_sig["_partial_step"], **_INNER)
def _partial_step(qp, fac, ws, k, jd, t1, t2, nz):
    """Partial step ``t2``: the blocking row ``jd`` leaves and the same row goes on
    entering (``w`` rotated along, ``d_perp`` gains d's component along the direction
    that left: no new orthogonalisation); returns the new k."""
    lam, rows, sign, QT = ws.lam, ws.rows, ws.sign, ws.QT
    r, w, dperp = ws.work[W_R], ws.work[W_W], ws.work[W_DPERP]
    ist, fst = ws.istate, ws.fstate
    n = dperp.shape[0]
    s_p = fst[F_SP]
    up = fst[F_UP]
    if t1 < np.inf:
        _step_x(ws.x, fac.Linv, fac.lrows, dperp, t2, ws.work[W_T])
        s_p += t2 * nz
    for c in range(k):
        lam[c] -= t2 * r[c]
    up += t2
    rj = rows[jd]
    if sign[jd] > 0.0:
        ws.rowbuf[B_LB, rj] = qp.l[rj]
    else:
        ws.rowbuf[B_UB, rj] = qp.u[rj]
    for c in range(jd, k - 1):
        rows[c] = rows[c + 1]
        sign[c] = sign[c + 1]
        lam[c] = lam[c + 1]
    qr_delete(QT, ws.R, k, jd, w, True)
    k -= 1
    wl = w[k]
    nz = 0.0
    for i in range(n):
        dperp[i] += wl * QT[k, i]
        nz += dperp[i] * dperp[i]
    fst[F_NZ] = nz
    ist[I_ORTH] = 1
    fst[F_SP] = s_p
    fst[F_UP] = up
    return k


@njit(_sig["_step"], **_INNER)
def _step(qp, fac, ws, k, n_eq):
    """One Goldfarb-Idnani step for the entering row: ``t1 = -s_p / |d_perp|^2``,
    ``t2`` from the ratio test, the smaller one taken; returns the new k, or -1 when
    no step exists (infeasible)."""
    ist, fst = ws.istate, ws.fstate
    d, dperp, w, r = ws.work[W_D], ws.work[W_DPERP], ws.work[W_W], ws.work[W_R]
    n = d.shape[0]
    dd = fst[F_DD]
    if ist[I_ORTH]:  # w, dperp kept up to date through the last delete
        nz = fst[F_NZ]
        ist[I_ORTH] = 0
    else:
        nz = orth(ws.QT, k, d, dd, dperp, w, ws.work[W_T])
    if k:
        solve_upper(ws.R, k, w, r)
    t1 = -fst[F_SP] / nz if (nz > 1e-20 * max(1.0, dd) and k < n) else np.inf
    jd, t2 = _ratio_test(ws.lam, r, n_eq, k)
    if t1 == np.inf and t2 == np.inf:
        return -1
    if t1 <= t2:
        return _full_step(fac, ws, k, t1, nz)
    return _partial_step(qp, fac, ws, k, jd, t1, t2, nz)


@njit(_sig["iterate"], cache=True, error_model="numpy")
def iterate(qp, fac, tol, max_iter, stop_at, ws):
    """Dual active-set iterations from :func:`seed`'s state, at most up to ``stop_at``
    add/drop steps in total; returns the status (:data:`K_PAUSED` when stopped)."""
    ist = ws.istate
    k = ist[I_K]
    n_eq = ist[I_NEQ]
    iters = ist[I_ITERS]
    status = K_PAUSED
    while True:
        if ist[I_HAVE_P] == 0 and _entering(qp, fac, ws, tol) == K_SOLVED:
            status = K_SOLVED
            break
        if iters >= stop_at:
            status = K_PAUSED
            break
        iters += 1
        if iters > max_iter:
            iters = max_iter
            status = K_MAX_ITER
            break
        k_next = _step(qp, fac, ws, k, n_eq)
        if k_next < 0:
            status = K_INFEASIBLE
            break
        k = k_next
    ist[I_K] = k
    ist[I_ITERS] = iters
    ist[I_STATUS] = status
    return status


@njit(_sig["duals"], cache=True, error_model="numpy")
def duals(rows, sign, lam, k, m):
    """y (m,): y[rows] = -sign lam (OSQP's sign convention)."""
    y = np.zeros(m)
    for c in range(k):
        y[rows[c]] = -sign[c] * lam[c]
    return y


#: Compiled entries of :func:`seed`, :func:`iterate`, :func:`duals` (``jit.entry_point``;
#: the backend's arrays have exactly their signatures' types).
seed_entry = entry_point(seed)
product_form_entry = entry_point(product_form)
iterate_entry = entry_point(iterate)
duals_entry = entry_point(duals)
