"""The people's known future on a scene whose people ignore the chair.

Blind ORCA / social-force humans and replayed tracks do not depend on the chair, so
their positions at every control step are fixed by the seed: they are computed here
once, by stepping the same crowd models the closed loop steps (with the chair far
away and still, which they ignore), or by sampling the tracks as the loop does.
Between steps the loop interpolates linearly; so does the oracle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hawheel_core.bench.scenes import Scene


@dataclass(frozen=True)
class Future:
    """People's centres at the control steps and the static walls."""

    pos: np.ndarray
    """(K + 1, J, 2) [m] centre of person j at t = k tau, NaN while absent."""
    tau: float
    """Control period [s]."""
    walls: tuple[np.ndarray, ...]
    """Convex wall polygons (n, 2) [m]."""


def is_blind(scene: Scene) -> bool:
    """The scene's people ignore the chair (replays always do)."""
    return scene.humans == "replay" or not scene.see_robot


def people_future(scene: Scene) -> Future:
    """The people's positions at steps 0..ceil(T / tau) of ``scene`` (module docstring).

    ValueError when the scene's people see the chair (their future then depends on it).
    """
    if not is_blind(scene):
        raise ValueError(f"the oracle needs people who ignore the chair; suite {scene.suite!r} "
                         "has humans that see it (use a blind suite or --blind)")
    from hawheel_core.bench import episode

    tau = float(scene.world.mpc.tau)
    n = int(math.ceil(scene.time_limit / tau - 1e-9))
    j = len(scene.world.pedestrians)
    pos = np.full((n + 1, j, 2), np.nan)
    crowd = episode._make_crowd(scene, tau)
    far = np.array([1e6, 1e6])
    if crowd is None:
        for k in range(n + 1):
            pos[k] = episode._replay_state(scene, k * tau)[0]
    else:
        pos[0] = crowd.positions
        for k in range(1, n + 1):
            pos[k] = crowd.step(far, np.zeros(2))[0]
    walls = tuple(np.asarray(w, dtype=float) for w in scene.world.map.walls)
    return Future(pos=pos, tau=tau, walls=walls)
