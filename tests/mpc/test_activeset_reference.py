"""The compiled active-set backend gives the stored answers.

``data/activeset_qps.npz`` (written by ``make_reference_data.py``) holds QPs with their
expected statuses and x: 24 random QPs (equalities, one-sided and duplicated rows, zero
rows) with cold and random warm starts, and the QPs of a real closed loop (4 and 10
crossing pedestrians, as ``benchmarks/mpc_step.py``), including ones that need 100+
iterations. The answers were equal to the numpy implementation the kernels replaced
when stored. The QPs are strictly convex, so x is
unique: rounding may differ (up to 1e-8) and a KKT check backs each answer. Also:
infeasible and dependent QPs, bitwise determinism, chunked = unchunked iterations, the
caps and statuses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from hawheel_core import blas
from hawheel_core.mpc import activeset, askernel
from hawheel_core.mpc.activeset import ActiveSetWorkspace
from hawheel_core.mpc.solver import (
    ERROR,
    INFEASIBLE,
    MAX_ITER,
    SOLVED,
    TIME_LIMIT,
    OsqpWorkspace,
)
from hawheel_core.params import MpcParams
from tests.mpc.make_reference_data import LOOPS, RANDOM_QPS, replay
from tests.mpc.qps import check_kkt, random_qp

DATA = dict(np.load(Path(__file__).resolve().parent / "data" / "activeset_qps.npz"))


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """Tiny BLAS calls wait for busy cores when threaded."""
    with blas.single_threaded():
        yield


def _workspace(Pd, q, A, l, u, max_iter: int = 500, time_limit: float = 100.0):
    ws = ActiveSetWorkspace(max_iter=max_iter, time_limit=time_limit)
    ws.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
    return ws


@pytest.mark.parametrize("seed", range(RANDOM_QPS))
def test_random_qps_give_the_stored_answers_and_osqps(seed: int) -> None:
    """Cold and random warm starts (wrong rows, wrong sides, rows with infinite
    bounds, more rows than variables): the stored status and x, KKT, OSQP's x."""
    Pd, q, A, l, u, ys = (DATA[f"qp{seed}_{k}"] for k in ("Pd", "q", "A", "l", "u", "ys"))
    status, xs = DATA[f"qp{seed}_status"], DATA[f"qp{seed}_x"]
    assert len(status) == len(ys) + 1 and np.all(status == SOLVED)
    ws = _workspace(Pd, q, A, l, u)
    cold = ws.solve()
    assert cold.status == SOLVED
    np.testing.assert_allclose(cold.x, xs[0], atol=1e-8, rtol=0.0)
    check_kkt(Pd, q, A, l, u, cold.x, cold.y)
    ref = OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, polishing=True, max_iter=200000,
                        time_limit=100.0)
    ref.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
    np.testing.assert_allclose(cold.x, ref.solve().x, atol=1e-5)
    for j, y in enumerate(ys, start=1):
        ws.warm_start(None, y)
        r = ws.solve()
        assert r.status == SOLVED
        np.testing.assert_allclose(r.x, xs[j], atol=1e-8, rtol=0.0)
        np.testing.assert_allclose(r.x, cold.x, atol=1e-7)
        check_kkt(Pd, q, A, l, u, r.x, r.y)
    # the exact active set as warm start: no iteration
    ws.warm_start(cold.x, cold.y)
    again = ws.solve()
    assert again.status == SOLVED and again.iters == 0


@pytest.mark.parametrize("seed", range(8))
def test_infeasible_qps_are_reported(seed: int) -> None:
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
    rn = _workspace(Pd, q, A, l, u).solve()
    assert rn.status == INFEASIBLE
    assert not rn.usable and np.all(np.isfinite(rn.x))


def test_dependent_equalities_give_an_error_status_not_an_exception() -> None:
    rng = np.random.default_rng(5)
    Pd, q, A, l, u = random_qp(rng, 6, 10)
    A[1] = A[0]
    l[0] = u[0] = l[1] = u[1] = 0.0
    rn = _workspace(Pd, q, A, l, u).solve()
    assert rn.status == ERROR
    assert np.all(np.isnan(rn.x)) and not rn.usable


