"""blas.single_threaded / pin_single_thread: every loaded BLAS on one thread, restored after."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg  # noqa: F401  (both bundled OpenBLAS copies loaded)
from threadpoolctl import threadpool_info, threadpool_limits

from hawheel_core import blas


def _counts() -> list[int]:
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


@pytest.fixture
def two_threads():
    """Every BLAS on 2 threads (or fewer where the machine has fewer cores) meanwhile."""
    if not _counts():
        pytest.skip("no BLAS with thread control in this process")
    with threadpool_limits(limits=2, user_api="blas"):
        yield _counts()


def test_single_threaded_sets_and_restores(two_threads) -> None:
    with blas.single_threaded():
        assert _counts() == [1] * len(two_threads)
        a = np.random.default_rng(0).normal(size=(400, 60))
        np.testing.assert_allclose(a @ np.ones(60), a.sum(axis=1), atol=1e-12)
    assert _counts() == two_threads


def test_restored_after_an_exception(two_threads) -> None:
    with pytest.raises(RuntimeError), blas.single_threaded():
        raise RuntimeError("boom")
    assert _counts() == two_threads


def test_overlapping_blocks_restore_once_at_the_end(two_threads) -> None:
    outer = blas.single_threaded()
    inner = blas.single_threaded()
    outer.__enter__()
    inner.__enter__()
    outer.__exit__(None, None, None)  # the first block ends while the second runs
    assert _counts() == [1] * len(two_threads)
    inner.__exit__(None, None, None)
    assert _counts() == two_threads


def test_pin_single_thread_holds_for_the_process(two_threads, monkeypatch) -> None:
    monkeypatch.setattr(blas, "_pinned", False)
    blas.pin_single_thread()
    assert _counts() == [1] * len(two_threads)
    blas.pin_single_thread()  # once: a second call changes nothing
    assert _counts() == [1] * len(two_threads)
