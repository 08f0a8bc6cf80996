"""The warm QP workspace (mpc.solver)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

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
    ws = OsqpWorkspace(eps_abs=1e-8, eps_rel=1e-8, polishing=True)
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
    ws = OsqpWorkspace()
    ws.setup(P, np.zeros(1), A, np.array([1.0, -np.inf]), np.array([np.inf, -1.0]))
    res = ws.solve()
    assert res.status == INFEASIBLE and not res.usable
    rng = np.random.default_rng(2)
    _, q, P, A, lo, hi = _box_qp(rng)
    ws = OsqpWorkspace(max_iter=1, eps_abs=1e-12, eps_rel=1e-12, check_termination=1)
    ws.setup(P, q, A, lo, hi)
    res = ws.solve()
    assert res.status == MAX_ITER and not res.usable and res.iters == 1


def test_unknown_backend() -> None:
    with pytest.raises(ValueError, match="unknown QP backend"):
        make_workspace("nope", 10, 1.0)
