"""The one conversion from the validated pydantic models to the frozen core World.

Also resolves the files a scenario refers to: recorded pedestrian tracks
(``replay``) and an imported ROS map, whose non-free cells are traced into wall
polygons (``wall_trace``, cached) appended to ``walls`` so that every part of the loop
sees them. A replay ``file`` without a path
separator names a CSV in the pedestrian data directory (``$HAWHEEL_PEDESTRIAN_DATA``,
else ``<repo>/assets/pedestrians``); otherwise it is a path relative to
the scenario's directory. Replay transform: ``xy' = R(rotation) xy + offset``,
``t' = t - t_start``; samples before ``t_start`` are dropped.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from hawheel_core import crowd, geometry, maps, wall_trace
from hawheel_core.fileio import FileError, read_regular_file
from hawheel_core.params import (
    GlobalPlannerParams,
    GoalRegion,
    LidarParams,
    MpcParams,
    SimParams,
    VehicleParams,
)
from hawheel_core.scenario.checks import Finding
from hawheel_core.scenario.models import CrowdModel, ReplayModel, Scenario
from hawheel_core.world import (
    CrowdCluster,
    FixedObstacle,
    MapSpec,
    PedestrianSpec,
    ReplayTrack,
    RobotSpec,
    World,
)

#: Largest ROS map YAML read [bytes] (map_server files are a few hundred bytes).
MAX_ROS_YAML_BYTES = 1024 * 1024


class ConversionError(Exception):
    """Raised with every finding of a failed conversion."""

    def __init__(self, findings: list[Finding]) -> None:
        super().__init__("; ".join(m for _, m in findings))
        self.findings = findings


def pedestrian_data_dir() -> Path:
    """Directory of the bundled pedestrian CSVs (``datasets.data_dir``)."""
    from hawheel_core.datasets import data_dir

    return data_dir()


def resolve_replay_file(name: str, base_dir: Path) -> Path:
    """Path of a replay CSV (see the module docstring); may not exist."""
    if "/" not in name and os.sep not in name:
        data = pedestrian_data_dir()
        for cand in (data / name, data / f"{name}.csv"):
            if cand.is_file():
                return cand
    p = Path(name).expanduser()
    return p if p.is_absolute() else base_dir / p


@functools.lru_cache(maxsize=16)
def _read_tracks(path: str, mtime_ns: int) -> np.ndarray:
    """Rows (m, 4) t, ped_id, x, y of a CSV with a header line (``datasets.read_tracks_csv``:
    a regular file of bounded size, errors without the file's content)."""
    from hawheel_core.datasets import read_tracks_csv

    rows = read_tracks_csv(path)
    rows.setflags(write=False)
    return rows


def load_replay_track(r: ReplayModel, base_dir: Path) -> ReplayTrack:
    """The recorded track of ``r`` in the scenario frame; ValueError with a reason."""
    if r.samples is not None:
        rows = np.asarray(r.samples, dtype=float).reshape(-1, 3)
        return _placed(rows[:, 0], rows[:, 1:3], r, clip=False)
    path = resolve_replay_file(r.file, base_dir)
    if not path.exists():
        raise ValueError(f"no pedestrian data file {r.file!r} (looked for {path})")
    try:
        rows = _read_tracks(str(path), path.stat().st_mtime_ns)
    except FileError as exc:
        raise ValueError(f"cannot read {path}: {exc.reason}") from None
    except ValueError as exc:
        raise ValueError(str(exc)) from None
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror or type(exc).__name__}") from None
    mine = rows[rows[:, 1] == r.ped_id]
    if len(mine) == 0:
        raise ValueError(f"ped_id {r.ped_id} is not in {path.name}")
    mine = mine[np.argsort(mine[:, 0], kind="stable")]
    if not np.any(mine[:, 0] - r.t_start >= -1e-9):
        raise ValueError(f"ped_id {r.ped_id} leaves {path.name} before t_start = {r.t_start:g} s")
    return _placed(mine[:, 0], mine[:, 2:4], r)


