"""Single-threaded BLAS for the control loop's small dense algebra.

The MPC's QP (n ~ 50-100 variables, a few hundred rows) is far too small for a
threaded BLAS: OpenBLAS splits a matrix-vector product of more than ~10^4 entries
over its threads, and on a machine whose cores are busy the call then waits for a
descheduled helper thread. Measured on 6.1.5c (2 cores, load ~4): full MPC step p99
160 ms with OpenBLAS's 2 threads vs 4.5 ms with 1 (process CPU time 2.0 s vs 0.43 s).

:func:`single_threaded` sets every OpenBLAS loaded in the process (numpy's and
scipy's bundled copies) to one thread for the duration of a ``with`` block and
restores their previous counts afterwards. The libraries are found in
``/proc/self/maps`` and driven through their ``*_set_num_threads`` entry points
(what threadpoolctl does); where neither exists (another OS, another BLAS) it does
nothing. The setting is process-wide: other threads' BLAS calls inside the block are
single-threaded too, and overlapping blocks restore the counts only when the last
one ends.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from collections.abc import Callable, Iterator

_PREFIXES = ("openblas", "scipy_openblas")
_SUFFIXES = ("", "64_")
_handles: dict[str, tuple[Callable[[], int], Callable[[int], None]] | None] = {}


def _loaded_openblas() -> list[str]:
    """Paths of the shared objects in this process whose name mentions openblas."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = {line.split(None, 5)[-1].strip() for line in fh if "openblas" in line}
    except OSError:
        return []
    return sorted(p for p in paths if p.startswith("/"))


def _control(path: str) -> tuple[Callable[[], int], Callable[[int], None]] | None:
    if path not in _handles:
        found = None
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            lib = None
        for prefix in _PREFIXES if lib is not None else ():
            for suffix in _SUFFIXES:
                get = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
                put = getattr(lib, f"{prefix}_set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    get.restype, get.argtypes = ctypes.c_int, []
                    put.restype, put.argtypes = None, [ctypes.c_int]
                    found = (get, put)
                    break
            if found:
                break
        _handles[path] = found
    return _handles[path]


def thread_controls() -> list[tuple[Callable[[], int], Callable[[int], None]]]:
    """(get, set) thread-count functions of each distinct OpenBLAS in the process."""
    out, seen = [], set()
    for path in _loaded_openblas():
        ctl = _control(path)
        if ctl is None:
            continue
        key = ctypes.cast(ctl[1], ctypes.c_void_p).value
        if key not in seen:
            seen.add(key)
            out.append(ctl)
    return out


_lock = threading.Lock()
_depth = 0
_saved: list[tuple[Callable[[int], None], int]] = []


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run the block with every loaded OpenBLAS on one thread (see module doc).

    Nested or concurrent blocks (two simulations in two threads) share one setting:
    the counts are saved by the first block to enter and restored by the last to leave.
    """
    global _depth
    import scipy.linalg  # noqa: F401  (loads scipy's OpenBLAS, which the QP uses)

    with _lock:
        if _depth == 0:
            _saved[:] = [(put, get()) for get, put in thread_controls()]
            for put, _ in _saved:
                put(1)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for put, n in _saved:
                    put(max(1, int(n)))
                _saved.clear()
