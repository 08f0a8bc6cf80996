"""``hawheel_core.workers``: pool workers stopped by the parent end quietly."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: A parent with a Python SIGTERM handler that raises (as ``hawheel_core.cli`` installs),
#: forked workers busy or idle, then the pool stopped as an interrupt stops it.
SCRIPT = textwrap.dedent("""
    import signal, sys, time
    from hawheel_core import workers

    def raising(signum, frame):
        raise KeyboardInterrupt()

    signal.signal(signal.SIGTERM, raising)

    def task(x):
        time.sleep(x)
        return x

    try:
        with workers.process_pool(2) as ex:
            ex.submit(task, 0.0).result()  # both workers started
            ex.submit(task, 30.0)
            time.sleep(0.5)
            raise KeyboardInterrupt  # the parent interrupted: stop_pool terminates them
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
""")


def test_workers_stopped_by_the_parent_print_no_traceback():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "stopped"
    assert "Traceback" not in r.stderr, r.stderr
