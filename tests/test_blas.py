"""blas.single_threaded: every loaded OpenBLAS on one thread inside, restored after."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core import blas


def test_single_threaded_sets_and_restores() -> None:
    import scipy.linalg  # noqa: F401  (both bundled OpenBLAS copies loaded)

    ctls = blas.thread_controls()
    if not ctls:
        pytest.skip("no OpenBLAS with thread control in this process")
    for _, put in ctls:
        put(2)
    want = [get() for get, _ in ctls]  # 2, or fewer where the machine has fewer cores
    with blas.single_threaded():
        assert [get() for get, _ in blas.thread_controls()] == [1] * len(ctls)
        a = np.random.default_rng(0).normal(size=(400, 60))
        np.testing.assert_allclose(a @ np.ones(60), a.sum(axis=1), atol=1e-12)
    assert [get() for get, _ in ctls] == want


def test_restored_after_an_exception() -> None:
    ctls = blas.thread_controls()
    before = [get() for get, _ in ctls]
    with pytest.raises(RuntimeError), blas.single_threaded():
        raise RuntimeError("boom")
    assert [get() for get, _ in ctls] == before


def test_overlapping_blocks_restore_once_at_the_end() -> None:
    ctls = blas.thread_controls()
    if not ctls:
        pytest.skip("no OpenBLAS with thread control in this process")
    before = [get() for get, _ in ctls]
    outer = blas.single_threaded()
    inner = blas.single_threaded()
    outer.__enter__()
    inner.__enter__()
    outer.__exit__(None, None, None)  # the first block ends while the second runs
    assert all(get() == 1 for get, _ in ctls)
    inner.__exit__(None, None, None)
    assert [get() for get, _ in ctls] == before
