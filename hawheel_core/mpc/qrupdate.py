"""Compiled dense QR updating for the active-set kernels (``mpc.askernel``).

A k-column factorisation ``G = Q R`` is kept in preallocated arrays (``QT``: rows
0..k-1 hold Q'; ``R``: leading k x k upper triangular, positive diagonal).
:func:`orth` (``w = Q'd``, ``d_perp = d - Q w``, one re-orthogonalisation pass on
cancellation), :func:`append`, :func:`qr_delete` (Givens rotations restore the
triangle after a column leaves; ``w`` optionally rotated along), :func:`solve_upper` /
:func:`solve_upper_t`, :func:`inv_gram` (``(R'R)^-1``) and :func:`downdate` (the Schur
complement when a column of G leaves, and the multipliers with it). No BLAS, no
``fastmath``: bitwise reproducible; explicit signatures, cached; only the kernels call
these. Formulas: ``docs/internals.md`` (QR updating).
"""

from __future__ import annotations

import math

import numpy as np

from hawheel_core.jit import F1, F2, I1, INNER, njit

_F1, _F2, _I1, _INNER = F1, F2, I1, INNER
_sig = {
    "dots": f"void({_F2}, i8, {_F1}, {_F1})",
    "nonzeros": f"i8({_F1}, {_I1})",
    "dots_at": f"void({_F2}, i8, {_F1}, {_I1}, i8, {_F1})",
    "axpys": f"void({_F2}, i8, {_F1}, {_F1})",
    "orth": f"f8({_F2}, i8, {_F1}, f8, {_F1}, {_F1}, {_F1})",
    "append": f"void({_F2}, {_F2}, i8, {_F1}, {_F1}, f8)",
    "qr_delete": f"void({_F2}, {_F2}, i8, i8, {_F1}, b1)",
    "solve_upper": f"void({_F2}, i8, {_F1}, {_F1})",
    "solve_upper_t": f"void({_F2}, i8, {_F1}, {_F1})",
    "inv_gram": f"void({_F2}, i8, {_F2})",
    "downdate": f"void({_F2}, i8, {_F1}, i8)",
}


@njit(_sig["dots"], **_INNER)
def dots(QT, k, v, out):
    """out[c] = QT[c] . v for c < k, four rows per pass over v (independent sums, each
    in index order: the same bits as one row at a time, more throughput)."""
    n = v.shape[0]
    c = 0
    while c + 4 <= k:
        s0 = s1 = s2 = s3 = 0.0
        for i in range(n):
            vi = v[i]
            s0 += QT[c, i] * vi
            s1 += QT[c + 1, i] * vi
            s2 += QT[c + 2, i] * vi
            s3 += QT[c + 3, i] * vi
        out[c] = s0
        out[c + 1] = s1
        out[c + 2] = s2
        out[c + 3] = s3
        c += 4
    while c < k:
        s0 = 0.0
        for i in range(n):
            s0 += QT[c, i] * v[i]
        out[c] = s0
        c += 1


@njit(_sig["nonzeros"], **_INNER)
def nonzeros(v, at):
    """Write the indices of v's non-zero entries to ``at`` (ascending); return their
    count (the ``at[:na]`` that :func:`dots_at` reads)."""
    na = 0
    for i in range(v.shape[0]):
        if v[i] != 0.0:
            at[na] = i
            na += 1
    return na


@njit(_sig["dots_at"], **_INNER)
def dots_at(QT, k, v, at, na, out):
    """:func:`dots` over the entries ``at[:na]`` of v only (ascending; every other entry
    of v is 0, and adding +-0 to a sum started at +0 changes nothing: the same bits)."""
    c = 0
    while c + 4 <= k:
        s0 = s1 = s2 = s3 = 0.0
        for t in range(na):
            i = at[t]
            vi = v[i]
            s0 += QT[c, i] * vi
            s1 += QT[c + 1, i] * vi
            s2 += QT[c + 2, i] * vi
            s3 += QT[c + 3, i] * vi
        out[c] = s0
        out[c + 1] = s1
        out[c + 2] = s2
        out[c + 3] = s3
        c += 4
    while c < k:
        s0 = 0.0
        for t in range(na):
            i = at[t]
            s0 += QT[c, i] * v[i]
        out[c] = s0
        c += 1


@njit(_sig["axpys"], **_INNER)
def axpys(QT, k, s, v):
    """v -= s[c] QT[c] for c < k in that order, four rows per pass over v (each entry
    sees the same subtractions in the same order: the same bits as row by row)."""
    n = v.shape[0]
    c = 0
    while c + 4 <= k:
        s0, s1, s2, s3 = s[c], s[c + 1], s[c + 2], s[c + 3]
        for i in range(n):
            v[i] = (((v[i] - s0 * QT[c, i]) - s1 * QT[c + 1, i]) - s2 * QT[c + 2, i]) \
                - s3 * QT[c + 3, i]
        c += 4
    while c < k:
        s0 = s[c]
        for i in range(n):
            v[i] -= s0 * QT[c, i]
        c += 1


