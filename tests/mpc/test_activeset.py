"""The dual active-set backend (mpc.activeset): KKT answers from any warm start."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from hawheel_core.mpc.activeset import ActiveSetWorkspace
from hawheel_core.mpc.solver import INFEASIBLE, MAX_ITER, SOLVED, OsqpWorkspace
from tests.mpc.qps import check_kkt, random_qp


def _ws(Pd, q, A, l, u, **kw) -> ActiveSetWorkspace:
    ws = ActiveSetWorkspace(time_limit=100.0, **kw)
    ws.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
    return ws


@pytest.mark.parametrize("seed", range(12))
def test_any_warm_start_reaches_the_same_kkt_point(seed: int) -> None:
    """Cold, exact, wrong and over-full seeds (random rows, random sides, rows
    pointing at infinite bounds, more rows than variables) give one answer."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(4, 14)), int(rng.integers(10, 40))
    Pd, q, A, l, u = random_qp(rng, n, m, n_eq=int(rng.integers(0, 3)), dup=int(rng.integers(0, 3)))
    ws = _ws(Pd, q, A, l, u)
    cold = ws.solve()
    assert cold.status == SOLVED
    check_kkt(Pd, q, A, l, u, cold.x, cold.y)
    ws.warm_start(cold.x, cold.y)
    again = ws.solve()
    assert again.iters == 0
    np.testing.assert_allclose(again.x, cold.x, atol=1e-9)
    for _ in range(6):
        y = np.zeros(m)
        pick = rng.choice(m, int(rng.integers(1, m)), replace=False)
        y[pick] = rng.choice([-1.0, 1.0], len(pick))
        ws.warm_start(None, y)
        res = ws.solve()
        assert res.status == SOLVED
        np.testing.assert_allclose(res.x, cold.x, atol=1e-7)
        check_kkt(Pd, q, A, l, u, res.x, res.y)


def test_matches_osqp_on_an_mpc_sized_problem() -> None:
    """n = 60 variables, 400 rows, many of them active (as in the 10-pedestrian loop)."""
    rng = np.random.default_rng(7)
    Pd, q, A, l, u = random_qp(rng, 60, 400)
    q *= 10.0  # pull the unconstrained optimum far out: many rows bind
    ws = _ws(Pd, q, A, l, u)
    res = ws.solve()
    assert res.status == SOLVED
    assert np.count_nonzero(res.y) > 20
    ref = OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=200000,
                        time_limit=100.0)
    ref.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
    r2 = ref.solve()
    assert r2.usable
    np.testing.assert_allclose(res.x, r2.x, atol=1e-5)
    check_kkt(Pd, q, A, l, u, res.x, res.y, tol=1e-6)
    # Perturbed data (the next receding-horizon step) from the previous active set.
    q2 = q + rng.normal(size=len(q))
    ws.update(q=q2)
    ws.warm_start(res.x, res.y)
    res2 = ws.solve()
    cold = _ws(Pd, q2, A, l, u).solve()
    assert res2.status == SOLVED and res2.iters < cold.iters
    np.testing.assert_allclose(res2.x, cold.x, atol=1e-7)


def test_caps_and_infeasibility_never_raise() -> None:
    rng = np.random.default_rng(3)
    Pd, q, A, l, u = random_qp(rng, 10, 30)
    q *= 10.0
    res = _ws(Pd, q, A, l, u, max_iter=1).solve()
    assert res.status == MAX_ITER and res.iters == 1 and not res.usable
    # x >= 1 and x <= -1 on one variable: infeasible, with a partial answer.
    A2 = np.array([[1.0], [1.0]])
    ws = _ws(np.eye(1), np.zeros(1), A2, np.array([1.0, -np.inf]), np.array([np.inf, -1.0]))
    assert ws.solve().status == INFEASIBLE
    # the same from a warm start naming both rows
    ws.warm_start(None, np.array([-1.0, 1.0]))
    assert ws.solve().status == INFEASIBLE