@pytest.mark.parametrize("n_peds", [n for n, _ in LOOPS])
def test_closed_loop_qps_give_the_stored_answers(monkeypatch, n_peds: int) -> None:
    """Recorded MPC QPs (warm-started from the shifted previous answer), among them
    ones needing 100+ add/drop iterations: the stored statuses and x."""
    pre = f"loop{n_peds}_"
    status, xs, iters = DATA[pre + "status"], DATA[pre + "x"], DATA[pre + "iters"]
    assert np.count_nonzero(iters > 100) >= 4  # the p99 kind of step is covered
    new = replay(DATA, pre)
    for i, r in enumerate(new):
        assert r.status == status[i], i
        if r.status == SOLVED:
            np.testing.assert_allclose(r.x, xs[i], atol=1e-7, rtol=0.0, err_msg=str(i))
    # iteration counts: stored with the y-space entering rule (|L^-1 a_i|); the x-space
    # rule (|a_i|) takes about as many on these sparse loops (its gain is in dense
    # crowds, ``docs/performance.md``), never many more
    inew = np.array([r.iters for r in new])
    assert inew.sum() <= 1.02 * iters.sum()
    assert np.percentile(inew, 99) <= 1.1 * np.percentile(iters, 99)
    # bitwise determinism and chunking: fresh workspaces, the clock read after every
    # iteration or never, give the same bits
    hard = np.argsort(-inew)[:5]
    again = replay(DATA, pre)
    monkeypatch.setattr(activeset, "CHUNK", 1)
    chunk1 = replay(DATA, pre)
    monkeypatch.setattr(activeset, "CHUNK", 10**6)
    whole = replay(DATA, pre)
    for other in (again, chunk1, whole):
        for i in range(len(new)):
            assert other[i].status == new[i].status and other[i].iters == new[i].iters
            assert np.array_equal(other[i].x, new[i].x) and np.array_equal(other[i].y, new[i].y)
    assert all(new[i].iters > 50 for i in hard)


class _Chained(ActiveSetWorkspace):
    """The backend as the controller sets it up: P's velocities chained into positions
    (``workspace.setup``)."""

    def setup(self, P, q, A, l, u) -> None:  # noqa: E741
        super().setup(P, q, A, l, u)
        horizon = MpcParams().horizon
        assert sp.csr_matrix(A)[horizon - 1].indices[:2 * horizon].tolist() == list(
            range(2 * horizon))  # the stored loops' last position row sums every input
        prev = np.full(self.n, -1)
        prev[2:2 * horizon] = np.arange(2 * horizon - 2)
        self.prefix_chains(prev)


@pytest.mark.parametrize("n_peds", [n for n, _ in LOOPS])
def test_closed_loop_qps_over_running_sums_give_the_stored_answers(n_peds: int) -> None:
    """The position rows evaluated through P's positions (``prefix_chains``): the stored
    statuses and x, about the same iterations."""
    pre = f"loop{n_peds}_"
    status, xs = DATA[pre + "status"], DATA[pre + "x"]
    plain, chained = replay(DATA, pre), replay(DATA, pre, _Chained)
    for i, r in enumerate(chained):
        assert r.status == status[i], i
        if r.status == SOLVED:
            np.testing.assert_allclose(r.x, xs[i], atol=1e-7, rtol=0.0, err_msg=str(i))
    it_plain = np.array([r.iters for r in plain])
    it_chained = np.array([r.iters for r in chained])
    assert abs(int(it_chained.sum()) - int(it_plain.sum())) <= 0.02 * it_plain.sum()


def test_caps_statuses_and_warm_up() -> None:
    rng = np.random.default_rng(9)
    Pd, q, A, l, u = random_qp(rng, 30, 120)
    q *= 10.0
    cold = _workspace(Pd, q, A, l, u).solve()
    assert cold.status == SOLVED and cold.iters > 2 * activeset.CHUNK
    # a wall-clock cap of 0 s stops after the first chunk of iterations
    capped = _workspace(Pd, q, A, l, u, time_limit=0.0).solve()
    assert capped.status == TIME_LIMIT and capped.iters == activeset.CHUNK
    assert not capped.usable and np.all(np.isfinite(capped.x))
    few = _workspace(Pd, q, A, l, u, max_iter=7).solve()
    assert few.status == MAX_ITER and few.iters == 7
    # the kernels were compiled when the workspace was set up, not in the first solve
    assert activeset._warmed and askernel.iterate.signatures and askernel.seed.signatures


def test_non_finite_data_gives_an_error_status() -> None:
    rng = np.random.default_rng(11)
    Pd, q, A, l, u = random_qp(rng, 8, 20)
    new = _workspace(Pd, q, A, l, u)
    q2 = q.copy()
    q2[3] = np.nan
    new.update(q=q2)
    res = new.solve()
    assert res.status == ERROR and not res.usable
    new.update(q=q)  # and it recovers with good data
    assert new.solve().status == SOLVED


