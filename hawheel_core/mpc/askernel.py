"""Compiled (numba) kernels of the dual active-set QP backend (``mpc.activeset``).

The loops of the method in ``mpc.activeset`` on preallocated arrays: ``A`` in CSR,
y-space normals ``g_i = L^-1 a_i``; the working set factorised as ``G_W = Q R``
(``mpc.qrupdate``: append by one Gram-Schmidt pass, delete by Givens rotations);
:func:`seed` (equalities, then the warm rows, dependent ones left out, negative
multipliers dropped by :func:`_drop_choice`); :func:`iterate` (Goldfarb-Idnani steps,
the entering row the violated one farthest in y-space), resumable after ``stop_at``
steps so that the caller reads the clock between chunks without changing the
arithmetic. No BLAS, ``fastmath`` or ``parallel``: the same inputs give bitwise the
same answer. Explicit signatures compile each kernel once into numba's disk cache.
Status codes: :data:`K_SOLVED`, :data:`K_INFEASIBLE`, :data:`K_MAX_ITER`,
:data:`K_PAUSED`, :data:`K_ERROR`. Details: ``docs/internals.md`` (Active-set kernels).
"""

from __future__ import annotations

import math

import numpy as np

from hawheel_core.jit import F1, F2, I1, INNER, njit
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
I_K, I_NEQ, I_ITERS, I_P, I_HAVE_P, I_STATUS, I_ORTH = 0, 1, 2, 3, 4, 5, 6
# fstate slots
F_SP, F_UP, F_DD, F_THR, F_SIGN, F_NZ = 0, 1, 2, 3, 4, 5
# rows of the work array (5, n)
W_D, W_DPERP, W_W, W_R, W_T = 0, 1, 2, 3, 4
# rows of the row buffer (4, m): masked lower/upper bounds, 1/|g_i| (< 0: unknown), A x
B_LB, B_UB, B_NINV, B_AX = 0, 1, 2, 3


# Explicit signatures (C-contiguous float64 / int64 arrays): compiled once, at import,
# and no extra specialisations (e.g. for a literal 0 argument).
# helpers are only called from the kernels (jit.INNER: no Python/C entry points)
_F1, _F2, _I1, _INNER = F1, F2, I1, INNER
_sig = {
    "_normal": f"void({_F1}, {_I1}, {_I1}, {_F1}, {_F2}, i8, f8)",
    "_drop_choice": f"i8({_F2}, i8, {_F1}, i8, i8, f8, {_F1})",
    "_argmin_from": f"Tuple((i8, f8))({_F1}, i8, i8)",
    "seed": f"i8({_I1}, {_I1}, {_F1}, {_F2}, {_F2}, {_F1}, {_F1}, {_F1}, {_F1}, b1, f8, "
            f"{_F2}, {_F2}, {_F1}, {_I1}, {_F1}, {_F1}, {_F2}, {_F2}, {_I1}, {_F1})",
    "_step_x": f"void({_F1}, {_F2}, {_F1}, f8, {_F1})",
    "_csr_matvec": f"void({_I1}, {_I1}, {_F1}, {_F1}, {_F1})",
    "_row_ninv": f"f8({_F1}, {_I1}, {_I1}, {_F1}, {_F2}, i8, {_F1})",
    "iterate": f"i8({_I1}, {_I1}, {_F1}, {_F2}, {_F2}, {_F1}, {_F1}, f8, i8, i8, "
               f"{_F2}, {_F2}, {_F1}, {_I1}, {_F1}, {_F1}, {_F2}, {_F2}, {_I1}, {_F1})",
    "duals": f"{_F1}({_I1}, {_F1}, {_F1}, i8, i8)",
}


@njit(_sig["_normal"], **_INNER)
def _normal(out, indptr, indices, data, LinvT, row, sgn):
    """out = sgn L^-1 a_row (y-space normal of a signed row)."""
    n = LinvT.shape[0]
    for i in range(n):
        out[i] = 0.0
    for t in range(indptr[row], indptr[row + 1]):
        a = sgn * data[t]
        if a != 0.0:
            j = indices[t]
            for i in range(j, n):  # (L^-T)[j, :] = (L^-1)[:, j], zero left of j
                out[i] += a * LinvT[j, i]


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