def test_tolerance_follows_the_answer_not_the_cold_start() -> None:
    """An exact-penalty-like variable (cost 1e9 e + e^2, e >= 0) puts the unconstrained
    minimum at e = -5e8; the rows must still hold to ~1e-9 at the answer (|x| ~ 1)."""
    rng = np.random.default_rng(5)
    n = 8
    Pd, q, A, l, u = random_qp(rng, n, 20)
    Pd = np.block([[Pd, np.zeros((n, 1))], [np.zeros((1, n)), 2.0 * np.eye(1)]])
    q = np.concatenate([q, [1e9]])
    A = np.block([[A, np.zeros((20, 1))], [np.zeros((1, n)), np.ones((1, 1))]])
    l, u = np.concatenate([l, [0.0]]), np.concatenate([u, [np.inf]])
    res = _ws(Pd, q, A, l, u).solve()
    assert res.status == SOLVED and abs(res.x[-1]) < 1e-12
    ax = A @ res.x
    assert np.all(ax >= l - 1e-9) and np.all(ax <= u + 1e-9)



def test_a_solve_cap_stops_it_and_leaves_the_next_solve_uncapped() -> None:
    """``solve(max_iter=k)`` (a step's budget, ``mpc.step_iter_budget``) stops at k
    iterations, unusable; the workspace's own cap holds again for the next solve."""
    rng = np.random.default_rng(7)
    Pd, q, A, l, u = random_qp(rng, 60, 400)
    q *= 10.0
    ws = _ws(Pd, q, A, l, u)
    full = ws.solve()
    assert full.usable and full.iters > 10
    ws.warm_start(None, np.zeros(400))
    capped = ws.solve(max_iter=5)
    assert capped.status == MAX_ITER and not capped.usable and capped.iters == 5
    ws.warm_start(None, np.zeros(400))
    again = ws.solve(max_iter=full.iters)
    assert again.usable and again.iters == full.iters
    np.testing.assert_allclose(again.x, full.x, atol=1e-12)


def _near_parallel_qp(rng: np.random.Generator, n: int = 16, groups: int = 8, size: int = 8):
    """Strictly convex QP whose rows come in groups of nearly parallel normals (a
    person's rows at neighbouring horizon steps: ``a + 0.02 k b``), the unconstrained
    minimiser beyond most of them: many near-degenerate rows active at the optimum."""
    M = rng.normal(size=(n, n))
    Pd = M @ M.T + 0.3 * np.eye(n)
    q = rng.normal(size=n) * 4.0
    xu = -np.linalg.solve(Pd, q)
    rows, lo = [], []
    for _ in range(groups):
        a, b = rng.normal(size=n), rng.normal(size=n)
        for k in range(size):
            ak = a + 0.02 * k * b
            rows.append(ak)
            lo.append(ak @ xu + rng.uniform(0.1, 1.0) * np.linalg.norm(ak))
    A = np.array(rows)
    l = np.array(lo)
    u = np.full(len(l), np.inf)
    return Pd, q, A, l, u


@pytest.mark.parametrize("seed", range(6))
def test_near_parallel_rows_reach_osqps_optimum(seed: int) -> None:
    """Groups of nearly parallel rows, cold and warm from a wrong working set: the KKT
    point, OSQP's x (tight tolerances, polished), and no add/drop cycling (the
    iterations stay within a few times the rows that end up active)."""
    rng = np.random.default_rng(100 + seed)
    Pd, q, A, l, u = _near_parallel_qp(rng)
    ws = _ws(Pd, q, A, l, u, max_iter=1000)
    cold = ws.solve()
    assert cold.status == SOLVED
    check_kkt(Pd, q, A, l, u, cold.x, cold.y, tol=1e-6)
    active = int(np.count_nonzero(np.abs(cold.y) > 1e-9))
    assert active >= 4  # the degenerate kind of problem
    assert cold.iters <= 3 * active
    ref = OsqpWorkspace(max_iter=200000, time_limit=100.0, eps_abs=1e-10, eps_rel=1e-10,
                        polishing=True)
    ref.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
    rr = ref.solve()
    np.testing.assert_allclose(cold.x, rr.x, atol=1e-5)
    y = np.where(rng.random(len(l)) < 0.3, -rng.random(len(l)), 0.0)
    ws.warm_start(None, y)
    warm = ws.solve()
    assert warm.status == SOLVED
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-8)