def _placed(t: np.ndarray, xy: np.ndarray, r: ReplayModel, clip: bool = True) -> ReplayTrack:
    """Samples from ``t_start`` on (all of them for inline samples, ``clip`` False: one
    before t = 0 interpolates the start), rotated by ``rotation``, shifted by ``offset``."""
    t = t - r.t_start
    keep = t >= -1e-9 if clip else np.ones(len(t), dtype=bool)
    if not np.any(keep):
        raise ValueError(f"the track ends before t_start = {r.t_start:g} s")
    if r.rotation == 0.0 and r.offset == (0.0, 0.0):
        out = xy[keep].copy()  # bitwise as given
    else:
        c, s = np.cos(r.rotation), np.sin(r.rotation)
        rot = np.array([[c, -s], [s, c]])
        out = xy[keep] @ rot.T + np.asarray(r.offset, float)
    return ReplayTrack(t=np.maximum(t[keep], 0.0) if clip else t, xy=out)


def _ros_layer(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
    occ, origin, res = maps.load_ros_map(path)
    return np.asarray(occ, bool), np.asarray(origin, float), float(res)


def _check_ros_extent(occ: np.ndarray, origin: np.ndarray, res: float, bounds: np.ndarray,
                      path: Path) -> None:
    """ValueError when the map (origin, size) does not overlap the scenario's bounds."""
    lo = origin
    hi = origin + res * np.array([occ.shape[1], occ.shape[0]], float)
    if np.any(hi <= bounds[0]) or np.any(lo >= bounds[1]):
        raise ValueError(
            f"{path}: origin puts the map at [{lo[0]:g}, {hi[0]:g}] x [{lo[1]:g}, {hi[1]:g}] m, "
            f"outside the scenario's map.bounds [{bounds[0, 0]:g}, {bounds[1, 0]:g}] x "
            f"[{bounds[0, 1]:g}, {bounds[1, 1]:g}] m")


def _crowd_probability(polygon: np.ndarray, counts: list[int]) -> float:
    area = abs(geometry.polygon_area(polygon))
    return float(crowd.cluster_probability(np.asarray(counts, float), area))


def convert(s: Scenario, base_dir: Path) -> World:
    """World of a validated scenario; raises ConversionError with every finding."""
    findings: list[Finding] = []
    mapspec = _map_spec(s, base_dir, findings)
    crowds = tuple(_crowd(c) for c in s.crowds)
    peds = _pedestrians(s, base_dir, findings)
    if findings:
        raise ConversionError(findings)
    vehicle = _params(("robot", "vehicle"), VehicleParams, s.robot.vehicle.model_dump())
    return World(
        name=s.name,
        seed=s.seed,
        map=mapspec,
        robot=RobotSpec(pose=np.asarray(s.robot.pose, float), speed=s.robot.speed,
                        vehicle=vehicle),
        crowds=crowds,
        pedestrians=peds,
        goals=tuple(np.asarray(g, float) for g in s.goals),
        mpc=_params(("mpc",), MpcParams, s.mpc.model_dump()),
        global_planner=_global_planner(s),
        sim=_params(("sim",), SimParams, s.sim.model_dump()),
        lidar=_params(("lidar",), LidarParams, s.lidar.model_dump()),
    )


def _ros_map(s: Scenario, base_dir: Path, findings: list[Finding]) -> tuple:
    """(occupancy, origin, resolution) of the scenario's ROS map (all None without one
    or when it cannot be read: a finding then)."""
    if s.map.ros_map is None:
        return (None, None, None)
    p = Path(s.map.ros_map.yaml).expanduser()
    p = p if p.is_absolute() else base_dir / p
    try:
        read_regular_file(p, MAX_ROS_YAML_BYTES)  # no FIFO, device or huge file
        ros = _ros_layer(p)
        _check_ros_extent(*ros, np.asarray(s.map.bounds, float), p)
    except (FileError, OSError, ValueError, KeyError, TypeError) as exc:
        findings.append((("map", "ros_map", "yaml"), f"cannot import the ROS map: {exc}"))
        return (None, None, None)
    return ros


def _map_spec(s: Scenario, base_dir: Path, findings: list[Finding]) -> MapSpec:
    """The map: drawn walls, then the ROS map's traced wall pieces, and the obstacles."""
    ros = _ros_map(s, base_dir, findings)
    walls = tuple(np.asarray(w, float) for w in s.map.walls)
    traced: tuple[np.ndarray, ...] = ()
    if ros[0] is not None:
        traced = wall_trace.traced_walls(ros[0], ros[1], ros[2]).pieces
    return MapSpec(
        bounds=np.asarray(s.map.bounds, float),
        resolution=s.map.resolution,
        walls=walls + traced, traced_walls=len(traced),
        obstacles=tuple(
            FixedObstacle(position=np.asarray(o.position, float), radius=o.radius,
                          n_sides=o.n_sides)
            for o in s.map.obstacles
        ),
        ros_occupancy=ros[0], ros_origin=ros[1], ros_resolution=ros[2],
    )


def _crowd(c: CrowdModel) -> CrowdCluster:
    """A crowd cluster, its probability from the count series when given so (thesis 3.4)."""
    poly = np.asarray(c.polygon, float)
    if c.counts is not None:
        return CrowdCluster(poly, _crowd_probability(poly, c.counts), tuple(c.counts))
    return CrowdCluster(poly, float(c.probability))


def _pedestrians(s: Scenario, base_dir: Path,
                 findings: list[Finding]) -> tuple[PedestrianSpec, ...]:
    """The pedestrians; a replayed one without a start or velocity takes its track's
    first position and first velocity. A track that cannot be read is a finding."""
    peds = []
    for i, ped in enumerate(s.pedestrians):
        track = None
        if ped.replay is not None:
            try:
                track = load_replay_track(ped.replay, base_dir)
            except ValueError as exc:
                findings.append((("pedestrians", i, "replay", "file"), str(exc)))
                continue
        pos = ped.position
        vel = ped.velocity
        if track is not None:
            if pos is None:
                pos = track.xy[0]
            if vel is None:
                dt = track.t[1] - track.t[0] if len(track.t) > 1 else 0.0
                vel = (track.xy[1] - track.xy[0]) / dt if dt > 0 else np.zeros(2)
        peds.append(PedestrianSpec(
            id=ped.id, position=np.asarray(pos, float), velocity=np.asarray(vel, float),
            behaviour=ped.behaviour,
            goal=None if ped.goal is None else np.asarray(ped.goal, float),
            sees_chair=bool(ped.sees_chair),
            v_pref=None if ped.v_pref is None else float(ped.v_pref),
            track=track,
        ))
    return tuple(peds)


def _global_planner(s: Scenario) -> GlobalPlannerParams | None:
    if s.global_planner is None:
        return None
    d = s.global_planner.model_dump()
    gr = d.pop("goal_region")
    gr["center"] = tuple(gr["center"])
    gr["size"] = tuple(gr["size"])
    goal = _params(("global_planner", "goal_region"), GoalRegion, gr)
    return _params(("global_planner",), GlobalPlannerParams, d | {"goal_region": goal})


def _params(loc: tuple[str, ...], cls: type, values: dict):
    """``cls(**values)``; a declared bound the file's model did not hold (it holds them
    all, ``models.section_model``) becomes a finding at ``loc``, not a traceback."""
    try:
        return cls(**values)
    except ValueError as exc:
        raise ConversionError([(loc, str(exc))]) from None


def with_ros_map(s: Scenario, yaml_path: str, extent: np.ndarray) -> Scenario:
    """``s`` importing the ROS map ``yaml_path`` (relative to the scenario's directory),
    its ``map.bounds`` the map's extent [[x0, y0], [x1, y1]] [m]."""
    from hawheel_core.scenario.models import RosMapModel

    e = np.asarray(extent, float)
    m = s.map.model_copy(update={"ros_map": RosMapModel(yaml=str(yaml_path)),
                                 "bounds": ((float(e[0, 0]), float(e[0, 1])),
                                            (float(e[1, 0]), float(e[1, 1])))})
    return s.model_copy(update={"map": m})
