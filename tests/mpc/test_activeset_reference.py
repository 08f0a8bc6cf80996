"""The compiled active-set backend equals the numpy implementation it replaced.

``NumpyActiveSet`` is ``hawheel_core/mpc/activeset.py`` as of commit 6e4a733 (numpy and
scipy calls, Householder seed, ``scipy.linalg.qr_delete``), frozen here as the oracle.
The compiled kernels (``mpc.askernel``) must give the same statuses and the same x (the
QPs are strictly convex: x is unique; rounding differs, so up to 1e-8) on random QPs
(equalities, one-sided and duplicated rows, zero rows, infeasible ones, any warm start)
and on the QPs of a real closed loop (4 and 10 crossing pedestrians, as
``benchmarks/mpc_step.py``), including the ones that need 100+ iterations. Also:
bitwise determinism, chunked = unchunked iterations, the caps and statuses.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.linalg.lapack import dgeqrf as _dgeqrf
from scipy.linalg.lapack import dorgqr as _dorgqr
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dtrtrs as _dtrtrs

from hawheel_core import blas
from hawheel_core.bench.crossing import advance_pedestrians, crossing_loop
from hawheel_core.mpc import activeset, askernel
from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc.activeset import ActiveSetWorkspace
from hawheel_core.mpc.solver import (
    ERROR,
    INFEASIBLE,
    MAX_ITER,
    SOLVED,
    TIME_LIMIT,
    OsqpWorkspace,
    QpResult,
    QpWorkspace,
)
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command
from tests.mpc.qps import check_kkt, random_qp

# --- the oracle: mpc/activeset.py as of 6e4a733 ------------------------------------

_INF = np.inf
_PIVOT = 1e-8  # relative pivot of R below which a working-set row counts as dependent
_CHOL_PIVOT = 1e-6  # relative pivot of chol(G'G) below which the seed goes to QR


class NumpyActiveSet(QpWorkspace):
    """``mpc.activeset.ActiveSetWorkspace`` as of commit 6e4a733 (numpy/scipy, before
    the compiled kernels), unchanged: the oracle of the tests below."""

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


# --- tests -------------------------------------------------------------------------


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """The numpy oracle's tiny BLAS calls wait for busy cores when threaded."""
    with blas.single_threaded():
        yield


def _pair(Pd, q, A, l, u, max_iter: int = 500, time_limit: float = 100.0):
    out = []
    for cls in (NumpyActiveSet, ActiveSetWorkspace):
        ws = cls(max_iter=max_iter, time_limit=time_limit)
        ws.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
        out.append(ws)
    return out


def _same(a: QpResult, b: QpResult, atol: float = 1e-8) -> None:
    assert a.status == b.status
    if a.status == SOLVED:
        np.testing.assert_allclose(b.x, a.x, atol=atol, rtol=0.0)


@pytest.mark.parametrize("seed", range(24))
def test_random_qps_equal_the_numpy_solver_and_osqp(seed: int) -> None:
    """Cold and random warm starts (wrong rows, wrong sides, rows with infinite
    bounds, more rows than variables): same status and x as the numpy solver, KKT."""
    rng = np.random.default_rng(100 + seed)
    n, m = int(rng.integers(3, 21)), int(rng.integers(5, 61))
    n_eq = int(rng.integers(0, min(3, n - 1) + 1))
    Pd, q, A, l, u = random_qp(rng, n, m, n_eq=n_eq, dup=int(rng.integers(0, 3)),
                                zero=int(rng.integers(0, 2)))
    q *= rng.choice([1.0, 10.0])  # far unconstrained optimum: many active rows
    old, new = _pair(Pd, q, A, l, u)
    cold_o, cold_n = old.solve(), new.solve()
    _same(cold_o, cold_n)
    assert cold_n.status == SOLVED
    check_kkt(Pd, q, A, l, u, cold_n.x, cold_n.y)
    ref = OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=200000,
                        time_limit=100.0)
    ref.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
    np.testing.assert_allclose(cold_n.x, ref.solve().x, atol=1e-5)
    for _ in range(5):
        y = np.zeros(m)
        pick = rng.choice(m, int(rng.integers(1, m + 1)), replace=False)
        y[pick] = rng.choice([-1.0, 1.0], len(pick)) * rng.uniform(0.1, 10.0, len(pick))
        for ws in (old, new):
            ws.warm_start(None, y)
        ro, rn = old.solve(), new.solve()
        _same(ro, rn)
        np.testing.assert_allclose(rn.x, cold_n.x, atol=1e-7)
        check_kkt(Pd, q, A, l, u, rn.x, rn.y)
    # the exact active set as warm start: no iteration
    new.warm_start(cold_n.x, cold_n.y)
    again = new.solve()
    assert again.status == SOLVED and again.iters == 0