@njit(_sig["orth"], **_INNER)
def orth(QT, k, d, dd, dperp, w, tmp):
    """w = Q'd (over d's non-zeros: a row's normal has few outside P's inputs), dperp =
    d - Q w (+ one more pass if cancellation); returns |dperp|^2."""
    n = d.shape[0]
    for i in range(n):
        dperp[i] = d[i]
    if k == 0:
        return dd
    at = np.empty(n, dtype=np.int64)
    na = nonzeros(d, at)
    dots_at(QT, k, d, at, na, w)
    axpys(QT, k, w, dperp)
    nz = 0.0
    for i in range(n):
        nz += dperp[i] * dperp[i]
    if nz < 0.5 * dd:  # cancellation: one re-orthogonalisation pass
        dots(QT, k, dperp, tmp)
        for c in range(k):
            w[c] += tmp[c]
        axpys(QT, k, tmp, dperp)
        nz = 0.0
        for i in range(n):
            nz += dperp[i] * dperp[i]
    return nz


@njit(_sig["append"], **_INNER)
def append(QT, R, k, w, dperp, nz):
    """Column append: R[:k, k] = w, R[k, k] = |dperp|, QT[k] = dperp / |dperp|."""
    n = dperp.shape[0]
    rho = math.sqrt(nz)
    for i in range(n):
        QT[k, i] = dperp[i] / rho
    for i in range(k):
        R[i, k] = w[i]
        R[k, i] = 0.0
    R[k, k] = rho


@njit(_sig["qr_delete"], **_INNER)
def qr_delete(QT, R, k, j, w, rot_w):
    """Delete column j of the k-column factorisation Q R (Givens), leaving k - 1.

    With ``rot_w``, ``w = Q'd`` (k entries) is rotated along: afterwards ``w[:k-1]`` is
    Q'd for the new Q and ``w[k-1]`` is d's component along the direction that left
    (``QT[k-1]``)."""
    n = QT.shape[1]
    for i in range(k):
        for c in range(j, k - 1):
            R[i, c] = R[i, c + 1]
    for i in range(j, k - 1):
        a = R[i, i]
        b = R[i + 1, i]
        if b == 0.0:
            continue
        h = math.hypot(a, b)
        c = a / h
        s = b / h
        R[i, i] = h
        R[i + 1, i] = 0.0
        for col in range(i + 1, k - 1):
            r1 = R[i, col]
            r2 = R[i + 1, col]
            R[i, col] = c * r1 + s * r2
            R[i + 1, col] = -s * r1 + c * r2
        for t in range(n):
            q1 = QT[i, t]
            q2 = QT[i + 1, t]
            QT[i, t] = c * q1 + s * q2
            QT[i + 1, t] = -s * q1 + c * q2
        if rot_w:
            w1 = w[i]
            w2 = w[i + 1]
            w[i] = c * w1 + s * w2
            w[i + 1] = -s * w1 + c * w2
    for c in range(k):
        R[k - 1, c] = 0.0
        R[c, k - 1] = 0.0


@njit(_sig["solve_upper"], **_INNER)
def solve_upper(R, k, b, out):
    """out = R^-1 b (leading k x k of R upper triangular), by columns: the updates of
    the remaining right-hand side are independent (no long chain of additions)."""
    for i in range(k):
        out[i] = b[i]
    for i in range(k - 1, -1, -1):
        oi = out[i] / R[i, i]
        out[i] = oi
        for c in range(i):
            out[c] -= R[c, i] * oi


@njit(_sig["solve_upper_t"], **_INNER)
def solve_upper_t(R, k, b, out):
    """out = R^-T b."""
    for i in range(k):
        s = b[i]
        for c in range(i):
            s -= R[c, i] * out[c]
        out[i] = s / R[i, i]


@njit(_sig["inv_gram"], **_INNER)
def inv_gram(R, k, M):
    """M[:k, :k] = (R'R)^-1 = R^-1 R^-T (columns of R^-1 by back substitution, then
    the sum of their outer products)."""
    RiT = np.zeros((k, k))  # row c: column c of R^-1 (entries 0..c)
    for c in range(k):
        z = RiT[c]
        z[c] = 1.0
        for i in range(c, -1, -1):
            zi = z[i] / R[i, i]
            z[i] = zi
            for a in range(i):
                z[a] -= R[a, i] * zi
    for a in range(k):
        for b in range(k):
            M[a, b] = 0.0
    for c in range(k):
        z = RiT[c]
        for a in range(c + 1):
            za = z[a]
            for b in range(c + 1):
                M[a, b] += za * z[b]


@njit(_sig["downdate"], **_INNER)
def downdate(M, k, lam, j):
    """Drop row/column j: lam -= M[:, j] lam_j / M[j, j] and the Schur complement of
    M[j, j] in M (the inverse Gram matrix of the remaining rows), compacted."""
    f = lam[j] / M[j, j]
    for a in range(k):
        lam[a] -= M[a, j] * f
    g = 1.0 / M[j, j]
    mj = M[j, :k].copy()
    for a in range(k):
        maj = M[a, j] * g
        for b in range(k):
            M[a, b] -= maj * mj[b]
    for a in range(k):
        for b in range(j, k - 1):
            M[a, b] = M[a, b + 1]
    for a in range(j, k - 1):
        for b in range(k - 1):
            M[a, b] = M[a + 1, b]
    for a in range(j, k - 1):
        lam[a] = lam[a + 1]