@njit(_sig["seed"], cache=True, error_model="numpy")
def seed(indptr, indices, data, LinvT, x0_map, q, l, u, warm_y, use_warm, tol,
         QT, R, lam, rows, sign, x, rowbuf, work, istate, fstate):
    """Phase 0: factorised, dual-feasible working set and its x (see the docstring).

    Sets ``istate`` (k, n_eq, iters = 0, no entering row, status) and ``fstate[F_THR]``;
    returns the status (:data:`K_PAUSED`: go on with :func:`iterate`, or :data:`K_ERROR`).
    """
    n = LinvT.shape[0]
    m = l.shape[0]
    lbm = rowbuf[B_LB]
    ubm = rowbuf[B_UB]
    ninv = rowbuf[B_NINV]
    d = work[W_D]
    dperp = work[W_DPERP]
    w = work[W_W]
    tmp = work[W_T]
    # x_unc = x0_map @ q
    xu = np.empty(n)
    for i in range(n):
        s = 0.0
        for c in range(n):
            s += x0_map[i, c] * q[c]
        xu[i] = s
    for i in range(m):
        ninv[i] = -1.0  # not computed yet
    # candidate rows: equalities, then warm rows by decreasing |y| (stable)
    cand = np.empty(m, dtype=np.int64)
    csgn = np.empty(m)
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
    if nc > n:  # more rows than variables: the equalities and the first ones
        nc = n
    # append the candidates, leaving out dependent ones
    rhs = np.empty(n)
    k = 0
    n_eq = 0
    rmax = 1.0
    for t in range(nc):
        i = cand[t]
        s = csgn[t]
        _normal(d, indptr, indices, data, LinvT, i, s)
        dd = 0.0
        for c in range(n):
            dd += d[c] * d[c]
        nz = orth(QT, k, d, dd, dperp, w, tmp)
        rho = math.sqrt(nz)
        if not rho > PIVOT * max(rmax, rho):
            if t < n_eq_c:
                istate[I_STATUS] = K_ERROR
                return K_ERROR
            continue
        if rho > rmax:
            rmax = rho
        append(QT, R, k, w, dperp, nz)
        rows[k] = i
        sign[k] = s
        ai = 0.0
        for tt in range(indptr[i], indptr[i + 1]):
            ai += data[tt] * xu[indices[tt]]
        rhs[k] = (l[i] - ai) if s > 0.0 else (-u[i] + ai)
        k += 1
        if t < n_eq_c:
            n_eq += 1
    # multipliers R'R lam = rhs; drop rows until the inequality ones are >= -tol
    # (choice and multipliers from M = (G'G)^-1, downdated per drop; then solved again)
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
            qr_delete(QT, R, k, j, w, False)
            for c in range(j, k - 1):
                rows[c] = rows[c + 1]
                sign[c] = sign[c + 1]
                rhs[c] = rhs[c + 1]
            k -= 1
    # x = x_unc + L^-T Q R lam
    for i in range(n):
        tmp[i] = 0.0
    for c in range(k):
        s = 0.0
        for b in range(c, k):
            s += R[c, b] * lam[b]
        for i in range(n):
            tmp[i] += s * QT[c, i]
    xmax = 0.0
    for i in range(n):
        s = xu[i]
        for c in range(i, n):
            s += LinvT[i, c] * tmp[c]
        x[i] = s
        if abs(s) > xmax:
            xmax = abs(s)
    for i in range(m):
        lbm[i] = l[i]
        ubm[i] = u[i]
    for c in range(k):
        if sign[c] > 0.0:
            lbm[rows[c]] = -np.inf
        else:
            ubm[rows[c]] = np.inf
    istate[I_K] = k
    istate[I_NEQ] = n_eq
    istate[I_ITERS] = 0
    istate[I_HAVE_P] = 0
    istate[I_STATUS] = K_PAUSED
    istate[I_ORTH] = 0
    fstate[F_THR] = tol * (1.0 + xmax)
    return K_PAUSED


