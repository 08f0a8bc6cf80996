"""Return freed big arrays to the system at once (glibc ``mallopt``), for planning.

glibc raises its mmap threshold to the size of each big block freed (up to 32 MiB), so
later arrays of a few MiB come from the heap, which only shrinks from its top: the
temporaries of building the database, the edge model and the bounds would stay in the
process's RSS. Setting the threshold (and the heap trim threshold) once turns that
off: every array of 128 KiB or more is mapped and unmapped on its own (the planner's
hot loops allocate none, so speed is unchanged). ``trim()`` (``malloc_trim``) hands the
free pages of the build threads' arenas back once the build is over. Process-wide and
idempotent; a no-op where ``mallopt`` is missing (not glibc). Figures:
``docs/performance.md``.
"""

from __future__ import annotations

import ctypes

#: glibc's ``mallopt`` parameters.
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
#: Bytes: arrays at least this big are mapped on their own (glibc's initial value).
THRESHOLD = 128 * 1024
_DONE = False


def release_freed_memory() -> bool:
    """Fix glibc's mmap and trim thresholds at ``THRESHOLD`` (once per process); True if
    they were set now."""
    global _DONE
    if _DONE:
        return False
    _DONE = True
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, THRESHOLD)) & bool(
        mallopt(M_TRIM_THRESHOLD, THRESHOLD))


def trim() -> bool:
    """Give the free pages of every malloc arena back to the system (``malloc_trim(0)``);
    False where it is missing."""
    try:
        malloc_trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return False
    malloc_trim.argtypes = (ctypes.c_size_t,)
    malloc_trim.restype = ctypes.c_int
    return bool(malloc_trim(0))
