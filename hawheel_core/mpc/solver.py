"""QP backends behind one workspace interface (``mpc.qp``; the only module importing osqp).

A :class:`QpWorkspace` is set up once with ``P`` (upper triangle, CSC, sorted
indices), ``q``, ``A`` (CSC, sorted indices, explicit zeros kept), ``l``, ``u``;
afterwards only values change (``update(q=, l=, u=, Ax=)``, ``Ax`` in the CSC data
order of the setup's ``A``), so the sparsity never changes. ``warm_start(x, y)`` seeds
the next solve; ``solve()`` returns a :class:`QpResult` and never raises.

Backends (:data:`BACKENDS`, chosen by ``MpcParams.backend``): ``activeset`` (default,
``mpc.activeset``: dense dual active set, exact answers, an infeasibility certificate)
and ``osqp`` (:class:`OsqpWorkspace`, OSQP 1.x ADMM kept warm, :data:`OSQP_DEFAULTS`).
Why these settings and that default: ``docs/performance.md`` (QP backends).
"""

from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from hawheel_core.mpc.qp import (  # noqa: F401 - the interface, re-exported
    ERROR,
    INACCURATE,
    INFEASIBLE,
    MAX_ITER,
    SOLVED,
    TIME_LIMIT,
    QpResult,
    QpWorkspace,
)

#: OSQP settings used by default (measured on the benchmark; see the module docstring).
OSQP_DEFAULTS: dict = {
    "verbose": False,
    "eps_abs": 1e-4,
    "eps_rel": 1e-4,
    "eps_prim_inf": 1e-5,
    "eps_dual_inf": 1e-5,
    "polishing": False,
    "adaptive_rho": True,
    "adaptive_rho_interval": 25,
    "check_termination": 5,
    "check_dualgap": False,
    "scaling": 10,
    "rho": 0.1,
    "warm_starting": True,
}


_STATUS = {
    osqp.SolverStatus.OSQP_SOLVED: SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE: INACCURATE,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE: INFEASIBLE,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE: INFEASIBLE,
    osqp.SolverStatus.OSQP_DUAL_INFEASIBLE: INFEASIBLE,
    osqp.SolverStatus.OSQP_DUAL_INFEASIBLE_INACCURATE: INFEASIBLE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED: MAX_ITER,
    osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED: TIME_LIMIT,
}


class OsqpWorkspace(QpWorkspace):
    """OSQP 1.x kept warm; ``max_iter`` and ``time_limit`` [s] are hard caps."""

    def __init__(self, max_iter: int = 4000, time_limit: float = 0.02,
                 **settings: object) -> None:
        self.settings = dict(OSQP_DEFAULTS)
        self.settings.update(settings)
        self.settings["max_iter"] = int(max_iter)
        self.settings["time_limit"] = float(time_limit)
        self._solver: osqp.OSQP | None = None
        self.n_setups = 0
        self.n = 0
        self.m = 0
        self.nnz_A = 0

    def setup(self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray,
              u: np.ndarray) -> None:
        if not (P.has_sorted_indices and A.has_sorted_indices):
            raise ValueError("P and A must have sorted indices (the update order depends on it)")
        self._solver = osqp.OSQP()
        self._solver.setup(P, q, A, l, u, **self.settings)
        self.n_setups += 1
        self.n, self.m, self.nnz_A = A.shape[1], A.shape[0], A.nnz
        self._Pd = np.array(P.data, dtype=float)  # upper triangle, CSC data order
        self._Pcol = np.diff(P.indptr)
        self._Prow = np.asarray(P.indices, dtype=np.int64)
        self._block_at: tuple | None = None
        self._Pdiag = np.asarray(P.indptr[:-1], dtype=np.int64)  # a 1-entry column's entry
        rows = np.bincount(P.indices, minlength=self.n)  # entries in each row of the triangle
        diag = P.diagonal()
        self._separable = (self._Pcol == 1) & (rows == 1) & (diag > 0.0)

    def update_diagonal(self, index: np.ndarray, values: np.ndarray) -> None:
        """Separable columns only; OSQP refactorises when a value changes."""
        assert self._solver is not None, "setup first"
        idx = np.asarray(index, dtype=np.int64)
        vals = np.asarray(values, dtype=float)
        if not self._separable[idx].all() or not (vals > 0.0).all():
            raise ValueError("update_diagonal: separable columns and positive values only")
        at = self._Pdiag[idx]
        if np.array_equal(self._Pd[at], vals):
            return
        self._Pd[at] = vals
        self._solver.update(Px=self._Pd)

    def update_block(self, block: np.ndarray) -> None:
        """The leading block's entries of ``P``'s pattern (set up with all of them); OSQP
        refactorises."""
        assert self._solver is not None, "setup first"
        b = np.asarray(block, dtype=float)
        k = len(b)
        if self._block_at is None or len(self._block_at[0]) != k * (k + 1) // 2:
            cols = np.repeat(np.arange(self.n), self._Pcol)
            at = np.flatnonzero(cols < k)
            join = (cols >= k) & (self._Prow < k)
            if len(at) != k * (k + 1) // 2 or join.any():
                raise ValueError("update_block: P's pattern must hold the whole leading "
                                 "block's triangle and nothing joining it to the rest")
            self._block_at = (at, self._Prow[at], cols[at])
        at, r, c = self._block_at
        self._Pd[at] = b[r, c]
        self._solver.update(Px=self._Pd)

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, Ax: np.ndarray | None = None) -> None:
        assert self._solver is not None, "setup first"
        kw: dict = {}
        if q is not None:
            kw["q"] = q
        if l is not None:
            kw["l"] = l
        if u is not None:
            kw["u"] = u
        if Ax is not None:
            if len(Ax) != self.nnz_A:
                raise ValueError("Ax must keep the sparsity given at setup")
            kw["Ax"] = Ax
        self._solver.update(**kw)

    def warm_start(self, x: np.ndarray | None, y: np.ndarray | None) -> None:
        assert self._solver is not None, "setup first"
        self._solver.warm_start(x=x, y=y)

    def solve(self, max_iter: int | None = None) -> QpResult:
        """``max_iter`` is ignored: OSQP 1.1 reports an iterate capped by
        ``update_settings(max_iter=)`` as solved (no step budget with this backend)."""
        t0 = time.perf_counter()
        try:
            assert self._solver is not None, "setup first"
            res = self._solver.solve(raise_error=False)
            status = _STATUS.get(res.info.status_val, ERROR)
            x, y, iters = np.array(res.x), np.array(res.y), int(res.info.iter)
        except Exception:  # noqa: BLE001 - a solver failure must never stop the loop
            status, x, y, iters = ERROR, np.full(self.n, np.nan), np.full(self.m, np.nan), 0
        return QpResult(x, y, status, iters, (time.perf_counter() - t0) * 1e3)


BACKENDS = ("osqp", "activeset")


def make_workspace(backend: str, max_iter: int, time_limit: float,
                   **settings: object) -> QpWorkspace:
    """A backend by name (see :data:`BACKENDS`); ``settings`` override its defaults."""
    if backend == "osqp":
        return OsqpWorkspace(max_iter=max_iter, time_limit=time_limit, **settings)
    if backend == "activeset":
        from hawheel_core.mpc.activeset import ActiveSetWorkspace

        return ActiveSetWorkspace(max_iter=min(max_iter, 1000), time_limit=time_limit,
                                  **settings)  # type: ignore[arg-type]
    raise ValueError(f"unknown QP backend {backend!r} (available: {', '.join(BACKENDS)})")