@pytest.mark.parametrize("seed", range(8))
def test_infeasible_qps_are_reported_by_both(seed: int) -> None:
    """A row pushed outside what the others allow (a'x >= b with b above max a'x
    over the feasible set), a zero row with l > 0, contradicting duplicates."""
    rng = np.random.default_rng(200 + seed)
    n, m = int(rng.integers(3, 12)), int(rng.integers(8, 30))
    Pd, q, A, l, u = random_qp(rng, n, m)
    kind = seed % 3
    if kind == 0:  # a copy of row 0 whose interval lies above row 0's
        A = np.vstack([A, A[:1]])
        hi0 = u[0] if np.isfinite(u[0]) else l[0] + 1.0
        u[0] = hi0
        l, u = np.append(l, hi0 + 0.5), np.append(u, np.inf)
    elif kind == 1:  # 0 >= 0.1
        A = np.vstack([A, np.zeros((1, n))])
        l, u = np.append(l, 0.1), np.append(u, np.inf)
    else:  # x_0 >= 1 and x_0 <= -1 through two rows
        e = np.zeros((2, n))
        e[:, 0] = 1.0
        A = np.vstack([A, e])
        l, u = np.append(l, [1.0, -np.inf]), np.append(u, [np.inf, -1.0])
    old, new = _pair(Pd, q, A, l, u)
    ro, rn = old.solve(), new.solve()
    assert ro.status == rn.status == INFEASIBLE
    assert not rn.usable and np.all(np.isfinite(rn.x))


def test_dependent_equalities_give_an_error_status_not_an_exception() -> None:
    rng = np.random.default_rng(5)
    Pd, q, A, l, u = random_qp(rng, 6, 10)
    A[1] = A[0]
    l[0] = u[0] = l[1] = u[1] = 0.0
    old, new = _pair(Pd, q, A, l, u)
    ro, rn = old.solve(), new.solve()
    assert ro.status == rn.status == ERROR
    assert np.all(np.isnan(rn.x)) and not rn.usable


class _Recorder(QpWorkspace):
    """Delegates to the controller's workspace and records what it is given."""

    def __init__(self, inner: QpWorkspace, log: list) -> None:
        self.inner, self.log, self.cur = inner, log, {}

    @property
    def n_setups(self) -> int:  # type: ignore[override]
        return self.inner.n_setups

    def setup(self, P, q, A, l, u) -> None:
        self.log.append(("setup", (P.copy(), q.copy(), A.copy(), l.copy(), u.copy())))
        self.inner.setup(P, q, A, l, u)

    def update(self, q=None, l=None, u=None, Ax=None) -> None:
        self.cur = {"q": np.array(q), "l": np.array(l), "u": np.array(u), "Ax": np.array(Ax)}
        self.inner.update(q=q, l=l, u=u, Ax=Ax)

    def warm_start(self, x, y) -> None:
        self.cur["y"] = None if y is None else np.array(y)
        self.inner.warm_start(x, y)

    def solve(self) -> QpResult:
        res = self.inner.solve()
        self.log.append(("solve", self.cur, res.iters))
        return res


def _closed_loop_qps(monkeypatch, n_peds: int, steps: int) -> list:
    """The QPs of benchmarks/mpc_step.py's loop (crossing pedestrians, chair circling
    an 8 m square), in order: ("setup", args) and ("solve", inputs, iterations)."""
    log: list = []
    make = ctl.make_workspace
    monkeypatch.setattr(ctl, "make_workspace",
                        lambda *a, **k: _Recorder(make(*a, **k), log))
    rng = np.random.default_rng(0)
    # The wall-clock cap lifted: a loaded machine must not change the recorded QPs. The QPs
    # of the controller's own rows (no passing-side candidates, whose extra solves per step
    # change the recorded sequence; their QPs have the same structure).
    params, vp = MpcParams(time_limit=100.0, passing_people=0), VehicleParams()
    loop = crossing_loop(n_peds, rng)
    ws = ctl.make_controller(params, vp, loop.waypoints)
    pose, ped, vel = loop.pose, loop.ped_pos, loop.ped_vel
    for _ in range(steps):
        out = ctl.controller_step(ws, pose, 0.0, ctl.Obstacles(ped_pos=ped, ped_vel=vel))
        v, w = saturate_command(out.v, out.w, vp)
        ctl.notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, params.tau)
        ped = advance_pedestrians(ped, vel, params.tau)
    return log