def _dense_loops(ws: ActiveSetWorkspace) -> None:
    """``ws`` with the kernels' dense loops: every entry of L^-1's triangle, of L^-T's
    and of T L^-T in the patterns, and no four-slot rows (the arithmetic before
    ``askernel.pattern`` and ``Rows.pk_col``)."""
    n = ws.n
    ws._fac = ws._fac._replace(lrows=askernel.pattern(np.tril(np.ones((n, n)))),
                               lcols=askernel.pattern(np.triu(np.ones((n, n)))),
                               trows=askernel.pattern(np.ones((n, n))))
    ws._rows_t.pk_col[:, 0] = -1


@pytest.mark.parametrize("n_peds", [n for n, _ in LOOPS])
def test_skipping_exact_zeros_gives_the_dense_loops_bits(n_peds: int) -> None:
    """The recorded closed-loop QPs (P's running sums declared as the controller does)
    solved with the sparse patterns of L^-1 and the four-slot rows, and with the dense
    loops: the same x, y and iterations to the bit, from the same warm starts."""
    pre = f"loop{n_peds}_"
    m, n = (int(v) for v in DATA[f"{pre}shape"])
    P = sp.csc_matrix((DATA[f"{pre}P_data"], DATA[f"{pre}P_indices"], DATA[f"{pre}P_indptr"]),
                      shape=(n, n))
    A = sp.csc_matrix((DATA[f"{pre}A_data"], DATA[f"{pre}A_indices"], DATA[f"{pre}A_indptr"]),
                      shape=(m, n))
    n_u = 2 * MpcParams().horizon
    prev = np.where((np.arange(n) >= 2) & (np.arange(n) < n_u), np.arange(n) - 2, -1)
    pair = []
    for _ in range(2):
        ws = ActiveSetWorkspace(max_iter=1000, time_limit=100.0)
        ws.setup(P, DATA[f"{pre}q0"], A, DATA[f"{pre}l0"], DATA[f"{pre}u0"])
        ws.prefix_chains(prev)
        pair.append(ws)
    sparse, dense = pair
    assert len(sparse._fac.lrows) - n - 1 < 0.5 * n * (n + 1) / 2  # the patterns skip
    assert (sparse._rows_t.pk_col[:, 0] >= 0).sum() > m // 2  # most rows in four slots
    iters = 0
    for i in range(len(DATA[f"{pre}q"])):
        got = []
        for ws in pair:
            ws.update(q=DATA[f"{pre}q"][i], l=DATA[f"{pre}l"][i], u=DATA[f"{pre}u"][i],
                      Ax=DATA[f"{pre}Ax"][i])
            if ws is dense:
                _dense_loops(ws)
            ws.warm_start(None, DATA[f"{pre}y"][i])
            got.append(ws.solve())
        a, b = got
        assert a.status == b.status and a.iters == b.iters
        assert a.x.tobytes() == b.x.tobytes() and a.y.tobytes() == b.y.tobytes()
        iters += a.iters
    assert iters > 500


def test_a_new_leading_block_renews_the_patterns() -> None:
    """``update_block`` with a block that joins what the set-up one kept apart (P's x and
    y components, as ``mpc.turn_cost`` does): the patterns follow, so the solve equals one
    set up with that block from the start (a stale pattern skips the new entries)."""
    rng = np.random.default_rng(5)
    k, n, m = 12, 18, 40
    split = np.zeros((n, n))
    for par in (0, 1):  # x and y components apart in the leading block
        M = rng.normal(size=(k // 2, k // 2))
        split[par:k:2, par:k:2] = M @ M.T + 0.5 * np.eye(k // 2)
    split[k:, k:] = np.diag(rng.uniform(1.0, 2.0, n - k))
    M = rng.normal(size=(k, k))
    block = M @ M.T + 0.5 * np.eye(k)
    joined = split.copy()
    joined[:k, :k] = block
    A = rng.normal(size=(m, n))
    q = rng.normal(size=n) * 4.0
    l, u = -rng.uniform(0.02, 0.3, m), rng.uniform(0.02, 0.3, m)
    prev = np.where((np.arange(n) >= 2) & (np.arange(n) < k), np.arange(n) - 2, -1)
    out = []
    for P, new in ((split, block), (joined, None)):
        ws = _workspace(P, q, A, l, u)
        ws.prefix_chains(prev)
        if new is not None:
            ws.update_block(new)
        out.append(ws.solve())
    got, want = out
    assert got.status == want.status == SOLVED and want.iters > 5
    np.testing.assert_allclose(got.x, want.x, atol=1e-9, rtol=0.0)
