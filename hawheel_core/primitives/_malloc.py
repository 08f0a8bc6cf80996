"""Return freed big arrays to the system at once (glibc ``mallopt``), for planning.

glibc serves an allocation of at least ``M_MMAP_THRESHOLD`` bytes (128 KiB at start)
with its own ``mmap`` and unmaps it when freed. But when such a block is freed, glibc
raises the threshold to that block's size (up to 32 MiB): later arrays of a few MiB then
come from the heap, which only shrinks from its top, so the temporaries of building the
database, the edge model and the bounds stay in the process's RSS after they are freed
(~10 MB of a plan on 6.2a). Setting the threshold (and the heap trim threshold) once
turns that adjustment off: every array of 128 KiB or more is mapped and unmapped on its
own. The planner's hot loops allocate no such arrays, so speed is unchanged.

Threads (the swept-cell build's two workers) also get malloc arenas of their own, whose
freed small blocks stay resident after the threads are done (~15 MB after a fresh
build): ``trim()`` (``malloc_trim``) hands the free pages of every arena back once the
build is over.

Process-wide and idempotent; a no-op where ``mallopt`` is missing (not glibc).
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
