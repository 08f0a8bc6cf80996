"""Hand-built blind scenes for the oracle's tests: replayed people on straight lines."""

from __future__ import annotations

import numpy as np

from hawheel_core.bench.scenes import Scene, _box, _world
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.world import PedestrianSpec, ReplayTrack


def walker(pid: str, start: tuple[float, float], vel: tuple[float, float], t_end: float
           ) -> PedestrianSpec:
    """A person walking from ``start`` at constant ``vel`` from t = 0 to ``t_end``."""
    p0, v = np.asarray(start, float), np.asarray(vel, float)
    track = ReplayTrack(t=np.array([0.0, t_end]), xy=np.stack([p0, p0 + t_end * v]))
    return PedestrianSpec(id=pid, position=p0.copy(), velocity=v.copy(), behaviour="replay",
                          track=track)


def scene(peds: list[PedestrianSpec], start: tuple[float, float], goal: tuple[float, float],
          time_limit: float, walls: tuple[np.ndarray, ...] = (), name: str = "hand") -> Scene:
    """A replay scene (people ignore the chair) from ``start`` to ``goal``."""
    s, g = np.asarray(start, float), np.asarray(goal, float)
    world = _world(name, 0, np.array([[-10.0, -10.0], [10.0, 10.0]]), walls, s, g,
                   tuple(peds), time_limit, VehicleParams(), MpcParams())
    return Scene(suite="hand", seed=0, label=name, world=world, humans="replay",
                 see_robot=False, goal=g, time_limit=time_limit)


def crossing(y0: float = -5.3) -> Scene:
    """One person crossing the chair's straight 6 m path at x = 3 at 1 m/s, timed so
    that a chair at full speed on the straight line would meet them."""
    return scene([walker("p0", (3.0, y0), (0.0, 1.0), 15.0)], (0.0, 0.0), (6.0, 0.0), 15.0)


#: Half-width of the sweep corridor [m] and its people's lateral positions.
CORRIDOR_HALF = 1.35
ROW = (-0.9, 0.0, 0.9)


def sweep(drop: int | None = None) -> Scene:
    """A 2.7 m corridor closed behind the chair; a row of three people 0.9 m apart spans
    it and walks at the chair at 1 m/s: 0.4 m between bodies and 0.2 m to the walls, less
    than the chair's 0.66 m width, so no chair gets by. ``drop`` removes one of them."""
    h = CORRIDOR_HALF
    walls = (_box(-0.5, -h - 0.2, 8.0, -h), _box(-0.5, h, 8.0, h + 0.2),
             _box(-0.5, -h, 0.2, h))
    peds = [walker(f"r{i}", (3.8, y), (-1.0, 0.0), 12.0) for i, y in enumerate(ROW)
            if i != drop]
    return scene(peds, (1.0, 0.0), (3.0, 0.0), 10.0, walls=walls, name="sweep")


def random_sweep(seed: int) -> Scene:
    """A seeded variant of :func:`sweep`: a row of 2-4 people with jittered lateral
    positions and speed walks down the corridor at the chair, so some seeds leave a gap
    wide enough and some do not."""
    rng = np.random.default_rng(seed)
    h = CORRIDOR_HALF
    walls = (_box(-0.5, -h - 0.2, 8.0, -h), _box(-0.5, h, 8.0, h + 0.2),
             _box(-0.5, -h, 0.2, h))
    m = int(rng.integers(2, 5))
    ys = np.sort(rng.uniform(-h + 0.2, h - 0.2, m))
    speed = rng.uniform(1.0, 1.4)
    x0 = rng.uniform(3.6, 4.2)
    peds = [walker(f"r{i}", (x0 + rng.uniform(-0.2, 0.2), float(y)), (-speed, 0.0), 14.0)
            for i, y in enumerate(ys)]
    return scene(peds, (1.0, 0.0), (3.5, 0.0), 12.0, walls=walls, name=f"sweep {seed}")
