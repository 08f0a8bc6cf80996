"""A core World as scenario data: what ``hawheel bench --save-scenes`` writes.

The inverse of ``convert`` for worlds without an imported ROS layer: every
parameter section written in full, replayed tracks inline (``replay.samples``), floats
as Python floats so the YAML reads back bitwise (``to_world(world_to_scenario(w))``
runs the same closed loop as ``w``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hawheel_core.scenario import Scenario, validate_data
from hawheel_core.world import World


def _pts(a: Any) -> list[list[float]]:
    return [[float(x) for x in row] for row in np.asarray(a, dtype=float).reshape(-1, 2)]


def _section(obj: Any) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = float(v) if isinstance(v, float) else v
    return out


def _pedestrian(p: Any) -> dict[str, Any]:
    d: dict[str, Any] = {"id": p.id, "behaviour": p.behaviour}
    if p.behaviour == "replay":
        tr = p.track
        d["replay"] = {"samples": [[float(t), float(x), float(y)]
                                   for t, (x, y) in zip(tr.t, tr.xy, strict=True)]}
        return d
    d["position"] = [float(x) for x in np.asarray(p.position, float)]
    d["velocity"] = [float(x) for x in np.asarray(p.velocity, float)]
    if p.goal is not None:
        d["goal"] = [float(x) for x in np.asarray(p.goal, float)]
    if p.behaviour in ("social_force", "orca"):
        d["sees_chair"] = bool(p.sees_chair)
        if p.v_pref is not None:
            d["v_pref"] = float(p.v_pref)
    return d


def world_to_data(world: World, description: str = "") -> dict[str, Any]:
    """Plain scenario data (JSON types) of ``world``; ValueError for a ROS-map layer."""
    if world.map.ros_occupancy is not None:
        raise ValueError("a world with an imported ROS map layer cannot be written inline")
    m = world.map
    data: dict[str, Any] = {
        "version": 1, "name": world.name, "description": description, "seed": int(world.seed),
        "map": {"bounds": _pts(m.bounds), "resolution": float(m.resolution),
                "walls": [_pts(w) for w in m.walls],
                "obstacles": [{"position": [float(x) for x in o.position],
                               "radius": float(o.radius), "n_sides": int(o.n_sides)}
                              for o in m.obstacles]},
        "crowds": [{"polygon": _pts(c.polygon), "probability": float(c.probability)}
                   for c in world.crowds],
        "pedestrians": [_pedestrian(p) for p in world.pedestrians],
        "robot": {"pose": [float(x) for x in world.robot.pose],
                  "speed": float(world.robot.speed),
                  "vehicle": _section(world.robot.vehicle)},
        "goals": [[float(x) for x in np.asarray(g, float).reshape(-1)] for g in world.goals],
        "mpc": _section(world.mpc), "sim": _section(world.sim),
        "lidar": _section(world.lidar),
    }
    if world.global_planner is not None:
        gp = _section(world.global_planner)
        gr = _section(world.global_planner.goal_region)
        gr["center"] = [float(x) for x in gr["center"]]
        gr["size"] = [float(x) for x in gr["size"]]
        gp["goal_region"] = gr
        data["global_planner"] = gp
    return data


def world_to_scenario(world: World, description: str = "") -> Scenario:
    """The validated scenario of ``world`` (``world_to_data``)."""
    return validate_data(world_to_data(world, description), source=world.name or "<world>")


__all__ = ["world_to_data", "world_to_scenario"]
