"""Helpers shared by the sub-commands that read one scenario file."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from hawheel_core.world import World


class Progress:
    """A tqdm percent bar on stderr (rate, elapsed, remaining) fed fractions in [0, 1]."""

    def __init__(self, label: str, quiet: bool) -> None:
        self.label, self.quiet = label, quiet
        self.bar = None

    def __call__(self, frac: float) -> None:
        if self.quiet:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=100, desc=self.label, file=sys.stderr, dynamic_ncols=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                                       "[{elapsed}<{remaining}]")
        pct = int(100 * max(0.0, min(1.0, float(frac))))
        if pct > self.bar.n:
            self.bar.update(pct - self.bar.n)

    def status(self, text: str) -> None:
        """One line of what is happening before the percentages start."""
        if not self.quiet:
            print(f"{self.label}: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def load_world_or_report(path: str, seed: int | None = None) -> World | None:
    """The scenario at ``path`` (with ``seed`` if given), or None after printing one line
    per problem on stderr; a bad file never gives a traceback."""
    from hawheel_core.scenario import ScenarioError, load_world

    try:
        world = load_world(path)
    except ScenarioError as exc:
        for problem in exc.problems:
            print(str(problem), file=sys.stderr)
        return None
    except Exception as exc:  # a bad file never gives a traceback
        print(f"{path}: cannot load: {type(exc).__name__}: {exc}", file=sys.stderr)
        return None
    if seed is not None:
        world = dataclasses.replace(world, seed=int(seed))
    return world


def bad_out_or_seed(command: str, out: str | None, seed: int | None) -> bool:
    """True (after one line on stderr) when ``--out`` cannot be written or ``--seed`` < 0.

    ``--out`` is checked before any work (``fileio.check_writable``: its folder exists,
    a file can be created there, the target is not a directory, FIFO or device)."""
    if out is not None and bad_out_file(command, out):
        return True
    if seed is not None and seed < 0:
        print(f"hawheel {command}: --seed must be >= 0, got {seed}", file=sys.stderr)
        return True
    return False


def bad_out_file(command: str, out: str, what: str = "--out") -> bool:
    """True (after one line on stderr) when the file ``out`` cannot be written safely."""
    from hawheel_core.fileio import FileError, check_writable

    try:
        check_writable(out, what=what)
    except FileError as exc:
        print(f"hawheel {command}: {exc}", file=sys.stderr)
        return True
    return False


def bad_out_dir(command: str, out: str, what: str = "--out") -> bool:
    """True (after one line on stderr) when the folder ``out`` cannot be made or written."""
    from hawheel_core.fileio import FileError, check_writable

    p = Path(out)
    if p.exists() and not p.is_dir():
        print(f"hawheel {command}: {what}: {out}: exists and is not a folder", file=sys.stderr)
        return True
    probe = p.absolute()
    while not probe.exists() and probe != probe.parent:  # made with its parents later
        probe = probe.parent
    if not probe.is_dir():
        print(f"hawheel {command}: {what}: {out}: {probe} is not a folder", file=sys.stderr)
        return True
    try:
        check_writable(probe / ".hawheel-probe", what=what)
    except FileError as exc:
        print(f"hawheel {command}: {what}: {out}: cannot write there ({exc.reason})",
              file=sys.stderr)
        return True
    return False