@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_a_separable_diagonal_update_equals_a_new_setup(backend: str) -> None:
    """``update_diagonal`` on slack-like columns (only their diagonal in P, some inside
    a prefix chain's span, as the MPC's position slacks) gives the answer of a workspace
    set up with the changed P; a coupled column is refused."""
    rng = np.random.default_rng(5)
    n, m, k = 14, 30, 4
    Pd, q, A, l, u = random_qp(rng, n, m)
    sep = np.arange(n - k, n)  # make the last k columns separable
    Pd[sep, :] = 0.0
    Pd[:, sep] = 0.0
    Pd[sep, sep] = rng.uniform(1.0, 5.0, k)
    new = Pd.copy()
    new[sep[1:3], sep[1:3]] = [0.03, 40.0]

    def make(P):
        if backend == "osqp":
            ws = OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=200000,
                               time_limit=100.0)
            ws.setup(sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(A), l, u)
            return ws
        ws = _ws(P, q, A, l, u)
        ws.prefix_chains(np.r_[-1, np.arange(n - k - 1), np.full(k, -1)])
        return ws

    ws, ref = make(Pd), make(new)
    first = ws.solve()
    ws.update_diagonal(sep, new[sep, sep])
    ws.warm_start(first.x, first.y)
    got, want = ws.solve(), ref.solve()
    assert got.status == want.status == SOLVED
    np.testing.assert_allclose(got.x, want.x, atol=1e-9 if backend == "activeset" else 1e-6)
    check_kkt(new, q, A, l, u, got.x, got.y)
    if backend == "activeset":
        for a, b in zip(ws._fac, ref._fac, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-15, atol=0.0)
    with pytest.raises(ValueError, match="separable"):
        ws.update_diagonal(np.array([0]), np.array([2.0]))


@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_a_gathered_update_equals_the_update_of_the_gathered_data(backend: str) -> None:
    """``update_gathered(q, l, u, values, perm)`` leaves the workspace as ``update(q=, l=,
    u=, Ax=values[perm])`` does, to the bit (the same answer from the same warm start),
    also after ``perm`` is replaced by another permutation object."""
    rng = np.random.default_rng(8)
    n, m = 12, 26
    Pd, q, A, l, u = random_qp(rng, n, m)
    Acsc = sp.csc_matrix(A)
    nnz = Acsc.nnz

    def make():
        ws = (_ws(Pd, q, Acsc, l, u) if backend == "activeset"
              else OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, time_limit=100.0))
        if backend == "osqp":
            ws.setup(sp.csc_matrix(np.triu(Pd)), q, Acsc, l, u)
        return ws

    a, b = make(), make()
    for trial in range(3):
        perm = rng.permutation(nnz + 5)[:nnz] if trial < 2 else rng.permutation(nnz)
        values = rng.normal(size=perm.max() + 1)
        values[perm] = Acsc.data * rng.uniform(0.5, 1.5, nnz)  # the pattern's entries
        q2, l2, u2 = q + rng.normal(size=n), l - 0.1, u + 0.1
        a.update_gathered(q2, l2, u2, values, perm)
        b.update(q=q2, l=l2, u=u2, Ax=values[perm])
        if backend == "activeset":
            for x, y in zip(a._rows_t, b._rows_t, strict=True):
                assert np.array_equal(x, y, equal_nan=True)
        ra, rb = a.solve(), b.solve()
        assert ra.status == rb.status == SOLVED
        assert np.array_equal(ra.x, rb.x)
    with pytest.raises(ValueError, match="sparsity"):
        a.update_gathered(q, l, u, values, perm[:-1])

