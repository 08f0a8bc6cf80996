"""``edges.row_runs`` (chunked over primitives) against a per-primitive reference."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.rrt.edges import geometry as edges  # row_runs reads its RUN_CHUNK


def reference_runs(indptr: np.ndarray, cells: np.ndarray) -> list[list[tuple[int, int, int]]]:
    """Per primitive, its runs (y, x0, x1) in (y, x) order, from a plain sort."""
    out = []
    for a, b in zip(indptr[:-1], indptr[1:], strict=True):
        c = sorted((int(y), int(x)) for x, y in cells[a:b])
        runs: list[tuple[int, int, int]] = []
        for y, x in c:
            if runs and runs[-1][0] == y and runs[-1][2] == x - 1:
                runs[-1] = (y, runs[-1][1], x)
            else:
                runs.append((y, x, x))
        out.append(runs)
    return out


def random_csr(rng: np.random.Generator, n: int, shuffle: bool):
    counts = rng.integers(0, 30, size=n)
    counts[rng.random(n) < 0.2] = 0          # empty primitives, also first / last
    counts[0] = counts[-1] = 0
    cells, ptr = [], [0]
    for k in counts:
        # distinct cells in a small window, sorted by (y, x) (the footprint module lists
        # cells by (x, y) and the edge model passes them as (y, x))
        flat = rng.choice(49, size=int(k), replace=False)
        c = np.stack([flat // 7 - 3, flat % 7 - 3], axis=1)
        c = c[np.lexsort((c[:, 0], c[:, 1]))]
        if shuffle:
            c = rng.permutation(c)
        cells.append(c)
        ptr.append(ptr[-1] + int(k))
    return np.array(ptr, dtype=np.int64), np.concatenate(cells).astype(np.int16)


@pytest.mark.parametrize("shuffle", [False, True])
@pytest.mark.parametrize("chunk", [1, 7, 40, 1 << 20])
def test_row_runs_match_reference_in_any_chunking(monkeypatch, shuffle: bool, chunk: int):
    rng = np.random.default_rng(3 + shuffle)
    indptr, cells = random_csr(rng, 60, shuffle)
    monkeypatch.setattr(edges, "RUN_CHUNK", chunk)
    calls = []
    run_ptr, y, x0, x1, order, start = edges.row_runs(indptr, cells,
                                                      release=lambda: calls.append(1))
    nonempty = int((np.diff(indptr) > 0).sum())   # release after every (non-empty) chunk
    assert len(calls) == nonempty if chunk == 1 else 1 <= len(calls) <= nonempty
    want = reference_runs(indptr, cells)
    assert run_ptr.tolist() == np.cumsum([0] + [len(r) for r in want]).tolist()
    got = list(zip(y.tolist(), x0.tolist(), x1.tolist(), strict=True))
    assert got == [r for runs in want for r in runs]
    perm = np.arange(cells.shape[0]) if order.size == 0 else order
    assert sorted(perm.tolist()) == list(range(cells.shape[0]))
    sc = cells[perm]
    # each run's first sorted cell is its start, and runs tile the sorted cells
    assert np.array_equal(sc[start][:, 1], y) and np.array_equal(sc[start][:, 0], x0)
    lens = np.diff(np.append(start, cells.shape[0]))
    assert np.array_equal(lens, x1 - x0 + 1)
    assert (order.size == 0) == (not shuffle or bool(np.all(perm == np.arange(perm.size))))


def test_row_runs_without_cells():
    run_ptr, y, *_ = edges.row_runs(np.zeros(4, dtype=np.int64), np.zeros((0, 2), np.int16))
    assert run_ptr.tolist() == [0, 0, 0, 0] and y.size == 0
