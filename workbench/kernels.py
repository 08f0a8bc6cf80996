"""Watch numba compile the core's kernels, so the GUI can say so.

The core's hot loops are ``numba.njit(cache=True)`` kernels: on a machine whose numba
cache is empty their first use compiles them (tens of seconds of CPU), then they load
from the cache. numba announces every real compilation as a ``"numba:compile"`` event
(cache loads are not announced); :class:`CompileWatch` listens to them in every thread
and keeps the count, the compile time (outermost compilations only) and the function
being compiled, and tells a callback when a compilation starts. The workbench does not
compile the MPC kernels in a background thread while the first plan runs: numba
compiles under one global lock holding the GIL, and the measured A/B showed no steady
gain (``docs/performance.md``, workbench).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

#: What a compile in a core package is reported as.
AREAS = {"hawheel_core.rrt": "planner kernels", "hawheel_core.mpc": "MPC kernels"}
FIRST_RUN = "first run on this machine or after an update; cached afterwards"


def area_of(module: str) -> str:
    """The kind of kernel a function of ``module`` is (``"kernels"`` if not the core's)."""
    for prefix, name in AREAS.items():
        if module.startswith(prefix):
            return name
    return "kernels"


class CompileWatch:
    """Counts numba compilations (all threads) and reports each outermost start.

    ``on_start(area, function)`` is called in the compiling thread; keep it short."""

    def __init__(self, on_start: Callable[[str, str], None] | None = None) -> None:
        self.on_start = on_start
        self.count = 0
        self.seconds = 0.0
        self.current: str | None = None
        self.area: str | None = None
        self._depth = 0
        self._t0 = 0.0
        self._lock = threading.Lock()
        self._listener = None

    def install(self) -> CompileWatch:
        """Register with numba (no-op if numba is missing or already registered)."""
        if self._listener is not None:
            return self
        try:
            from numba.core import event
        except ImportError:
            return self
        watch = self

        class _Listener(event.Listener):
            def on_start(self, ev) -> None:  # noqa: N805 (numba's signature)
                watch._start(ev.data.get("dispatcher") if isinstance(ev.data, dict) else None)

            def on_end(self, ev) -> None:
                watch._end()

        self._listener = _Listener()
        event.register("numba:compile", self._listener)
        return self

    def uninstall(self) -> None:
        if self._listener is None:
            return
        from numba.core import event

        event.unregister("numba:compile", self._listener)
        self._listener = None

    @property
    def compiling(self) -> bool:
        return self._depth > 0

    def _start(self, dispatcher) -> None:
        fn = getattr(dispatcher, "py_func", None)
        module = getattr(fn, "__module__", "") or ""
        name = f"{module.rsplit('.', 1)[-1]}.{getattr(fn, '__name__', '?')}"
        with self._lock:
            self._depth += 1
            if self._depth > 1:
                return
            self._t0 = time.perf_counter()
            self.count += 1
            self.current, self.area = name, area_of(module)
        if self.on_start is not None:
            self.on_start(self.area, name)

    def _end(self) -> None:
        with self._lock:
            self._depth = max(self._depth - 1, 0)
            if self._depth == 0:
                self.seconds += time.perf_counter() - self._t0
                self.current = None
