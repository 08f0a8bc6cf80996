"""Worker processes that stop when the parent is interrupted (issue 21 item 5).

``ProcessPoolExecutor`` used as ``with ... as ex`` waits for every queued task on the
way out, so Ctrl-C during a parallel build seemed ignored until the whole build had
run, and a SIGTERM to the parent left the workers behind. :func:`process_pool` is the
same executor, but on any exception (``KeyboardInterrupt``, the CLI's SIGTERM
exception, an error) it cancels the queued tasks and terminates the workers, then
re-raises. Workers ignore SIGINT: a Ctrl-C in a terminal goes to the whole process
group, and only the parent should decide (no traceback per worker). SIGTERM ends a
worker at once (the default action): a forked worker would otherwise inherit the CLI's
handler, which raises in the worker when :func:`stop_pool` terminates it, and
multiprocessing prints that as a traceback.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

#: Set once a pool was stopped by an exception: its manager thread may hold a lock the
#: interrupt broke, and the interpreter's exit would wait on it for ever (seen with
#: SIGTERM arriving inside ``submit``); the CLI then ends with ``os._exit`` after its
#: clean-up (see ``cli.main``).
STOPPED: list[bool] = []


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def stop_pool(ex: ProcessPoolExecutor, timeout: float = 5.0) -> None:
    """Cancel the queued tasks and end the workers now (SIGTERM, then SIGKILL)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout)
            if p.is_alive():
                p.kill()
                p.join(1.0)


@contextlib.contextmanager
def process_pool(max_workers: int | None = None, mp_context: Any = None
                 ) -> Iterator[ProcessPoolExecutor]:
    """A ``ProcessPoolExecutor`` whose workers are stopped at once if the body raises."""
    ex = ProcessPoolExecutor(max_workers=max_workers, mp_context=mp_context,
                             initializer=_worker_init)
    try:
        yield ex
    except BaseException:
        STOPPED.append(True)
        stop_pool(ex)
        raise
    ex.shutdown(wait=True)


__all__ = ["STOPPED", "process_pool", "stop_pool"]
