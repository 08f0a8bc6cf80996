"""Dense dual active-set QP backend (Goldfarb-Idnani), warm-started from an active set.

Behind the :class:`hawheel_core.mpc.solver.QpWorkspace` interface; chosen with
``MpcParams.backend = "activeset"`` (the default, by ``benchmarks/mpc_step.py``).

**Method.** The QP ``min 1/2 x'Px + q'x`` s.t. ``l <= A x <= u`` (P positive definite)
is read as one-sided rows ``c' x >= b`` (``a' x >= l`` and ``-a' x >= -u``; rows with
``l == u`` are equalities, always in the working set). With ``P = L L'`` and
``y = L' x`` it is the least-distance problem ``min 1/2 |y - y0|^2`` with normals
``g = L^-1 c``. For a working set W (normals ``G_W = L^-1 N_W = Q R``, economic QR
kept up to date), adding a violated row p (``d = L^-1 c_p``, ``d_perp = d - Q Q'd``,
``r = R^-1 Q'd``) takes the primal-dual step ``x += t L^-T d_perp``,
``lambda_W -= t r``, ``lambda_p += t`` with ``t = min(t1, t2)``,
``t1 = -s_p / |d_perp|^2`` (s_p < 0 the row's slack) and
``t2 = min_{r_j > 0} lambda_j / r_j``; a partial step (t2) drops the blocking row
(``scipy.linalg.qr_delete``: a Givens sweep, no refactorisation), a full step appends
p (``Q <- [Q, d_perp/|d_perp|]``, ``R <- [[R, Q'd], [0, |d_perp|]]``). No violated row
left (beyond ``tol (1 + |x|_inf)``) = optimal; no blocking row and a dependent
``d`` = infeasible.

**Warm start.** The working set is seeded with the rows whose multipliers in ``y``
are non-zero (OSQP convention: ``y < 0`` lower bound, ``y > 0`` upper bound), the
largest first, and solved as an equality-constrained QP: ``M lambda = b_W - N_W' x_unc`` with
``M = G_W' G_W = U'U`` (Cholesky), ``x = x_unc + L^-T G_W lambda``. If
``lambda >= 0`` and no row is violated the seed was optimal: one factorisation of a
k x k matrix, no iteration (the usual receding-horizon step). Otherwise the seed is
factorised once by Householder QR and the most negative multiplier is dropped
(``qr_delete``, then ``R lambda = R^-T (b_W - N_W' x_unc)`` again) until the pair is
dual feasible, a valid start of the dual method (``_drop_choice`` picks the row to
drop). Seed rows that depend on earlier ones (tiny pivot of R, so the weaker of a
dependent group) are left out.

**Bounded work.** ``max_iter`` adds/drops and ``time_limit`` [s] of wall time cap a
solve (status ``max_iter`` / ``time_limit``; the controller then brakes). Everything
works on preallocated buffers (``Q``, ``R`` n x n, multipliers, masked bounds), so an
iteration is a handful of BLAS-2 calls on n <= ~100.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.linalg.lapack import dgeqrf as _dgeqrf
from scipy.linalg.lapack import dorgqr as _dorgqr
from scipy.linalg.lapack import dpotrf as _dpotrf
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

_INF = np.inf
_PIVOT = 1e-8  # relative pivot of R below which a working-set row counts as dependent
_CHOL_PIVOT = 1e-6  # relative pivot of chol(G'G) below which the seed goes to QR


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
        self._warm: tuple[np.ndarray, np.ndarray] | None = None

    def setup(self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray,
              u: np.ndarray) -> None:
        up = sp.triu(P).toarray()
        full = up + np.triu(up, 1).T
        try:
            chol = np.linalg.cholesky(full)
        except np.linalg.LinAlgError as exc:
            raise ValueError("the active-set backend needs a positive definite P") from exc
        self.Linv = np.ascontiguousarray(
            sla.solve_triangular(chol, np.eye(len(full)), lower=True))
        self.LinvT = np.ascontiguousarray(self.Linv.T)
        self.x0_map = -(self.LinvT @ self.Linv)  # x_unconstrained = x0_map @ q
        self.A = np.ascontiguousarray(A.toarray())
        cols = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
        self._flat = A.indices.astype(np.int64) * A.shape[1] + cols
        self.nnz_A = A.nnz
        self.q = np.array(q, dtype=float)
        self.l = np.array(l, dtype=float)
        self.u = np.array(u, dtype=float)
        self.n, self.m = A.shape[1], A.shape[0]
        n, m = self.n, self.m
        self._Q = np.zeros((n, n), order="F")  # columns 0..k-1: orthonormal basis of G_W
        self._R = np.zeros((n, n), order="F")  # leading k x k: upper triangular
        self._lam = np.zeros(n)
        self._viol = np.empty((2, m))
        self._lbm = np.empty(m)
        self._ubm = np.empty(m)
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
        mag = np.abs(y)
        rows = np.flatnonzero(mag > 1e-9)
        # strongest first: a seed row depending on earlier ones is the weaker one
        rows = rows[np.argsort(-mag[rows], kind="stable")]
        self._warm = (rows, np.where(y[rows] < 0.0, 1.0, -1.0))

    def solve(self) -> QpResult:
        t0 = time.perf_counter()
        try:
            x, y, status, iters = self._solve(t0)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            x, y, status, iters = np.full(self.n, np.nan), np.full(self.m, np.nan), ERROR, 0
        return QpResult(x, y, status, iters, (time.perf_counter() - t0) * 1e3)

    # -- phase 0 -----------------------------------------------------------------

    def _seed(self, x_unc: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Working-set rows and signs (equalities first, then the warm rows), n_eq."""
        l, u = self.l, self.u
        eq_rows = np.flatnonzero(l == u)
        n_eq = len(eq_rows)
        if self._warm is None:
            return eq_rows, np.ones(n_eq), n_eq
        wr, ws = self._warm
        bound = np.where(ws > 0, l[wr], u[wr])
        ok = np.isfinite(bound) & (l[wr] != u[wr])
        return (np.concatenate([eq_rows, wr[ok]]), np.concatenate([np.ones(n_eq), ws[ok]]),
                n_eq)

    def _normals(self, rows: np.ndarray, sign: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed rows N (k, n), G = L^-1 N' (n, k) and bounds b (k,)."""
        N = self.A[rows]
        N *= sign[:, None]
        b = np.where(sign > 0, self.l[rows], -self.u[rows])
        return N, self.Linv @ N.T, b

    def _drop_choice(self, R: np.ndarray, lam: np.ndarray, n_eq: int, j: int) -> int:
        """Which seed row to drop while the seed's multipliers are not all >= 0.

        Dropping row c of an equality-constrained working set changes the other
        multipliers to ``lam - lam_c Minv[:, c] / Minv[c, c]`` (``Minv = (G'G)^-1 =
        R^-1 R^-T``), so every inequality row is tried at once: a row whose removal
        leaves all others non-negative (the most negative such), else the negative
        row leaving the least negative minimum. A single wrong row in the seed (a
        face of the speed polygon left behind by a turn, whose own multiplier may
        even be positive) then leaves alone instead of dragging its neighbours out
        with it; ``j`` (the most negative) is the answer when nothing is better.
        """
        tol = self.tol
        k = len(lam)
        Ri = _dtrtrs(R, np.eye(k))[0]
        Minv = Ri @ Ri[n_eq:].T  # (k, k - n_eq) columns of (R'R)^-1
        cand = np.arange(k - n_eq)
        dM = Minv[n_eq + cand, cand]
        if not np.all(dM > 0.0):
            return j
        after = lam[:, None] - Minv * (lam[n_eq:] / dM)[None, :]
        after[n_eq + cand, cand] = 0.0
        worst = after[n_eq:].min(axis=0)
        ok = np.flatnonzero(worst >= -tol)
        if len(ok):
            return n_eq + int(ok[np.argmin(lam[n_eq:][ok])])
        neg = np.flatnonzero(lam[n_eq:] < -tol)
        best = int(neg[np.argmax(worst[neg])])
        return n_eq + best if worst[best] > worst[j - n_eq] else j

    # -- solve -------------------------------------------------------------------

    def _solve(self, t0: float) -> tuple[np.ndarray, np.ndarray, str, int]:
        A, l, u, LinvT = self.A, self.l, self.u, self.LinvT
        n, tol = self.n, self.tol
        x_unc = self.x0_map @ self.q
        rows, sign, n_eq = self._seed(x_unc)
        k = len(rows)
        lam_b = self._lam
        G = N = b = None
        if k > n:  # more rows than variables: keep the equalities and the first ones
            rows, sign, k = rows[:n], sign[:n], n
        fast = False
        if k:
            N, G, b = self._normals(rows, sign)
            U, info = _dpotrf(G.T @ G, lower=0, clean=1, overwrite_a=1)
            dg = np.diag(U) if info == 0 else None
            # G'G squares the condition number: a pivot below ~sqrt(eps) cannot tell a
            # dependent seed from a poorly conditioned one, which Householder QR can.
            if dg is not None and dg.min() > _CHOL_PIVOT * max(1.0, float(dg.max())):
                z = _dtrtrs(U, b - N @ x_unc, trans=1)[0]
                lam = _dtrtrs(U, z)[0]
                fast = k == n_eq or float(lam[n_eq:].min()) >= -tol
        lbm, ubm, V = self._lbm, self._ubm, self._viol
        if fast:
            x = x_unc + LinvT @ (G @ lam)
            ax = A @ x
            lbm[:] = l
            ubm[:] = u
            lbm[rows[sign > 0]] = -_INF
            ubm[rows[sign < 0]] = _INF
            np.subtract(lbm, ax, out=V[0])
            np.subtract(ax, ubm, out=V[1])
            pf = int(V.argmax())
            thr = tol * (1.0 + float(np.abs(x).max()))
            if V.flat[pf] <= thr:
                return x, self._duals(rows, sign, lam), SOLVED, 0
        # Factorise the working set (Householder) and make it dual feasible.
        Qb, Rb = self._Q, self._R
        while k:
            qr, tau, _, _ = _dgeqrf(G)
            dr = np.abs(np.diag(qr[:k, :k]))
            keep = dr > _PIVOT * max(1.0, float(dr.max()))
            if keep.all():
                break
            if not keep[:n_eq].all():
                raise np.linalg.LinAlgError("dependent equality rows")
            # seed rows in the span of earlier ones leave
            rows, sign, N, G, b = rows[keep], sign[keep], N[keep], G[:, keep], b[keep]
            k = len(rows)
        if k:
            Rb[:k, :k] = np.triu(qr[:k, :k])
            Qb[:, :k] = _dorgqr(qr, tau)[0]
            # R lam = R^-T (b - N x_unc) on the current rows
            rhs = b - N @ x_unc
            while True:
                R = Rb[:k, :k]
                if k == 0:  # every seed row left
                    lam = np.zeros(0)
                    break
                lam = _dtrtrs(R, _dtrtrs(R, rhs, trans=1)[0])[0]
                if k == n_eq:
                    break
                j = n_eq + int(np.argmin(lam[n_eq:]))
                if lam[j] >= -tol:
                    break
                j = self._drop_choice(R, lam, n_eq, j)
                Q1, R1 = sla.qr_delete(Qb[:, :k], R, j, 1, "col", check_finite=False)
                k -= 1
                Qb[:, :k] = Q1[:, :k]  # k == n: qr_delete answers in full mode
                Rb[:k, :k] = R1[:k, :k]
                rows = np.delete(rows, j)
                sign = np.delete(sign, j)
                rhs = np.delete(rhs, j)
            # x = x_unc + L^-T G lam with G = Q R
            x = x_unc + LinvT @ (Qb[:, :k] @ (Rb[:k, :k] @ lam))
            lam_b[:k] = lam
        else:
            x = x_unc.copy()
        rows_l = rows.tolist()
        sign_l = sign.tolist()
        lbm[:] = l
        ubm[:] = u
        for r_, g_ in zip(rows_l, sign_l, strict=True):
            if g_ > 0:
                lbm[r_] = -_INF
            else:
                ubm[r_] = _INF
        thr = tol * (1.0 + float(np.abs(x).max()))
        return self._loop(t0, x, rows_l, sign_l, n_eq, thr)

    def _loop(self, t0: float, x: np.ndarray, rows: list, sign: list, n_eq: int,
              thr: float) -> tuple[np.ndarray, np.ndarray, str, int]:
        """The dual active-set iterations from a dual-feasible (x, W)."""
        A, l, u, LinvT = self.A, self.l, self.u, self.LinvT
        m, tol = self.m, self.tol
        Qb, Rb, lam, lbm, ubm, V = self._Q, self._R, self._lam, self._lbm, self._ubm, self._viol
        max_iter, limit = self.max_iter, self.time_limit
        iters = 0
        k = len(rows)
        # Rows in y-space (g_i' = a_i' L^-T) and their inverse norms: the entering row is
        # the one farthest from feasibility in y-space (distance, not residual), which
        # measured fewer iterations on the MPC loop (p99 161 -> 122 with 4 pedestrians).
        AL = A @ LinvT
        inv = np.sqrt(np.einsum("ij,ij->i", AL, AL))
        np.maximum(inv, 1e-12, out=inv)
        np.divide(1.0, inv, out=inv)
        W = np.empty_like(V)
        while True:
            ax = A @ x
            np.subtract(lbm, ax, out=V[0])
            np.subtract(ax, ubm, out=V[1])
            np.multiply(V, inv, out=W)
            pf = int(W.argmax())
            if V.flat[pf] <= thr:
                pf = int(V.argmax())  # a tiny row's large residual, scaled down
                # the tolerance scales with |x|, which shrinks from a cold start's x_unc
                thr = tol * (1.0 + float(np.abs(x).max()))
                if V.flat[pf] <= thr:
                    return x, self._duals(rows, sign, lam[:k]), SOLVED, iters
            if pf < m:
                p, sp_, s_p = pf, 1.0, -float(V[0, pf])
                d = AL[p].copy()
            else:
                p, sp_, s_p = pf - m, -1.0, -float(V[1, pf - m])
                d = -AL[p]
            dd = float(d @ d)
            up = 0.0
            while True:
                iters += 1
                if iters > max_iter:
                    return x, self._duals(rows, sign, lam[:k]), MAX_ITER, max_iter
                if time.perf_counter() - t0 > limit:
                    return x, self._duals(rows, sign, lam[:k]), TIME_LIMIT, iters
                if k:
                    Q = Qb[:, :k]
                    w = Q.T @ d
                    dperp = d - Q @ w
                    nz = float(dperp @ dperp)
                    if nz < 0.5 * dd:  # cancellation: one re-orthogonalisation pass
                        w2 = Q.T @ dperp
                        dperp -= Q @ w2
                        w += w2
                        nz = float(dperp @ dperp)
                    r = _dtrtrs(Rb[:k, :k], w)[0]  # R r = w
                else:
                    dperp, nz = d, dd
                t1 = -s_p / nz if nz > 1e-20 * max(1.0, dd) else _INF
                jd, t2 = -1, _INF
                if k > n_eq:  # ratio test over the inequalities with r_j > 0
                    rr = r[n_eq:]
                    ratio = np.where(rr > 1e-12, lam[n_eq:k], _INF)
                    ratio /= np.maximum(rr, 1e-12)
                    j = int(ratio.argmin())
                    if ratio[j] < _INF:
                        t2 = float(ratio[j])
                        jd = n_eq + j
                if t1 == _INF and t2 == _INF:
                    return x, self._duals(rows, sign, lam[:k]), INFEASIBLE, iters
                if t1 <= t2:  # full step: p joins the working set
                    x += t1 * (LinvT @ dperp)
                    if k:
                        lam[:k] -= t1 * r
                    lam[k] = up + t1
                    rho = np.sqrt(nz)
                    Qb[:, k] = dperp / rho
                    if k:
                        Rb[:k, k] = w
                        Rb[k, :k] = 0.0
                    Rb[k, k] = rho
                    rows.append(p)
                    sign.append(sp_)
                    if sp_ > 0:
                        lbm[p] = -_INF
                    else:
                        ubm[p] = _INF
                    k += 1
                    break
                # partial step: the blocking row leaves
                if t1 < _INF:
                    x += t2 * (LinvT @ dperp)
                    s_p += t2 * nz
                lam[:k] -= t2 * r
                up += t2
                rj = rows[jd]
                if sign[jd] > 0:
                    lbm[rj] = l[rj]
                else:
                    ubm[rj] = u[rj]
                del rows[jd], sign[jd]
                lam[jd:k - 1] = lam[jd + 1:k]
                k -= 1
                if k:
                    Q1, R1 = sla.qr_delete(Qb[:, :k + 1], Rb[:k + 1, :k + 1], jd, 1, "col",
                                           check_finite=False)
                    Qb[:, :k] = Q1[:, :k]
                    Rb[:k, :k] = R1[:k, :k]

    def _duals(self, rows: list | np.ndarray, sign: list | np.ndarray,
               lam: np.ndarray) -> np.ndarray:
        y = np.zeros(self.m)
        if len(rows):
            y[np.asarray(rows)] = -np.asarray(sign) * lam
        return y
