"""Pin OpenBLAS to one thread in this process.

The SLSQP kernel calls LAPACK on tiny matrices; a multi-threaded OpenBLAS spins its
threads on every call and, on a loaded machine, slows each solve down ~50x. The
builder parallelises over processes instead, so each process uses one BLAS thread.
"""

from __future__ import annotations

import ctypes

_DONE = False
_SYMBOLS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
            "openblas_set_num_threads64_", "openblas_set_num_threads")


def single_thread_blas() -> int:
    """Set every loaded OpenBLAS to one thread; returns how many libraries were set."""
    global _DONE
    if _DONE:
        return 0
    import numpy  # noqa: F401  (load the libraries first)
    import scipy.optimize  # noqa: F401

    paths = set()
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                if "openblas" in line.lower() and ".so" in line:
                    paths.add(line.split()[-1])
    except OSError:
        return 0
    n = 0
    for p in sorted(paths):
        try:
            lib = ctypes.CDLL(p)
        except OSError:
            continue
        for sym in _SYMBOLS:
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(1)
                n += 1
                break
    _DONE = True
    return n
