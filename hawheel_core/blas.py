"""One BLAS thread for small dense algebra (threadpoolctl).

The MPC's QP and the TPBVP's SLSQP work on tiny matrices; a threaded OpenBLAS then
only waits for busy cores (figures in ``docs/performance.md``). :func:`single_threaded`
limits every loaded BLAS (numpy's and scipy's bundled copies) to one thread for a
``with`` block and restores the previous counts after the last overlapping block ends;
:func:`pin_single_thread` does it for the rest of the process (database-build workers,
which parallelise over processes instead). Both are process-wide.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_depth = 0
_limits = None
_blas: ThreadpoolController | None = None
_pinned = False


def _loaded_blas() -> ThreadpoolController:
    """The loaded BLAS libraries (numpy's and scipy's loaded first; found once: the
    scan of the process's libraries costs tens of ms)."""
    global _blas
    if _blas is None:
        import numpy  # noqa: F401
        import scipy.linalg  # noqa: F401

        _blas = ThreadpoolController().select(user_api="blas")
    return _blas


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run the block with every loaded BLAS on one thread.

    Nested or concurrent blocks (two simulations in two threads) share one setting:
    the counts are saved by the first block to enter and restored by the last to leave.
    """
    global _depth, _limits
    blas = _loaded_blas()
    with _lock:
        if _depth == 0:
            _limits = blas.limit(limits=1)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _limits is not None:
                _limits.restore_original_limits()
                _limits = None


def pin_single_thread() -> None:
    """Every loaded BLAS on one thread for the rest of the process (once)."""
    global _pinned
    if not _pinned:
        import scipy.optimize  # noqa: F401  (SLSQP's LAPACK)

        ThreadpoolController().select(user_api="blas").limit(limits=1)
        _pinned = True