@njit(_sig["_step_x"], **_INNER)
def _step_x(x, Linv, v, t, z):
    """x += t L^-T v, as z = sum_c v_c (L^-1)[c, :] (rows of L^-1: axpys)."""
    n = x.shape[0]
    for i in range(n):
        z[i] = 0.0
    for c in range(n):
        vc = v[c]
        for i in range(c + 1):
            z[i] += vc * Linv[c, i]
    for i in range(n):
        x[i] += t * z[i]


@njit(_sig["_csr_matvec"], **_INNER)
def _csr_matvec(indptr, indices, data, x, out):
    """out = A x; four partial sums per row (long rows: no single chain of additions)."""
    for i in range(out.shape[0]):
        t0 = indptr[i]
        t1 = indptr[i + 1]
        s0 = s1 = s2 = s3 = 0.0
        t = t0
        while t + 4 <= t1:
            s0 += data[t] * x[indices[t]]
            s1 += data[t + 1] * x[indices[t + 1]]
            s2 += data[t + 2] * x[indices[t + 2]]
            s3 += data[t + 3] * x[indices[t + 3]]
            t += 4
        while t < t1:
            s0 += data[t] * x[indices[t]]
            t += 1
        out[i] = (s0 + s1) + (s2 + s3)


@njit(_sig["_row_ninv"], **_INNER)
def _row_ninv(ninv, indptr, indices, data, LinvT, i, buf):
    """1 / max(|L^-1 a_i|, 1e-12), cached in ninv (negative: not computed)."""
    v = ninv[i]
    if v >= 0.0:
        return v
    _normal(buf, indptr, indices, data, LinvT, i, 1.0)
    s = 0.0
    for c in range(buf.shape[0]):
        s += buf[c] * buf[c]
    v = 1.0 / max(math.sqrt(s), 1e-12)
    ninv[i] = v
    return v


