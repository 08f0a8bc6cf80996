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
from typing import Any

import numpy as np

from hawheel_core.bench.scenes import Scene
from hawheel_core.world import ReplayTrack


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
    tau = float(scene.world.mpc.tau)
    n = int(math.ceil(scene.time_limit / tau - 1e-9))
    peds = scene.world.pedestrians
    pos = np.full((n + 1, len(peds), 2), np.nan)
    walls = tuple(np.asarray(w, dtype=float) for w in scene.world.map.walls)
    if scene.humans == "replay":
        for i, p in enumerate(peds):
            for k in range(n + 1):
                pos[k, i] = _replay_at(p.track, k * tau)
        return Future(pos=pos, tau=tau, walls=walls)
    crowd = _blind_crowd(scene, tau, walls)
    pos[0] = crowd.positions
    far = np.array([1e6, 1e6])
    for k in range(1, n + 1):
        pos[k] = crowd.step(far, np.zeros(2))[0]
    return Future(pos=pos, tau=tau, walls=walls)


def _replay_at(track: ReplayTrack | None, t: float) -> np.ndarray:
    """A replayed track's position at t (linear; NaN outside it), as the loop samples it."""
    if track is None or len(track.t) == 0 or t < track.t[0] - 1e-9 or t > track.t[-1] + 1e-9:
        return np.full(2, np.nan)
    if len(track.t) == 1:
        return np.asarray(track.xy[0], float).copy()
    j = int(np.clip(np.searchsorted(track.t, t, side="right") - 1, 0, len(track.t) - 2))
    dt = track.t[j + 1] - track.t[j]
    a = (t - track.t[j]) / dt if dt > 0 else 0.0
    return track.xy[j] + a * (track.xy[j + 1] - track.xy[j])


def _blind_crowd(scene: Scene, tau: float, walls: tuple[np.ndarray, ...]) -> Any:
    """The scene's ORCA or social-force crowd, ignoring the chair."""
    w = scene.world
    pos = np.array([p.position for p in w.pedestrians], dtype=float).reshape(-1, 2)
    vel = np.array([p.velocity for p in w.pedestrians], dtype=float).reshape(-1, 2)
    kw = {"walls": walls, "see_robot": False, "robot_radius": w.robot.vehicle.circumradius,
          "v_pref": scene.human_v_pref}
    if scene.humans == "orca":
        from hawheel_core.agents.orca import OrcaCrowd

        return OrcaCrowd(pos, vel, scene.human_goals, tau, **kw)
    from hawheel_core.agents.social_force import SocialForceCrowd

    return SocialForceCrowd(pos, vel, scene.human_goals, tau, **kw)
