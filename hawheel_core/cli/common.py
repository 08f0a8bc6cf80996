"""Helpers shared by the sub-commands that read one scenario file."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from hawheel_core.world import World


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
    """True (after one line on stderr) when ``--out``'s folder is missing or ``--seed`` < 0."""
    if out is not None:
        parent = Path(out).resolve().parent
        if not parent.is_dir():
            print(f"hawheel {command}: --out {out}: folder {parent} does not exist",
                  file=sys.stderr)
            return True
    if seed is not None and seed < 0:
        print(f"hawheel {command}: --seed must be >= 0, got {seed}", file=sys.stderr)
        return True
    return False
