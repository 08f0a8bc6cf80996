"""Small hand-built World / Plan / Trace values and a recording scene for the tests."""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np

from hawheel_core.params import GlobalPlannerParams, GoalRegion
from hawheel_core.trace import Plan, Trace
from hawheel_core.world import (
    CrowdCluster,
    FixedObstacle,
    MapSpec,
    PedestrianSpec,
    RobotSpec,
    World,
)


def fake_world(n_peds: int = 3) -> World:
    walls = (np.array([[0, 0], [10, 0], [10, 0.2], [0, 0.2]], float),
             np.array([[4, 2], [4.2, 2], [4.2, 6], [4, 6]], float),
             # an L-shaped (non-convex) wall
             np.array([[6, 6], [8, 6], [8, 6.2], [6.2, 6.2], [6.2, 8], [6, 8]], float))
    peds = tuple(PedestrianSpec(id=f"p{j}", position=np.array([2.0 + j, 5.0]),
                                velocity=np.array([0.5, -0.2 * j])) for j in range(n_peds))
    return World(
        name="fake", seed=0,
        map=MapSpec(bounds=np.array([[0, 0], [10, 10]], float), walls=walls,
                    obstacles=(FixedObstacle(np.array([7.0, 3.0]), 0.4, 4),)),
        robot=RobotSpec(pose=np.array([1.0, 1.0, 0.3])),
        crowds=(CrowdCluster(np.array([[5, 7], [9, 7], [9, 9], [5, 9]], float), 0.6),),
        pedestrians=peds,
        goals=(np.array([8.0, 8.0]), np.array([2.0, 8.0])),
        global_planner=GlobalPlannerParams(goal_region=GoalRegion(center=(8.5, 2.5))),
    )


class FakeMap:
    def __init__(self) -> None:
        self.origin = np.array([0.0, 0.0])
        self.resolution = 0.1
        self.occupancy = np.zeros((100, 100), bool)
        self.occupancy[0:2, :] = True
        self.probability = np.zeros((100, 100))
        self.probability[70:90, 50:90] = 0.6


def fake_plan(n_tree: int = 500, seed: int = 0) -> Plan:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 10, (n_tree, 2))
    tree = np.stack([a, a + rng.normal(0, 0.3, (n_tree, 2))], axis=1)
    s = np.linspace(0, 1, 50)
    xy = np.column_stack([1 + 7 * s, 1 + 1.5 * s])
    samples = np.column_stack([s * 20, xy, np.zeros(50), np.full(50, 0.5)])
    wp = np.column_stack([xy[::10], np.full(5, np.nan)])
    return Plan(found=True, path=samples[::5, 1:5], samples=samples, waypoints=wp, cost=12.0,
                crowd_cost=1.0, duration_s=20.0, tree_segments=tree, iterations=1000,
                tree_nodes=n_tree)


def fake_trace(K: int = 60, J: int = 3, beams: int = 30, N: int = 20) -> Trace:
    t = 0.2 * np.arange(K)
    pose = np.column_stack([1 + 0.1 * np.arange(K), 1 + 0.02 * np.arange(K),
                            np.full(K, 0.2)])
    speed = np.full(K, 0.5)
    ped_pos = np.zeros((K, J, 2))
    ped_vel = np.zeros((K, J, 2))
    for j in range(J):
        ped_vel[:, j] = [0.5, -0.1 * j]
        ped_pos[:, j] = np.array([2.0 + j, 5.0]) + t[:, None] * ped_vel[0, j]
    if J:
        ped_vel[:, 0] = 0.0  # one standing pedestrian: box faces the robot
        ped_pos[:, 0] = [2.0, 5.0]
    pred = pose[:, None, :2] + np.linspace(0, 2, N + 1)[None, :, None] * np.array([1.0, 0.2])
    origin = np.stack([pose[:, :2] + [0.5, 0.3], pose[:, :2] - [0.5, 0.3]], axis=1)
    ang = np.linspace(0, 2 * np.pi, beams)
    hits = origin[:, :, None, :] + 3.0 * np.stack([np.cos(ang), np.sin(ang)], -1)[None, None]
    return Trace(t=t, pose=pose, speed=speed, omega=np.zeros(K), accel=np.zeros(K),
                 u=np.zeros((K, 2)), predicted=pred, ped_ids=tuple(f"p{j}" for j in range(J)),
                 ped_pos=ped_pos, ped_vel=ped_vel, waypoint_index=np.zeros(K, int),
                 status=np.zeros(K, np.int8), solve_ms=np.ones(K),
                 waypoints=np.array([[8.0, 8.0, np.nan]]), lidar_origin=origin,
                 lidar_hits=hits.astype(np.float32), plan=None, reached=True)


class RecordingHandle:
    """Stands in for a viser handle: remembers its creation arguments and assignments."""

    def __init__(self, scene: RecordingScene, kind: str, name: str, args: tuple,
                 kwargs: dict) -> None:
        self._scene, self.kind, self.name = scene, kind, name
        self.args, self.kwargs = args, kwargs
        self.removed = False
        self.visible = kwargs.get("visible", True)
        if kind == "add_line_segments":
            self.points = args[0]
        if kind == "add_point_cloud":
            self.points = args[0]
        if kind == "add_batched_meshes_simple":
            self.batched_wxyzs, self.batched_positions = args[2], args[3]
        self.position = kwargs.get("position", (0.0, 0.0, 0.0))
        self.wxyz = kwargs.get("wxyz", (1.0, 0.0, 0.0, 0.0))

    def remove(self) -> None:
        self.removed = True
        self._scene.live.pop(self.name, None)


class RecordingScene:
    """Records every ``add_*`` call; ``live`` maps node names to current handles."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, str]] = []
        self.live: dict[str, RecordingHandle] = {}

    def __getattr__(self, kind: str) -> Any:
        if not kind.startswith("add_"):
            raise AttributeError(kind)

        def add(name: str, *args: Any, **kwargs: Any) -> RecordingHandle:
            h = RecordingHandle(self, kind, name, args, kwargs)
            self.calls.append((kind, name))
            self.live[name] = h
            return h

        return add

    def remove_by_name(self, name: str) -> None:
        for k in [k for k in self.live if k == name or k.startswith(name + "/")]:
            self.live.pop(k).removed = True

    def atomic(self) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()
