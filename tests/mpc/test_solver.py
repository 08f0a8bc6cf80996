"""The warm QP workspace (mpc.solver)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from hawheel_core.mpc.activeset import ActiveSetWorkspace
from hawheel_core.mpc.solver import (
    INFEASIBLE,
    MAX_ITER,
    SOLVED,
    OsqpWorkspace,
    make_workspace,
)


def _box_qp(rng: np.random.Generator, n: int = 6):
    """min 1/2 x' D x + q' x, lo <= x <= hi (D diagonal): solution clip(-q/D)."""
    d = rng.uniform(1.0, 3.0, n)
    q = rng.normal(size=n)
    P = sp.csc_matrix(np.diag(d))
    A = sp.csc_matrix(np.eye(n))
    lo, hi = -0.2 * np.ones(n), 0.3 * np.ones(n)
    return d, q, P, A, lo, hi


def test_box_qp_known_answer_and_in_place_update() -> None:
    rng = np.random.default_rng(0)
    d, q, P, A, lo, hi = _box_qp(rng)
    ws = OsqpWorkspace(eps_abs=1e-8, eps_rel=1e-8, polishing=True, time_limit=100.0)
    ws.setup(P, q, A, lo, hi)
    res = ws.solve()
    assert res.status == SOLVED and res.usable
    np.testing.assert_allclose(res.x, np.clip(-q / d, lo, hi), atol=1e-6)
    # New values, same pattern: scale the constraint rows by 2 (bounds scaled too).
    q2 = rng.normal(size=len(q))
    ws.update(q=q2, l=2 * lo, u=2 * hi, Ax=2.0 * A.data)
    ws.warm_start(res.x, res.y)
    res2 = ws.solve()
    np.testing.assert_allclose(res2.x, np.clip(-q2 / d, lo, hi), atol=1e-6)
    assert ws.n_setups == 1


def test_update_rejects_a_changed_pattern() -> None:
    rng = np.random.default_rng(1)
    _, q, P, A, lo, hi = _box_qp(rng)
    ws = make_workspace("osqp", 100, 1.0)
    ws.setup(P, q, A, lo, hi)
    with pytest.raises(ValueError):
        ws.update(Ax=np.ones(A.nnz + 1))


def test_unsorted_indices_rejected() -> None:
    P = sp.csc_matrix(np.eye(2))
    A = sp.csc_matrix((np.array([1.0, 1.0]), np.array([1, 0]), np.array([0, 2, 2])),
                      shape=(2, 2))
    A.has_sorted_indices = False
    with pytest.raises(ValueError):
        OsqpWorkspace().setup(P, np.zeros(2), A, -np.ones(2), np.ones(2))


def test_infeasible_and_iteration_cap_do_not_raise() -> None:
    P = sp.csc_matrix(np.eye(1))
    A = sp.csc_matrix(np.array([[1.0], [1.0]]))
    ws = OsqpWorkspace(time_limit=100.0)
    ws.setup(P, np.zeros(1), A, np.array([1.0, -np.inf]), np.array([np.inf, -1.0]))
    res = ws.solve()
    assert res.status == INFEASIBLE and not res.usable
    rng = np.random.default_rng(2)
    _, q, P, A, lo, hi = _box_qp(rng)
    ws = OsqpWorkspace(max_iter=1, eps_abs=1e-12, eps_rel=1e-12, check_termination=1,
                       time_limit=100.0)
    ws.setup(P, q, A, lo, hi)
    res = ws.solve()
    assert res.status == MAX_ITER and not res.usable and res.iters == 1


def test_unknown_backend() -> None:
    with pytest.raises(ValueError, match="unknown QP backend"):
        make_workspace("nope", 10, 1.0)


def _random_qp(rng: np.random.Generator, n: int = 8, m: int = 14):
    """Strictly convex QP with a known interior point x0 (so it is feasible)."""
    M = rng.normal(size=(n, n))
    Pd = M @ M.T + 0.5 * np.eye(n)
    q = rng.normal(size=n) * 3.0
    A = rng.normal(size=(m, n))
    x0 = rng.normal(size=n) * 0.1
    ax0 = A @ x0
    l = ax0 - rng.uniform(0.05, 0.5, m)
    u = ax0 + rng.uniform(0.05, 0.5, m)
    l[::4] = -np.inf  # some one-sided rows
    u[1::5] = np.inf
    return sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u


def test_active_set_matches_osqp_on_random_qps() -> None:
    rng = np.random.default_rng(9)
    for _ in range(20):
        P, q, A, l, u = _random_qp(rng)
        exact = ActiveSetWorkspace(time_limit=100.0)
        exact.setup(P, q, A, l, u)
        res = exact.solve()
        ref = OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=100000,
                            time_limit=100.0)
        ref.setup(P, q, A, l, u)
        r2 = ref.solve()
        assert res.status == SOLVED and r2.usable
        np.testing.assert_allclose(res.x, r2.x, atol=1e-6)
        # KKT: stationarity with OSQP's sign convention, complementarity.
        Pd = P.toarray() + np.triu(P.toarray(), 1).T
        np.testing.assert_allclose(Pd @ res.x + q + A.T @ res.y, 0.0, atol=1e-8)
        ax = A @ res.x
        assert np.all(ax >= l - 1e-9) and np.all(ax <= u + 1e-9)
        assert np.all(np.abs(res.y[res.y > 0] * (u - ax)[res.y > 0]) < 1e-8)
        assert np.all(np.abs(res.y[res.y < 0] * (ax - l)[res.y < 0]) < 1e-8)
        # Warm start from its own active set: no iteration needed.
        exact.warm_start(res.x, res.y)
        again = exact.solve()
        assert again.iters == 0
        np.testing.assert_allclose(again.x, res.x, atol=1e-9)


def test_active_set_box_equalities_and_infeasibility() -> None:
    rng = np.random.default_rng(3)
    d, q, P, A, lo, hi = _box_qp(rng)
    ws = ActiveSetWorkspace(time_limit=100.0)
    ws.setup(P, q, A, lo, hi)
    np.testing.assert_allclose(ws.solve().x, np.clip(-q / d, lo, hi), atol=1e-12)
    lo2, hi2 = lo.copy(), hi.copy()
    lo2[2] = hi2[2] = 0.05  # an equality row
    ws.update(l=lo2, u=hi2)
    ws.warm_start(None, None)
    x = ws.solve().x
    assert x[2] == pytest.approx(0.05)
    P1 = sp.csc_matrix(np.eye(1))
    A1 = sp.csc_matrix(np.array([[1.0], [1.0]]))
    ws = ActiveSetWorkspace(time_limit=100.0)
    ws.setup(P1, np.zeros(1), A1, np.array([1.0, -np.inf]), np.array([np.inf, -1.0]))
    res = ws.solve()
    assert res.status == INFEASIBLE and not res.usable
    with pytest.raises(ValueError, match="positive definite"):
        ActiveSetWorkspace().setup(sp.csc_matrix(np.zeros((2, 2))), np.zeros(2),
                                   sp.csc_matrix(np.eye(2)), -np.ones(2), np.ones(2))