def _replay(log: list, cls, **kw):
    out, ws = [], None
    for entry in log:
        if entry[0] == "setup":
            ws = cls(max_iter=1000, time_limit=100.0, **kw)
            ws.setup(*entry[1])
            continue
        r = entry[1]
        ws.update(q=r["q"], l=r["l"], u=r["u"], Ax=r["Ax"])
        ws.warm_start(None, r["y"])
        out.append(ws.solve())
    return out


@pytest.mark.parametrize(("n_peds", "steps"), [(4, 230), (10, 150)])
def test_closed_loop_qps_equal_the_numpy_solver(monkeypatch, n_peds: int, steps: int) -> None:
    """Recorded MPC QPs (warm-started from the shifted previous answer), among them
    ones needing 100+ add/drop iterations: same statuses, same x."""
    log = _closed_loop_qps(monkeypatch, n_peds, steps)
    iters = np.array([e[2] for e in log if e[0] == "solve"])
    assert np.count_nonzero(iters > 100) >= 4  # the p99 kind of step is covered
    old = _replay(log, NumpyActiveSet)
    new = _replay(log, ActiveSetWorkspace)
    for a, b in zip(old, new, strict=True):
        _same(a, b, atol=1e-7)
    # iteration counts: the same method, rounding may flip a rare tie
    io, inew = np.array([r.iters for r in old]), np.array([r.iters for r in new])
    assert np.mean(io == inew) > 0.9
    assert abs(int(inew.sum()) - int(io.sum())) < 0.05 * io.sum()
    # bitwise determinism and chunking: fresh workspaces, the clock read after every
    # iteration or never, give the same bits
    hard = np.argsort(-inew)[:5]
    again = _replay(log, ActiveSetWorkspace)
    monkeypatch.setattr(activeset, "CHUNK", 1)
    chunk1 = _replay(log, ActiveSetWorkspace)
    monkeypatch.setattr(activeset, "CHUNK", 10**6)
    whole = _replay(log, ActiveSetWorkspace)
    for other in (again, chunk1, whole):
        for i in range(len(new)):
            assert other[i].status == new[i].status and other[i].iters == new[i].iters
            assert np.array_equal(other[i].x, new[i].x) and np.array_equal(other[i].y, new[i].y)
    assert all(new[i].iters > 50 for i in hard)


def test_caps_statuses_and_warm_up() -> None:
    rng = np.random.default_rng(9)
    Pd, q, A, l, u = random_qp(rng, 30, 120)
    q *= 10.0
    cold = _pair(Pd, q, A, l, u)[1].solve()
    assert cold.status == SOLVED and cold.iters > 2 * activeset.CHUNK
    # a wall-clock cap of 0 s stops after the first chunk of iterations
    capped = _pair(Pd, q, A, l, u, time_limit=0.0)[1].solve()
    assert capped.status == TIME_LIMIT and capped.iters == activeset.CHUNK
    assert not capped.usable and np.all(np.isfinite(capped.x))
    few = _pair(Pd, q, A, l, u, max_iter=7)[1].solve()
    assert few.status == MAX_ITER and few.iters == 7
    # the kernels were compiled when the workspace was set up, not in the first solve
    assert activeset._warmed and askernel.iterate.signatures and askernel.seed.signatures


def test_non_finite_data_gives_an_error_status() -> None:
    rng = np.random.default_rng(11)
    Pd, q, A, l, u = random_qp(rng, 8, 20)
    new = _pair(Pd, q, A, l, u)[1]
    q2 = q.copy()
    q2[3] = np.nan
    new.update(q=q2)
    res = new.solve()
    assert res.status == ERROR and not res.usable
    new.update(q=q)  # and it recovers with good data
    assert new.solve().status == SOLVED
