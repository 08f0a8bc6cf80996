"""Dense dual active-set QP backend (Goldfarb-Idnani), warm-started from an active set.

Behind :class:`hawheel_core.mpc.qp.QpWorkspace` (``MpcParams.backend = "activeset"``,
the default); the loops are compiled (``mpc.askernel``), this class holds the buffers,
the wall-clock cap and the interface. The QP ``min 1/2 x'Px + q'x``, ``l <= Ax <= u``
(thesis 4.5's problem) is read as one-sided rows and, with ``P = L L'``, as a
least-distance problem in ``y = L'x``; violated rows enter (the farthest from x in x-space),
blocking rows leave, the working set's QR is updated, never refactorised. Optimal when
no row is violated beyond ``tol (1 + |x|_inf)``; infeasible when a violated row has no
blocking row and depends on the working set. Warm start: the rows with non-zero
multipliers in ``y`` (OSQP's sign convention), so the usual receding-horizon step needs
no iteration. ``max_iter`` and ``time_limit`` cap a solve (the clock is read between
chunks of :data:`CHUNK` iterations; chunking never changes the answer).

Method in full: ``docs/internals.md`` (Active-set QP backend).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from hawheel_core.mpc import askernel as kern
from hawheel_core.mpc.qp import (
    ERROR,
    INFEASIBLE,
    MAX_ITER,
    SOLVED,
    TIME_LIMIT,
    QpResult,
    QpWorkspace,
)

#: Iterations between two reads of the wall clock.
CHUNK = 32

_STATUS = {kern.K_SOLVED: SOLVED, kern.K_INFEASIBLE: INFEASIBLE, kern.K_MAX_ITER: MAX_ITER}
_warmed = False


def warm_up() -> float:
    """Run the kernels once on a tiny QP (first calls; called by ``setup``); seconds.

    The kernels themselves are compiled, or loaded from numba's on-disk cache, when
    ``mpc.askernel`` is imported (explicit signatures; cost in ``docs/performance.md``).
    This module is imported by ``make_workspace``, i.e. at controller setup, never
    inside a step."""
    global _warmed
    if _warmed:
        return 0.0
    t0 = time.perf_counter()
    ws = ActiveSetWorkspace.__new__(ActiveSetWorkspace)
    ActiveSetWorkspace.__init__(ws, max_iter=10, time_limit=1.0)
    _warmed = True  # before setup: setup calls warm_up
    A = sp.csc_matrix(np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    ws.setup(sp.csc_matrix(np.eye(2)), np.array([-1.0, 1.0]), A,
             np.array([0.5, -1.0, 0.0]), np.array([0.5, 1.0, np.inf]))
    res = ws.solve()  # seed + iterate
    ws.warm_start(res.x, res.y)
    ws.solve()  # warm path (argsort of the seed)
    return time.perf_counter() - t0


def mv_buffers(indptr: np.ndarray) -> tuple[np.ndarray, ...]:
    """``askernel.Rows``'s ``mv_indptr, mv_end, mv_indices, mv_data, mv_seen, pk_col,
    pk_dat`` for the CSR row pointers ``indptr`` (room 2 nnz_i + 1 a row; nothing seen
    yet)."""
    m, nnz = len(indptr) - 1, int(indptr[-1])
    start = (2 * np.asarray(indptr) + np.arange(m + 1)).astype(np.int64)
    cap = 2 * nnz + m
    return (start, np.zeros(m, dtype=np.int64), np.zeros(cap, dtype=np.int64),
            np.zeros(cap), np.full(nnz, np.nan), np.full((m, 4), -1, dtype=np.int64),
            np.zeros((m, 4)))


class ActiveSetWorkspace(QpWorkspace):
    """Dense dual active-set method (Goldfarb-Idnani) for strictly convex QPs.

    See the module docstring for the method; ``tol`` is the feasibility and
    multiplier tolerance (relative to ``1 + |x|_inf`` for rows).
    """

    def __init__(self, max_iter: int = 500, time_limit: float = 0.02,
                 tol: float = 1e-9) -> None:
        self.max_iter = int(max_iter)
        self.time_limit = float(time_limit)
        self.tol = float(tol)
        self.n_setups = 0
        self._use_warm = False

    def setup(self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray,
              u: np.ndarray) -> None:
        warm_up()
        up = sp.triu(P).toarray()
        full = up + np.triu(up, 1).T
        try:
            chol = np.linalg.cholesky(full)
        except np.linalg.LinAlgError as exc:
            raise ValueError("the active-set backend needs a positive definite P") from exc
        Linv = sla.solve_triangular(chol, np.eye(len(full)), lower=True)
        self.Linv = np.ascontiguousarray(Linv)
        self.LinvT = np.ascontiguousarray(Linv.T)
        self.x0_map = np.ascontiguousarray(-(Linv.T @ Linv))  # x_unconstrained = x0_map @ q
        # columns whose only entry in P is the diagonal: their factor entries are 1 / sqrt(d)
        off = np.count_nonzero(full, axis=0) - (np.diag(full) != 0.0)
        self._separable = (off == 0) & (np.diag(full) > 0.0)
        self._pdiag = np.diag(full).copy()
        # k splits P when no entry joins columns < k to columns >= k (update_block)
        r, c = np.nonzero(full)
        reach = np.full(len(full), -1)
        np.maximum.at(reach, r, c)
        self._split = np.maximum.accumulate(reach) < np.arange(1, len(full) + 1)
        self._T = np.eye(len(full))
        # CSR copy of A; perm maps the CSC data order (update's Ax) to CSR order
        A = sp.csc_matrix(A)
        self.nnz_A = A.nnz
        tag = sp.csc_matrix((np.arange(1, A.nnz + 1, dtype=float), A.indices, A.indptr),
                            shape=A.shape).tocsr()
        self._perm = np.ascontiguousarray(tag.data.astype(np.int64) - 1)
        self._indptr = np.ascontiguousarray(tag.indptr, dtype=np.int64)
        self._indices = np.ascontiguousarray(tag.indices, dtype=np.int64)
        self._data = np.ascontiguousarray(np.asarray(A.data, dtype=float)[self._perm])
        self._gather_src: np.ndarray | None = None  # update_gathered's perm and its composition
        self._gather = self._perm
        self.q = np.array(q, dtype=float)
        self.l = np.array(l, dtype=float)
        self.u = np.array(u, dtype=float)
        self.n, self.m = A.shape[1], A.shape[0]
        n, m = self.n, self.m
        self._QT = np.zeros((n, n))  # rows 0..k-1: orthonormal basis of G_W (Q')
        self._R = np.zeros((n, n))  # leading k x k: upper triangular
        self._lam = np.zeros(n + 1)
        self._rows = np.zeros(n + 1, dtype=np.int64)
        self._sign = np.zeros(n + 1)
        self._x = np.zeros(n)
        self._rowbuf = np.zeros((3, m))  # masked l, masked u, 1/|a_i|
        self._work = np.zeros((5, n))
        self._istate = np.zeros(8, dtype=np.int64)
        self._fstate = np.zeros(8)
        self._wy = np.zeros(m)
        self._use_warm = False
        self._prev = np.full(n, -1, dtype=np.int64)
        # row i over the sums at 2 indptr[i] + i (askernel.product_form)
        self._mv = mv_buffers(self._indptr)
        self._fac = kern.factor(self.Linv, self.LinvT, self.x0_map, self.LinvT)
        self._rows_t = kern.Rows(self._indptr, self._indices, self._data, self.q, self.l, self.u,
                                 self._prev, *self._mv)
        self._work_t = kern.Work(self._QT, self._R, self._lam, self._rows, self._sign, self._x,
                                 self._rowbuf, self._work, self._istate, self._fstate,
                                 np.zeros(2 * n + 1), np.zeros(m, dtype=np.int64))
        kern.product_form_entry(self._rows_t)
        self.n_setups += 1

    def prefix_chains(self, prev: np.ndarray) -> None:
        """Columns that are increments of running sums, ``t_c = x_c + t_prev[c]``
        (``prev[c] < c``, -1: none; e.g. P's velocities, whose sums are its positions):
        rows that are shorter over the sums are evaluated through them (same answers,
        fewer entries; ``askernel.product_form``). After ``setup``."""
        prev = np.asarray(prev, dtype=np.int64)
        if prev.shape != (self.n,) or np.any(prev >= np.arange(self.n)) or np.any(prev < -1):
            raise ValueError("prefix chains: prev (n,) with -1 <= prev[c] < c")
        self._prev[:] = prev
        self._mv[4][:] = np.nan  # mv_seen: every row anew
        T = np.eye(self.n)
        for c in range(self.n):
            if prev[c] >= 0:
                T[c] += T[prev[c]]
        self._T = T
        self._fac = kern.factor(self.Linv, self.LinvT, self.x0_map,
                                  np.ascontiguousarray(T @ self.LinvT))
        kern.product_form_entry(self._rows_t)

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, Ax: np.ndarray | None = None) -> None:
        if q is not None:
            self.q[:] = q
        if l is not None:
            self.l[:] = l
        if u is not None:
            self.u[:] = u
        if Ax is not None:
            if len(Ax) != self.nnz_A:
                raise ValueError("Ax must keep the sparsity given at setup")
            np.take(np.asarray(Ax, dtype=float), self._perm, out=self._data)
            kern.product_form_entry(self._rows_t)

    def update_gathered(self, q: np.ndarray, l: np.ndarray, u: np.ndarray,  # noqa: E741
                        values: np.ndarray, perm: np.ndarray) -> None:
        """:meth:`update` with ``Ax = values[perm]``, gathered in one pass straight into
        the CSR data (``perm`` composed with the CSC-to-CSR order once per ``perm``)."""
        if self._gather_src is not perm:
            if len(perm) != self.nnz_A:
                raise ValueError("Ax must keep the sparsity given at setup")
            self._gather = np.ascontiguousarray(np.asarray(perm, dtype=np.int64)[self._perm])
            self._gather_src = perm
        self.q[:] = q
        self.l[:] = l
        self.u[:] = u
        np.take(values, self._gather, out=self._data)
        kern.product_form_entry(self._rows_t)

    def update_diagonal(self, index: np.ndarray, values: np.ndarray) -> None:
        """``P``'s diagonal at the separable columns ``index`` (no other entry in their row
        and column of ``P``) to ``values`` > 0: only their factor entries change (``L`` is
        diagonal there: ``Linv_jj = 1 / sqrt(d)``); unchanged entries are left as set up."""
        idx = np.asarray(index, dtype=np.int64)
        vals = np.asarray(values, dtype=float)
        if not self._separable[idx].all() or not (vals > 0.0).all():
            raise ValueError("update_diagonal: separable columns and positive values only")
        changed = vals != self._pdiag[idx]
        if not changed.any():
            return
        fac = self._fac
        for j, d in zip(idx[changed].tolist(), vals[changed].tolist(), strict=True):
            self._pdiag[j] = d
            li = 1.0 / np.sqrt(d)
            fac.Linv[j, j] = li
            fac.LinvT[j, j] = li
            fac.x0_map[j, j] = -(li * li)
            fac.TLinvT[:, j] = self._T[:, j] * li

    def update_block(self, block: np.ndarray) -> None:
        """``P``'s leading block (k, k) to ``block``: only the factor's leading blocks change
        (``P`` is block diagonal there; the chains of :meth:`prefix_chains` stay in it)."""
        b = np.asarray(block, dtype=float)
        k = len(b)
        if b.shape != (k, k) or not 0 < k <= self.n or not self._split[k - 1]:
            raise ValueError("update_block: a leading block that no entry joins to the rest")
        try:
            chol = np.linalg.cholesky(b)
        except np.linalg.LinAlgError as exc:
            raise ValueError("update_block: the block must be positive definite") from exc
        li, info = sla.lapack.dtrtri(chol, lower=1)
        if info != 0:
            raise ValueError("update_block: the block's factor is singular")
        fac = self._fac
        fac.Linv[:k, :k] = li
        fac.LinvT[:k, :k] = li.T
        fac.x0_map[:k, :k] = -(li.T @ li)
        fac.TLinvT[:k, :k] = self._T[:k, :k] @ li.T
        self._fac = kern.factor(fac.Linv, fac.LinvT, fac.x0_map, fac.TLinvT)  # new zeros

    def warm_start(self, x: np.ndarray | None, y: np.ndarray | None) -> None:
        if y is None:
            self._use_warm = False
            return
        self._wy[:] = y
        self._use_warm = True

    def solve(self, max_iter: int | None = None) -> QpResult:
        t0 = time.perf_counter()
        m = self.m
        ist = self._istate
        qp, fac, work = self._rows_t, self._fac, self._work_t
        st = kern.seed_entry(qp, fac, self._wy, self._use_warm, self.tol, work)
        if st == kern.K_ERROR:  # dependent equality rows
            return QpResult(np.full(self.n, np.nan), np.full(m, np.nan), ERROR, 0,
                            (time.perf_counter() - t0) * 1e3)
        limit = self.time_limit
        max_iter = self.max_iter if max_iter is None else max(0, min(self.max_iter, max_iter))
        while True:
            st = kern.iterate_entry(qp, fac, self.tol, max_iter, int(ist[kern.I_ITERS]) + CHUNK,
                                    work)
            if st != kern.K_PAUSED:
                status = _STATUS[st]
                break
            if time.perf_counter() - t0 > limit:
                status = TIME_LIMIT
                break
        k = int(ist[kern.I_K])
        y = kern.duals_entry(self._rows, self._sign, self._lam, k, m)
        x = self._x.copy()
        if not np.isfinite(x).all():  # NaN/inf data: the comparisons cannot tell
            status = ERROR
        return QpResult(x, y, status, int(ist[kern.I_ITERS]),
                        (time.perf_counter() - t0) * 1e3)
