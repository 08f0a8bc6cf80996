"""Dense dual active-set QP backend (Goldfarb-Idnani), warm-started from an active set.

Behind the :class:`hawheel_core.mpc.solver.QpWorkspace` interface; chosen with
``MpcParams.backend = "activeset"`` (the default, by ``benchmarks/mpc_step.py``).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.linalg.lapack import dtrtrs as _dtrtrs

from hawheel_core.mpc.solver import (
    ERROR,
    INFEASIBLE,
    MAX_ITER,
    SOLVED,
    TIME_LIMIT,
    QpResult,
    QpWorkspace,
)


class ActiveSetWorkspace(QpWorkspace):
    """Dense dual active-set method (Goldfarb-Idnani) for strictly convex QPs.

    Constraints ``l <= A x <= u`` are the inequalities ``a' x >= l`` and ``-a' x >= -u``
    (rows with ``l == u`` are equalities). With ``P = L L'`` and ``G_W = L^-1 N_W``
    for the working set W (normals N_W), ``M = G_W' G_W``, adding a violated
    constraint p (``d = L^-1 n_p``, ``r = M^-1 G_W' d``, ``z = L^-T (d - G_W r)``)
    takes the primal-dual step ``x += t z``, ``lambda_W -= t r``, ``lambda_p += t`` with
    ``t = min(t1 = -s_p / |d - G_W r|^2, t2 = min_{r_j > 0} lambda_j / r_j)``; a partial
    step (t2) drops the blocking constraint. No violated constraint left = optimal.

    Warm start: the working set is seeded with the constraints whose multipliers in
    ``y`` are non-zero (OSQP convention: ``y < 0`` lower bound, ``y > 0`` upper bound),
    solved as an equality-constrained QP; negative multipliers are dropped one by one
    until the pair is dual feasible, which is a valid start of the dual method. So a
    receding-horizon step that keeps its active set costs one linear solve.
    """

    def __init__(self, max_iter: int = 500, time_limit: float = 0.02,
                 tol: float = 1e-9) -> None:
        self.max_iter = int(max_iter)
        self.time_limit = float(time_limit)
        self.tol = float(tol)
        self.n_setups = 0
        self._warm: tuple[np.ndarray, np.ndarray] | None = None

    def setup(self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray,
              u: np.ndarray) -> None:
        up = sp.triu(P).toarray()
        full = up + np.triu(up, 1).T
        try:
            chol = np.linalg.cholesky(full)
        except np.linalg.LinAlgError as exc:
            raise ValueError("the active-set backend needs a positive definite P") from exc
        self.Linv = sla.solve_triangular(chol, np.eye(len(full)), lower=True)
        self.x0_map = -(self.Linv.T @ self.Linv)  # x_unconstrained = x0_map @ q
        self.A = np.ascontiguousarray(A.toarray())
        cols = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
        self._flat = A.indices.astype(np.int64) * A.shape[1] + cols
        self.nnz_A = A.nnz
        self.q = np.array(q, dtype=float)
        self.l = np.array(l, dtype=float)
        self.u = np.array(u, dtype=float)
        self.n, self.m = A.shape[1], A.shape[0]
        self.n_setups += 1
        self._warm = None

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
            np.put(self.A, self._flat, Ax)

    def warm_start(self, x: np.ndarray | None, y: np.ndarray | None) -> None:
        if y is None:
            self._warm = None
            return
        y = np.asarray(y, dtype=float)
        rows = np.flatnonzero(np.abs(y) > 1e-9)
        self._warm = (rows, np.where(y[rows] < 0.0, 1.0, -1.0))

    def solve(self) -> QpResult:
        t0 = time.perf_counter()
        try:
            x, y, status, iters = self._solve(t0)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            x, y, status, iters = np.full(self.n, np.nan), np.full(self.m, np.nan), ERROR, 0
        return QpResult(x, y, status, iters, (time.perf_counter() - t0) * 1e3)

    @staticmethod
    def _factor(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Economic G = Q R: Q (n, k), R (k, k); raises if G is rank deficient."""
        Q, R = np.linalg.qr(G)
        dg = np.abs(np.diag(R))
        if len(dg) and dg.min() <= 1e-10 * max(1.0, dg.max()):
            raise np.linalg.LinAlgError("dependent working set")
        return Q, R

    def _solve(self, t0: float) -> tuple[np.ndarray, np.ndarray, str, int]:
        A, l, u, Linv = self.A, self.l, self.u, self.Linv
        n, tol = self.n, self.tol
        x_unc = self.x0_map @ self.q
        eq = l == u
        fin_l, fin_u = np.isfinite(l), np.isfinite(u)
        lb = np.where(fin_l, l, -1e300)
        ub = np.where(fin_u, u, 1e300)
        # Working set: rows, signs (+1: a'x >= l, -1: -a'x >= -u); the n_eq equalities
        # come first and are never dropped.
        rows = list(np.flatnonzero(eq & fin_l))
        n_eq = len(rows)
        sign = [1.0] * n_eq
        if self._warm is not None:
            wr, ws = self._warm
            ok = ~eq[wr] & np.where(ws > 0, fin_l[wr], fin_u[wr])
            rows += list(wr[ok])
            sign += list(ws[ok])
        # Phase 0: equality-constrained QP on the seeded set, made dual feasible
        # (normal equations M lam = b - N' x_unc with M = G'G). Seed rows that depend
        # on earlier ones (tiny pivot of G = QR) are left out.
        Q = R = None
        pruned = False
        while True:
            if not rows:
                x, lam = x_unc.copy(), np.zeros(0)
                G = np.zeros((n, 0))
                Q, R = np.zeros((n, 0)), np.zeros((0, 0))
                break
            ri, si = np.asarray(rows), np.asarray(sign)
            N = A[ri].T * si[None, :]
            G = Linv @ N
            M = G.T @ G
            try:
                chol = np.linalg.cholesky(M)
                dg = np.diag(chol)
                if dg.min() <= 1e-8 * max(1.0, float(dg.max())):
                    raise np.linalg.LinAlgError("dependent working set")
            except np.linalg.LinAlgError:
                if pruned:
                    raise
                # Seed rows that depend on earlier ones (tiny pivot of G = QR) leave.
                dq = np.abs(np.diag(np.linalg.qr(G, mode="r")))
                indep = dq > 1e-8 * max(1.0, float(dq.max()))
                if not indep[:n_eq].all():
                    raise
                rows = [r for r, k in zip(rows, indep, strict=True) if k]
                sign = [g for g, k in zip(sign, indep, strict=True) if k]
                pruned = True
                continue
            b = np.where(si > 0, l[ri], -u[ri])
            lam = np.linalg.solve(M, b - N.T @ x_unc)
            x = x_unc + Linv.T @ (G @ lam)
            if len(lam) == n_eq:
                break
            j = n_eq + int(np.argmin(lam[n_eq:]))
            if lam[j] >= -tol:
                break
            del rows[j], sign[j]
        act_lo = np.zeros(len(l), bool)
        act_hi = np.zeros(len(l), bool)
        for r_, g_ in zip(rows, sign, strict=True):
            if g_ > 0:
                act_lo[r_] = True
            else:
                act_hi[r_] = True
        iters = 0
        while True:
            ax = A @ x
            vlo = lb - ax
            vhi = ax - ub
            vlo[act_lo] = -np.inf
            vhi[act_hi] = -np.inf
            ilo, ihi = int(np.argmax(vlo)), int(np.argmax(vhi))
            if max(vlo[ilo], vhi[ihi]) <= tol * (1.0 + np.abs(x).max()):
                break
            if vlo[ilo] >= vhi[ihi]:
                p, sp_, s_p = ilo, 1.0, -vlo[ilo]
            else:
                p, sp_, s_p = ihi, -1.0, -vhi[ihi]
            d = Linv @ (sp_ * A[p])
            dd = float(d @ d)
            if Q is None or R is None:
                Q, R = self._factor(G)
            up = 0.0
            while True:
                iters += 1
                if iters > self.max_iter:
                    return x, self._duals(rows, sign, lam), MAX_ITER, iters
                if time.perf_counter() - t0 > self.time_limit:
                    return x, self._duals(rows, sign, lam), TIME_LIMIT, iters
                k = len(rows)
                if k:
                    w = Q.T @ d
                    dperp = d - Q @ w
                    w2 = Q.T @ dperp  # one re-orthogonalisation pass
                    dperp -= Q @ w2
                    w += w2
                    r = _dtrtrs(R, w)[0]  # R r = w (LAPACK, no wrapper overhead)
                else:
                    w = r = np.zeros(0)
                    dperp = d
                nz = float(dperp @ dperp)
                t1 = -s_p / nz if nz > 1e-20 * max(1.0, dd) else np.inf
                jd, t2 = -1, np.inf
                if k > n_eq:
                    rr = r[n_eq:]
                    ratio = np.where(rr > 1e-12, lam[n_eq:] / np.where(rr > 1e-12, rr, 1.0),
                                     np.inf)
                    jd = int(np.argmin(ratio))
                    t2 = float(ratio[jd])
                    jd += n_eq
                if not (t1 < np.inf or t2 < np.inf):
                    return x, self._duals(rows, sign, lam), INFEASIBLE, iters
                t = min(t1, t2)
                if t1 < np.inf:
                    x = x + t * (Linv.T @ dperp)
                    s_p += t * nz
                if k:
                    lam = lam - t * r
                up += t
                if t1 <= t2:  # full step: p joins the working set
                    rho = np.sqrt(nz)
                    rows.append(p)
                    sign.append(sp_)
                    (act_lo if sp_ > 0 else act_hi)[p] = True
                    lam = np.append(lam, up)
                    Q = np.column_stack([Q, dperp / rho])
                    r_new = np.zeros((k + 1, k + 1))
                    r_new[:k, :k] = R
                    r_new[:k, k] = w
                    r_new[k, k] = rho
                    R = r_new
                    break
                # partial step: the blocking constraint leaves
                (act_lo if sign[jd] > 0 else act_hi)[rows[jd]] = False
                del rows[jd], sign[jd]
                lam = np.delete(lam, jd)
                if rows:
                    Q, R = sla.qr_delete(Q, R, jd, 1, "col", check_finite=False)
                else:
                    Q, R = np.zeros((n, 0)), np.zeros((0, 0))
        return x, self._duals(rows, sign, lam), SOLVED, iters

    def _duals(self, rows: list, sign: list, lam: np.ndarray) -> np.ndarray:
        y = np.zeros(self.m)
        if rows:
            y[np.asarray(rows)] = -np.asarray(sign) * lam
        return y
