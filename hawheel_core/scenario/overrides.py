"""Validated parameter overrides of a World: ``with_params(world, mpc={"v_max": 0.5})``.

Each value is validated as the same key of a scenario file would be (the section models
of ``models``, generated from the declarations in ``hawheel_core.params``), then the core
parameter set is rebuilt with ``dataclasses.replace`` (which checks the declared bounds
again). Every problem is reported at once, as a :class:`ScenarioError`.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from hawheel_core.scenario.errors import Problem, ScenarioError
from hawheel_core.scenario.models import (
    MAX_LIDAR_BEAMS,
    MAX_STEPS,
    GlobalPlannerModel,
    GoalRegionModel,
    LidarModel,
    MpcModel,
    SimModel,
    VehicleModel,
)
from hawheel_core.world import World

#: Section name -> its model (``vehicle`` is ``robot.vehicle`` in a file).
SECTIONS: dict[str, type[BaseModel]] = {
    "mpc": MpcModel, "sim": SimModel, "lidar": LidarModel, "vehicle": VehicleModel,
    "global_planner": GlobalPlannerModel,
}
_NESTED: dict[str, type[BaseModel]] = {"goal_region": GoalRegionModel}


def _field_problem(where: str, exc: ValidationError) -> list[str]:
    from hawheel_core.scenario import _pydantic_findings

    return [f"{where}: {msg}" for _, msg in _pydantic_findings(exc)]


def _override(obj: Any, model: type[BaseModel], updates: Any, where: str,
              problems: list[str]) -> Any:
    """``obj`` (a core parameter set) with ``updates`` validated by ``model``; None (and
    ``problems`` appended) when any is bad."""
    if not isinstance(updates, Mapping):
        problems.append(f"{where}: expected a mapping (key: value), got "
                        f"{type(updates).__name__}")
        return None
    n = len(problems)
    changes: dict[str, Any] = {}
    probe = model.model_construct()
    for key, value in updates.items():
        loc = f"{where}.{key}"
        if key not in model.model_fields:
            near = difflib.get_close_matches(str(key), list(model.model_fields), n=1)
            problems.append(f"{loc}: unknown key"
                            + (f" (did you mean {near[0]!r}?)" if near else ""))
            continue
        if key in _NESTED and isinstance(value, Mapping):
            new = _override(getattr(obj, key), _NESTED[key], value, loc, problems)
            if new is not None:
                changes[key] = new
            continue
        try:
            model.__pydantic_validator__.validate_assignment(probe, key, value)
        except ValidationError as exc:
            problems += _field_problem(loc, exc)
            continue
        changes[key] = getattr(probe, key)
    if len(problems) > n:
        return None
    try:
        return dataclasses.replace(obj, **changes)
    except ValueError as exc:  # a declared bound (the models hold the same ones)
        problems.append(f"{where}: {exc}")
        return None


def with_params(world: World, **sections: Mapping[str, Any]) -> World:
    """A new World with the given parameters changed, e.g. ``with_params(w, mpc={"v_max":
    0.5}, sim={"duration": 30.0}, global_planner={"goal_region": {"size": [2, 2]}})``.

    Sections: ``mpc``, ``sim``, ``lidar``, ``vehicle`` (the robot's), ``global_planner``.
    Raises ScenarioError (a ValueError) naming every unknown section or key and every bad
    value, with the scenario file's messages; ``world`` is left as it was."""
    problems: list[str] = []
    new: dict[str, Any] = {}
    for name, updates in sections.items():
        if name not in SECTIONS:
            near = difflib.get_close_matches(name, list(SECTIONS), n=1)
            problems.append(f"{name}: unknown parameter section"
                            + (f" (did you mean {near[0]!r}?)" if near else "")
                            + f"; known: {', '.join(SECTIONS)}")
            continue
        obj = world.robot.vehicle if name == "vehicle" else getattr(world, name)
        if obj is None:
            problems.append(f"{name}: the world has no {name} section to change")
            continue
        changed = _override(obj, SECTIONS[name], updates, name, problems)
        if changed is not None:
            new[name] = changed
    if not problems:
        problems += _limits(new.get("mpc", world.mpc), new.get("sim", world.sim),
                            new.get("lidar", world.lidar))
    if problems:
        raise ScenarioError([Problem("", None, p) for p in problems])
    if "vehicle" in new:
        new["robot"] = dataclasses.replace(world.robot, vehicle=new.pop("vehicle"))
    return dataclasses.replace(world, **new)


def _limits(mpc: Any, sim: Any, lidar: Any) -> list[str]:
    """The cross-section limits of a scenario file (``checks.check_limits``) on parameters."""
    out = []
    steps = sim.duration / mpc.tau
    if not steps <= MAX_STEPS:
        out.append(f"sim.duration: {steps:.3g} controller steps (duration / mpc.tau); at "
                   f"most {MAX_STEPS}")
    beams = lidar.fov / lidar.resolution
    if not beams <= MAX_LIDAR_BEAMS:
        out.append(f"lidar.resolution: {beams:.3g} beams per scan (fov / resolution); at "
                   f"most {MAX_LIDAR_BEAMS}")
    return out


__all__ = ["SECTIONS", "with_params"]
