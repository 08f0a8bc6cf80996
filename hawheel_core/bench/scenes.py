"""Seeded benchmark scenes: CrowdNav crossings, corridor, doorway, ETH/UCY windows.

Every generator is a pure function of its seed (``numpy.random.default_rng(seed)``):
circle crossing and square crossing (CrowdNav, Chen et al. 2019; starts redrawn when
too close to another's start or goal or to the chair's), a 3.5 m corridor with
counter-flow, a doorway of 1.5 m that four humans cross the other way, and ETH/UCY
replays (they ignore the chair) of a scene's densest minute, the chair crossing the
window along or across the main flow from a start nobody comes near in 1 s. Humans are
ORCA or social-force agents that see the chair or not; the scene carries its
:class:`~hawheel_core.world.World` and the human model the episode runs.

Generation rules in full: ``docs/internals.md`` (Benchmark scenes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np

from hawheel_core.bench import ethucy
from hawheel_core.params import BODY_RADIUS_M, MpcParams, SimParams, VehicleParams
from hawheel_core.world import MapSpec, PedestrianSpec, ReplayTrack, RobotSpec, World

HumanKind = Literal["orca", "sf", "replay"]

#: Suites and their default human model.
SUITES: dict[str, HumanKind] = {
    "circle": "orca",
    "circle_blind": "orca",
    "square": "orca",
    "corridor": "sf",
    "doorway": "sf",
    "ethucy": "replay",
}
HUMAN_V_PREF = 1.0
POSITION_NOISE = 0.5
DISCOMFORT_M = 0.2


@dataclass(frozen=True)
class Scene:
    """One benchmark episode's set-up."""

    suite: str
    seed: int
    label: str
    """What varies with the seed (e.g. ``zara1 across-``)."""
    world: World
    humans: HumanKind
    see_robot: bool
    """Humans avoid the chair (ORCA/social force; replays never do)."""
    goal: np.ndarray
    """Chair goal (2,) [m] (C must come within ``goal_radius``)."""
    goal_radius: float = 0.3
    time_limit: float = 30.0
    """Episode time cap [s]."""
    human_goals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """Human goals (m, 2) [m] (reactive humans)."""
    human_v_pref: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Human desired speeds (m,) [m/s]."""


def _world(name: str, seed: int, bounds: np.ndarray, walls: tuple[np.ndarray, ...],
           start: np.ndarray, goal: np.ndarray, peds: tuple[PedestrianSpec, ...],
           time_limit: float, vehicle: VehicleParams, mpc: MpcParams) -> World:
    heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
    return World(
        name=name, seed=seed,
        map=MapSpec(bounds=np.asarray(bounds, float), walls=walls),
        robot=RobotSpec(pose=np.array([start[0], start[1], heading]), speed=0.0, vehicle=vehicle),
        pedestrians=peds, goals=(np.asarray(goal, float),), mpc=mpc,
        sim=SimParams(duration=time_limit, lidar=False),
    )


class _Room(NamedTuple):
    """A synthetic scene's floor and the chair's trip."""

    bounds: np.ndarray
    """(2, 2) [m]."""
    walls: tuple[np.ndarray, ...]
    start: np.ndarray
    """Chair start (2,) [m]."""
    goal: np.ndarray
    """Chair goal (2,) [m]."""


class _Humans(NamedTuple):
    """The reactive humans of a synthetic scene."""

    kind: HumanKind
    see: bool
    """They avoid the chair."""
    start: np.ndarray
    """(n, 2) [m]."""
    goal: np.ndarray
    """(n, 2) [m]."""
    v_pref: np.ndarray
    """(n,) [m/s]."""


def _reactive_scene(suite: str, seed: int, label: str, room: _Room, humans: _Humans,
                    time_limit: float, vehicle: VehicleParams, mpc: MpcParams) -> Scene:
    peds = tuple(
        PedestrianSpec(id=f"h{i}", position=humans.start[i].copy(), velocity=np.zeros(2),
                       behaviour="social_force", goal=humans.goal[i].copy())
        for i in range(len(humans.start)))
    world = _world(f"{suite} seed {seed}", seed, room.bounds, room.walls, room.start,
                   room.goal, peds, time_limit, vehicle, mpc)
    return Scene(suite=suite, seed=seed, label=label, world=world, humans=humans.kind,
                 see_robot=humans.see, goal=np.asarray(room.goal, float),
                 time_limit=time_limit,
                 human_goals=np.asarray(humans.goal, float).reshape(-1, 2),
                 human_v_pref=np.asarray(humans.v_pref, float))


def _far_enough(p: np.ndarray, g: np.ndarray, others: list[np.ndarray],
                chair: tuple[np.ndarray, np.ndarray], chair_r: float) -> bool:
    d_h = 2 * BODY_RADIUS_M + DISCOMFORT_M
    d_c = chair_r + BODY_RADIUS_M + DISCOMFORT_M
    for q in others:
        if np.hypot(*(p - q)) < d_h or np.hypot(*(g - q)) < d_h:
            return False
    return all(np.hypot(*(p - c)) >= d_c and np.hypot(*(g - c)) >= d_c for c in chair)


def circle_crossing(seed: int, n: int = 5, radius: float = 4.0, see_robot: bool = True,
                    humans: HumanKind = "orca", suite: str = "circle",
                    vehicle: VehicleParams | None = None, mpc: MpcParams | None = None,
                    time_limit: float = 30.0) -> Scene:
    """CrowdNav circle crossing (module docstring)."""
    vp, mp = vehicle or VehicleParams(), mpc or MpcParams()
    rng = np.random.default_rng(seed)
    start, goal = np.array([0.0, -radius]), np.array([0.0, radius])
    placed: list[np.ndarray] = []
    starts, goals = [], []
    while len(starts) < n:
        a = rng.uniform(0.0, 2.0 * np.pi)
        noise = (rng.random(2) - 0.5) * 2.0 * POSITION_NOISE
        p = radius * np.array([np.cos(a), np.sin(a)]) + noise
        g = -p
        if _far_enough(p, g, placed, (start, goal), vp.circumradius):
            starts.append(p)
            goals.append(g)
            placed += [p, g]
    b = radius + 2.0
    return _reactive_scene(suite, seed, f"{n} humans",
                           _Room(np.array([[-b, -b], [b, b]]), (), start, goal),
                           _Humans(humans, see_robot, np.array(starts), np.array(goals),
                                   np.full(n, HUMAN_V_PREF)), time_limit, vp, mp)


def square_crossing(seed: int, n: int = 5, width: float = 10.0, see_robot: bool = True,
                    humans: HumanKind = "orca", suite: str = "square",
                    vehicle: VehicleParams | None = None, mpc: MpcParams | None = None,
                    time_limit: float = 30.0) -> Scene:
    """CrowdNav square crossing (module docstring)."""
    vp, mp = vehicle or VehicleParams(), mpc or MpcParams()
    rng = np.random.default_rng(seed)
    start, goal = np.array([0.0, -4.0]), np.array([0.0, 4.0])
    placed: list[np.ndarray] = []
    starts, goals = [], []
    while len(starts) < n:
        sign = -1.0 if rng.random() > 0.5 else 1.0
        p = np.array([rng.random() * width * 0.5 * sign, (rng.random() - 0.5) * width])
        g = np.array([rng.random() * width * 0.5 * -sign, (rng.random() - 0.5) * width])
        if _far_enough(p, g, placed, (start, goal), vp.circumradius):
            starts.append(p)
            goals.append(g)
            placed += [p, g]
    b = width / 2 + 1.5
    return _reactive_scene(suite, seed, f"{n} humans",
                           _Room(np.array([[-b, -b], [b, b]]), (), start, goal),
                           _Humans(humans, see_robot, np.array(starts), np.array(goals),
                                   np.full(n, HUMAN_V_PREF)), time_limit, vp, mp)


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def corridor(seed: int, see_robot: bool = True, humans: HumanKind = "sf",
             suite: str = "corridor", vehicle: VehicleParams | None = None,
             mpc: MpcParams | None = None, half_width: float = 1.75,
             time_limit: float = 40.0) -> Scene:
    """A corridor with a counter-flow (module docstring)."""
    vp, mp = vehicle or VehicleParams(), mpc or MpcParams()
    rng = np.random.default_rng(seed)
    walls = (_box(-1.0, -half_width - 0.2, 17.0, -half_width),
             _box(-1.0, half_width, 17.0, half_width + 0.2))
    start, goal = np.array([1.0, 0.0]), np.array([14.0, 0.0])
    lane = half_width - BODY_RADIUS_M - 0.2
    hs, hg = [], []
    for i in range(6):
        counter = i < 4
        for _ in range(100):
            if counter:
                p = np.array([rng.uniform(8.0, 15.0), rng.uniform(-lane, lane)])
                g = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-lane, lane)])
            else:
                p = np.array([rng.uniform(3.5, 6.0), rng.uniform(-lane, lane)])
                g = np.array([rng.uniform(15.5, 16.5), rng.uniform(-lane, lane)])
            if all(np.hypot(*(p - q)) > 0.8 for q in hs) and np.hypot(*(p - goal)) > 1.5:
                break
        hs.append(p)
        hg.append(g)
    v = rng.uniform(0.8, 1.2, 6)
    return _reactive_scene(suite, seed, "corridor counter-flow",
                           _Room(np.array([[-1.0, -3.0], [17.0, 3.0]]), walls, start, goal),
                           _Humans(humans, see_robot, np.array(hs), np.array(hg), v),
                           time_limit, vp, mp)


def doorway(seed: int, see_robot: bool = True, humans: HumanKind = "sf",
            suite: str = "doorway", vehicle: VehicleParams | None = None,
            mpc: MpcParams | None = None, door: float = 1.5, time_limit: float = 40.0) -> Scene:
    """A door in a wall with people coming through it (module docstring)."""
    vp, mp = vehicle or VehicleParams(), mpc or MpcParams()
    rng = np.random.default_rng(seed)
    h = door / 2.0
    walls = (_box(4.9, -5.0, 5.1, -h), _box(4.9, h, 5.1, 5.0))
    start, goal = np.array([1.5, 0.0]), np.array([8.5, 0.0])
    hs, hg = [], []
    for _ in range(4):
        for _ in range(100):
            yd = rng.uniform(-0.3 * h, 0.3 * h)
            slope = rng.uniform(-0.6, 0.6)
            x0, x1 = rng.uniform(6.5, 9.5), rng.uniform(0.5, 3.0)
            p = np.array([x0, yd + slope * (x0 - 5.0)])
            g = np.array([x1, yd + slope * (x1 - 5.0)])
            if all(np.hypot(*(p - q)) > 0.8 for q in hs) and np.hypot(*(p - goal)) > 1.5:
                break
        hs.append(p)
        hg.append(g)
    v = rng.uniform(0.8, 1.2, 4)
    return _reactive_scene(suite, seed, "doorway counter-flow",
                           _Room(np.array([[0.0, -5.0], [10.0, 5.0]]), walls, start, goal),
                           _Humans(humans, see_robot, np.array(hs), np.array(hg), v),
                           time_limit, vp, mp)


#: The chair's start must stay this far [m] from every pedestrian's centre during the
#: first ``START_FREE_S`` seconds (else the next start time on the 0.4 s grid is tried).
START_FREE_M = 1.5
START_FREE_S = 1.0
#: When no start time of the window is free, the crossing is shifted along its axis by
#: these distances [m], in this order, and the start times are tried again.
START_SHIFTS_M = (0.0, -0.5, 0.5, -1.0, 1.0, -1.5, 1.5, -2.0, 2.0, -2.5, 2.5, -3.0, 3.0)


def _free_start(tr: ethucy.Tracks, w0: float, span: float, offset: float,
                start: np.ndarray, axis: np.ndarray | None = None) -> tuple[float, float]:
    """(start time, shift [m] along ``axis``): the first shift of ``START_SHIFTS_M`` (only
    0 without ``axis``) with a start time from ``w0 + offset`` (cyclic over the span, 0.4 s
    grid) at which no one comes within ``START_FREE_M`` of the shifted start for
    ``START_FREE_S``, the first such time; when there is none, the (time, shift) with the
    largest such distance (the earliest time, then the first shift, on ties)."""
    cand = w0 + (offset + np.arange(0.0, max(span, 0.4), ethucy.GRID_S)) % max(span, 0.4)
    probe = np.arange(0.0, START_FREE_S + 1e-9, 0.2)
    times = cand[:, None] + probe[None, :]
    tracks = ethucy.tracks_between(tr, w0, w0 + span + START_FREE_S)
    xy = np.full((len(tracks), *times.shape, 2), np.nan)
    for q, (_, ts, pxy) in enumerate(tracks):
        inside = (times >= ts[0]) & (times <= ts[-1])
        xy[q, inside, 0] = np.interp(times[inside], ts, pxy[:, 0])
        xy[q, inside, 1] = np.interp(times[inside], ts, pxy[:, 1])
    shifts = START_SHIFTS_M if axis is not None else (0.0,)
    best, best_d = (float(cand[0]), 0.0), -1.0
    for shift in shifts:
        p = start + (shift * axis if axis is not None else 0.0)
        d = np.hypot(xy[..., 0] - p[0], xy[..., 1] - p[1])
        d = np.where(np.isnan(d), np.inf, d).min(axis=(0, 2)) if len(tracks) else (
            np.full(len(cand), np.inf))
        free = np.flatnonzero(d >= START_FREE_M)
        if len(free):
            return float(cand[free[0]]), float(shift)
        if d.max() > best_d:
            best, best_d = (float(cand[int(np.argmax(d))]), float(shift)), float(d.max())
    return best


def ethucy_crossing(seed: int, crossing_m: float = 6.0, time_limit: float = 25.0,
                    suite: str = "ethucy", vehicle: VehicleParams | None = None,
                    mpc: MpcParams | None = None, scenes: tuple[str, ...] = ethucy.SCENES
                    ) -> Scene:
    """The chair crossing a replayed ETH/UCY window (module docstring).

    seed -> scene ``seed % len(scenes)``, direction ``(seed // len(scenes)) % 4``
    (along +, along -, across +, across -), start time uniform in the window, moved on
    along the 0.4 s grid until nobody comes within 1.5 m of the chair's start in the
    first second; when no time is free the crossing is shifted along its axis
    (``_free_start``).
    """
    vp, mp = vehicle or VehicleParams(), mpc or MpcParams()
    rng = np.random.default_rng(seed)
    name = scenes[seed % len(scenes)]
    direction = (seed // len(scenes)) % 4
    win = ethucy.scene_window(name)
    tr = ethucy.load_scene(name)
    axis = win.flow if direction < 2 else np.array([-win.flow[1], win.flow[0]])
    if direction % 2:
        axis = -axis
    half = crossing_m / 2.0
    start_w = win.centre - half * axis
    span = max(0.0, (win.t1 - win.t0) - time_limit)
    t0, shift = _free_start(tr, win.t0, span, float(rng.uniform(0.0, span)), start_w, axis)
    start_w, goal_w = start_w + shift * axis, win.centre + (half + shift) * axis
    peds = []
    for pid, ts, xy in ethucy.tracks_between(tr, t0, t0 + time_limit):
        track = ReplayTrack(t=ts - t0, xy=xy - win.centre)
        i = int(np.clip(np.searchsorted(track.t, 0.0), 0, len(track.t) - 1))
        v = np.zeros(2)
        if len(ts) > 1:
            j = min(max(i, 1), len(ts) - 1)
            v = (track.xy[j] - track.xy[j - 1]) / max(track.t[j] - track.t[j - 1], 1e-6)
        peds.append(PedestrianSpec(id=f"{name}:{pid}", position=track.xy[i].copy(), velocity=v,
                                   behaviour="replay", track=track))
    start, goal = start_w - win.centre, goal_w - win.centre
    label = f"{name} {'along' if direction < 2 else 'across'}{'-' if direction % 2 else '+'}"
    world = _world(f"{suite} {label} seed {seed}", seed, np.array([[-10.0, -10.0], [10.0, 10.0]]),
                   (), start, goal, tuple(peds), time_limit, vp, mp)
    return Scene(suite=suite, seed=seed, label=label, world=world, humans="replay",
                 see_robot=False, goal=goal, time_limit=time_limit)


def make_scene(suite: str, seed: int, humans: HumanKind | None = None,
               vehicle: VehicleParams | None = None, mpc: MpcParams | None = None) -> Scene:
    """The scene of ``suite`` for ``seed``; ``humans`` overrides the suite's human model."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; expected one of {', '.join(SUITES)}")
    if humans is not None and humans not in ("orca", "sf"):
        raise ValueError(f"humans must be 'orca' or 'sf', got {humans!r}")
    if suite == "ethucy":
        return ethucy_crossing(seed, vehicle=vehicle, mpc=mpc)
    kind: HumanKind = humans or SUITES[suite]
    kw = {"humans": kind, "suite": suite, "vehicle": vehicle, "mpc": mpc}
    if suite == "circle":
        return circle_crossing(seed, see_robot=True, **kw)
    if suite == "circle_blind":
        return circle_crossing(seed, see_robot=False, **kw)
    if suite == "square":
        return square_crossing(seed, see_robot=True, **kw)
    if suite == "doorway":
        return doorway(seed, **kw)
    # ``corridor``: the corridor on even seeds, the doorway on odd ones
    return corridor(seed, **kw) if seed % 2 == 0 else doorway(seed, **kw)
