"""The active-set kernels' rows over running sums (``askernel.product_form``).

A row of ``A`` may be evaluated through ``t = T x`` (columns chained by ``Rows.prev``,
``t_c = x_c + t_prev[c]``): the product form must give ``A x`` (checked against the
dense product), keep every row at most as long as it was, shorten rows that are running
sums to one entry per chain, and leave a QP without chains exactly as it was.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from hawheel_core.mpc import askernel as kern
from hawheel_core.mpc.activeset import ActiveSetWorkspace, mv_buffers


def _rows(A: np.ndarray, prev: np.ndarray) -> kern.Rows:
    csr = sp.csr_matrix(A)
    csr.sort_indices()
    m, n = A.shape
    ip = csr.indptr.astype(np.int64)
    rows = kern.Rows(ip, csr.indices.astype(np.int64), csr.data.astype(float), np.zeros(n),
                     np.zeros(m), np.zeros(m), prev.astype(np.int64), *mv_buffers(ip))
    kern.product_form_entry(rows)
    return rows


def _through_sums(rows: kern.Rows, x: np.ndarray) -> np.ndarray:
    """A x from the product form, by hand (t_c = x_c + t_prev[c])."""
    n = len(x)
    t = np.empty(n)
    for c in range(n):
        t[c] = x[c] + (t[rows.prev[c]] if rows.prev[c] >= 0 else 0.0)
    xt = np.concatenate([x, t])
    out = np.empty(len(rows.mv_end))
    for i in range(len(out)):
        a, b = rows.mv_indptr[i], rows.mv_end[i]
        out[i] = rows.mv_data[a:b] @ xt[rows.mv_indices[a:b]]
    return out


def _chains(n_u: int, n_extra: int) -> np.ndarray:
    """Each velocity column's predecessor in P's running sums (-1: none), as
    ``workspace.setup`` declares them: u_k's x and y follow u_(k-1)'s."""
    prev = np.full(2 * n_u + n_extra, -1)
    prev[2:2 * n_u] = np.arange(2 * n_u - 2)
    return prev


def _prefix_qp_rows(rng: np.random.Generator, n_u: int, n_extra: int, m: int) -> np.ndarray:
    """Rows like the MPC's: running sums of two interleaved inputs (position rows),
    single inputs (speed rows), differences (acceleration rows), random ones and zero
    rows, plus a few extra columns (slacks)."""
    n = 2 * n_u + n_extra
    A = np.zeros((m, n))
    for i in range(m):
        kind = i % 5
        if kind == 0:  # a position row: c_x, c_y on u_0..u_j, one slack
            j = int(rng.integers(0, n_u))
            A[i, 0:2 * j + 2:2], A[i, 1:2 * j + 2:2] = rng.normal(), rng.normal()
            A[i, 2 * n_u + int(rng.integers(0, n_extra))] = -1.0
        elif kind == 1:  # speed row
            j = int(rng.integers(0, n_u))
            A[i, 2 * j:2 * j + 2] = rng.normal(size=2)
        elif kind == 2:  # acceleration row u_j - u_(j-1)
            j = int(rng.integers(1, n_u))
            a = int(rng.integers(0, 2))
            A[i, 2 * j + a], A[i, 2 * j - 2 + a] = 1.0, -1.0
        elif kind == 3:
            A[i] = rng.normal(size=n) * (rng.random(n) < 0.4)
    return A


@pytest.mark.parametrize("seed", range(6))
def test_rows_over_running_sums_give_a_x(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_u, n_extra, m = 12, 5, 60
    n = 2 * n_u + n_extra
    prev = _chains(n_u, n_extra)
    A = _prefix_qp_rows(rng, n_u, n_extra, m)
    rows = _rows(A, prev)
    for _ in range(3):
        x = rng.normal(size=n)
        np.testing.assert_allclose(_through_sums(rows, x), A @ x, rtol=0.0, atol=1e-12)
    nnz_rows = np.diff(sp.csr_matrix(A).indptr)
    short = rows.mv_end - rows.mv_indptr[:-1]
    assert np.all(short <= nnz_rows)
    # a position row is two sums and its slack: 3 entries, whatever its length
    longer = [i for i in range(0, m, 5) if nnz_rows[i] > 3]
    assert len(longer) >= 5
    for i in longer:
        assert short[i] == 3, (i, nnz_rows[i])
        assert np.all(rows.mv_indices[rows.mv_indptr[i]:rows.mv_indptr[i] + 2] >= n)
    assert short.sum() < 0.8 * nnz_rows.sum()


def test_without_chains_the_rows_stay_as_they_are() -> None:
    rng = np.random.default_rng(3)
    A = _prefix_qp_rows(rng, 8, 3, 40)
    rows = _rows(A, np.full(A.shape[1], -1))
    for i in range(len(rows.mv_end)):
        a, b = rows.mv_indptr[i], rows.mv_end[i]
        assert np.array_equal(rows.mv_indices[a:b], rows.indices[rows.indptr[i]:rows.indptr[i + 1]])
        assert np.array_equal(rows.mv_data[a:b], rows.data[rows.indptr[i]:rows.indptr[i + 1]])


def test_rows_whose_values_changed_are_written_again() -> None:
    """Between updates only the rows whose values changed are rewritten; the form still
    gives A x for the new values (a stale row would give the old ones)."""
    rng = np.random.default_rng(8)
    n_u, n_extra, m = 10, 4, 50
    n = 2 * n_u + n_extra
    prev = _chains(n_u, n_extra)
    A = _prefix_qp_rows(rng, n_u, n_extra, m)
    rows = _rows(A, prev)
    csr = sp.csr_matrix(A)
    csr.sort_indices()
    x = rng.normal(size=n)
    for _ in range(4):
        row = int(rng.integers(0, m))
        a, b = csr.indptr[row], csr.indptr[row + 1]
        if b > a:  # a new value for one row (a position row stays one: scaled)
            rows.data[a:b] *= 1.5
            csr.data[a:b] *= 1.5
        kern.product_form_entry(rows)
        np.testing.assert_allclose(_through_sums(rows, x), csr @ x, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_chained_and_plain_solves_agree(seed: int) -> None:
    """The same QP with and without the chains declared: the same status and x (to
    rounding), about the same iterations, a KKT point."""
    rng = np.random.default_rng(40 + seed)
    n_u, n_extra, m = 10, 4, 70
    n = 2 * n_u + n_extra
    A = _prefix_qp_rows(rng, n_u, n_extra, m)
    M = rng.normal(size=(n, n))
    Pd = M @ M.T + 0.3 * np.eye(n)
    q = rng.normal(size=n) * 4.0
    x0 = rng.normal(size=n) * 0.1
    l, u = A @ x0 - rng.uniform(0.02, 0.3, m), A @ x0 + rng.uniform(0.02, 0.3, m)
    l[1::4] = -np.inf
    prev = _chains(n_u, n_extra)
    out = []
    for chains in (False, True):
        ws = ActiveSetWorkspace(time_limit=100.0)
        ws.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
        if chains:
            ws.prefix_chains(prev)
        out.append(ws.solve())
    plain, chained = out
    assert plain.status == chained.status == "solved"
    assert plain.iters > 5
    np.testing.assert_allclose(chained.x, plain.x, atol=1e-9, rtol=0.0)
    assert abs(chained.iters - plain.iters) <= 2


def test_product_form_refuses_too_small_buffers() -> None:
    csr = sp.csr_matrix(np.ones((2, 3)))
    ip = csr.indptr.astype(np.int64)
    start, end, ind, dat, seen, pcol, pdat = mv_buffers(ip)
    rows = kern.Rows(ip, csr.indices.astype(np.int64), csr.data, np.zeros(3), np.zeros(2),
                     np.zeros(2), np.array([-1, 0, 1]), start, end, ind[:csr.nnz],
                     dat[:csr.nnz], seen, pcol, pdat)
    with pytest.raises(ValueError, match="2 nnz"):
        kern.product_form(rows)


def test_bad_chains_are_refused() -> None:
    ws = ActiveSetWorkspace()
    ws.setup(sp.csc_matrix(np.eye(3)), np.zeros(3), sp.csc_matrix(np.eye(3)), -np.ones(3),
             np.ones(3))
    for prev in ([-1, 1, -1], [-1, 0], [-1, -2, 0]):
        with pytest.raises(ValueError, match="prefix chains"):
            ws.prefix_chains(np.array(prev))


def test_dots_over_the_non_zeros_equal_dots_to_the_bit() -> None:
    """``qrupdate.dots_at`` (orth's Q'd over d's non-zeros) gives ``dots``'s bits for a
    d with zeros, signed zeros and tiny entries, for every row count k."""
    from numba import njit

    from hawheel_core.mpc import qrupdate

    @njit
    def both(QT, k, v, out_a, out_b):
        at = np.empty(v.shape[0], dtype=np.int64)
        na = qrupdate.nonzeros(v, at)
        qrupdate.dots(QT, k, v, out_a)
        qrupdate.dots_at(QT, k, v, at, na, out_b)

    rng = np.random.default_rng(12)
    n = 37
    for k in range(0, 12):
        QT = rng.normal(size=(n, n))
        v = rng.normal(size=n) * np.where(rng.random(n) < 0.6, 0.0, 1.0)
        v[::7] = -0.0
        v[3] = 1e-300
        a, b = np.zeros(n), np.ones(n)
        both(QT, k, v, a, b)
        assert a[:k].tobytes() == b[:k].tobytes()