@njit(_sig["iterate"], cache=True, error_model="numpy")
def iterate(indptr, indices, data, LinvT, Linv, l, u, tol, max_iter, stop_at,
            QT, R, lam, rows, sign, x, rowbuf, work, istate, fstate):
    """Dual active-set iterations from :func:`seed`'s state, at most up to ``stop_at``
    add/drop steps in total; returns the status (:data:`K_PAUSED` when stopped)."""
    n = LinvT.shape[0]
    m = l.shape[0]
    lbm = rowbuf[B_LB]
    ubm = rowbuf[B_UB]
    ninv = rowbuf[B_NINV]
    ax = rowbuf[B_AX]
    d = work[W_D]
    dperp = work[W_DPERP]
    w = work[W_W]
    r = work[W_R]
    buf = work[W_T]
    k = istate[I_K]
    n_eq = istate[I_NEQ]
    iters = istate[I_ITERS]
    thr = fstate[F_THR]
    status = K_PAUSED
    while True:
        if istate[I_HAVE_P] == 0:
            # search: farthest violated row in y-space; flat order [lower sides, upper
            # sides], first index on ties (numpy's argmax)
            bw0 = bw1 = bv0 = bv1 = -np.inf
            vw0 = vw1 = -np.inf
            pw0 = pw1 = pv0 = pv1 = -1
            _csr_matvec(indptr, indices, data, x, ax)
            for i in range(m):
                v0 = lbm[i] - ax[i]
                v1 = ax[i] - ubm[i]
                if v0 > bv0:
                    bv0 = v0
                    pv0 = i
                if v1 > bv1:
                    bv1 = v1
                    pv1 = i
                if v0 > 0.0 or v1 > 0.0:
                    g = _row_ninv(ninv, indptr, indices, data, LinvT, i, buf)
                    if v0 > 0.0 and v0 * g > bw0:
                        bw0 = v0 * g
                        vw0 = v0
                        pw0 = i
                    if v1 > 0.0 and v1 * g > bw1:
                        bw1 = v1 * g
                        vw1 = v1
                        pw1 = i
            if pw0 >= 0 and (pw1 < 0 or bw0 >= bw1):
                pf = pw0
                vpf = vw0
            elif pw1 >= 0:
                pf = pw1 + m
                vpf = vw1
            else:
                pf = -1
                vpf = -np.inf
            if pf < 0 or vpf <= thr:
                if bv0 >= bv1:
                    pf = pv0
                    vpf = bv0
                else:
                    pf = pv1 + m
                    vpf = bv1
                xmax = 0.0
                for i in range(n):
                    if abs(x[i]) > xmax:
                        xmax = abs(x[i])
                thr = tol * (1.0 + xmax)
                fstate[F_THR] = thr
                if vpf <= thr:
                    status = K_SOLVED
                    break
            if pf < m:
                p = pf
                sp_ = 1.0
            else:
                p = pf - m
                sp_ = -1.0
            _normal(d, indptr, indices, data, LinvT, p, sp_)
            dd = 0.0
            for i in range(n):
                dd += d[i] * d[i]
            istate[I_P] = p
            istate[I_HAVE_P] = 1
            fstate[F_SP] = -vpf
            fstate[F_UP] = 0.0
            fstate[F_DD] = dd
            fstate[F_SIGN] = sp_
        p = istate[I_P]
        sp_ = fstate[F_SIGN]
        s_p = fstate[F_SP]
        up = fstate[F_UP]
        dd = fstate[F_DD]
        if iters >= stop_at:
            status = K_PAUSED
            break
        iters += 1
        if iters > max_iter:
            iters = max_iter
            status = K_MAX_ITER
            break
        if istate[I_ORTH]:  # w, dperp kept up to date through the last delete
            nz = fstate[F_NZ]
            istate[I_ORTH] = 0
        else:
            nz = orth(QT, k, d, dd, dperp, w, buf)
        if k:
            solve_upper(R, k, w, r)
        t1 = -s_p / nz if (nz > 1e-20 * max(1.0, dd) and k < n) else np.inf
        jd = -1
        t2 = np.inf
        for j in range(n_eq, k):  # ratio test over the inequalities with r_j > 0
            rj = r[j]
            ratio = lam[j] / rj if rj > 1e-12 else np.inf
            if ratio < t2:
                t2 = ratio
                jd = j
        if t1 == np.inf and t2 == np.inf:
            status = K_INFEASIBLE
            break
        if t1 <= t2:  # full step: p joins the working set
            _step_x(x, Linv, dperp, t1, buf)
            for c in range(k):
                lam[c] -= t1 * r[c]
            lam[k] = up + t1
            append(QT, R, k, w, dperp, nz)
            rows[k] = p
            sign[k] = sp_
            if sp_ > 0.0:
                lbm[p] = -np.inf
            else:
                ubm[p] = np.inf
            k += 1
            istate[I_HAVE_P] = 0
            continue
        # partial step: the blocking row leaves
        if t1 < np.inf:
            _step_x(x, Linv, dperp, t2, buf)
            s_p += t2 * nz
        for c in range(k):
            lam[c] -= t2 * r[c]
        up += t2
        rj = rows[jd]
        if sign[jd] > 0.0:
            lbm[rj] = l[rj]
        else:
            ubm[rj] = u[rj]
        for c in range(jd, k - 1):
            rows[c] = rows[c + 1]
            sign[c] = sign[c + 1]
            lam[c] = lam[c + 1]
        qr_delete(QT, R, k, jd, w, True)
        k -= 1
        # same entering row: dperp gains d's component along the direction that left
        wl = w[k]
        nz = 0.0
        for i in range(n):
            dperp[i] += wl * QT[k, i]
            nz += dperp[i] * dperp[i]
        fstate[F_NZ] = nz
        istate[I_ORTH] = 1
        fstate[F_SP] = s_p
        fstate[F_UP] = up
    istate[I_K] = k
    istate[I_ITERS] = iters
    istate[I_STATUS] = status
    return status


@njit(_sig["duals"], cache=True, error_model="numpy")
def duals(rows, sign, lam, k, m):
    """y (m,): y[rows] = -sign lam (OSQP's sign convention)."""
    y = np.zeros(m)
    for c in range(k):
        y[rows[c]] = -sign[c] * lam[c]
    return y
