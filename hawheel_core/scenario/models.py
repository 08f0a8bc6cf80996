"""Pydantic v2 models of the scenario file format (SPEC sections 7 and 12).

Every model forbids unknown keys and non-finite numbers. Numbers are strict
(``true`` or ``"3"`` is not a number; an integer is accepted where a float is
expected). Defaults are read from the frozen core dataclasses of
``hawheel_core.params`` / ``hawheel_core.world`` so they are never duplicated.

Field-level checks (ranges, point arity, polygon shape) live here and are
collected together by pydantic; cross-field checks (inside a wall, outside the
bounds, duplicate ids) are in ``checks.py``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    model_validator,
)
from pydantic_core import PydanticCustomError

from hawheel_core import geometry
from hawheel_core.params import (
    GlobalPlannerParams,
    GoalRegion,
    LidarParams,
    MpcParams,
    SimParams,
    VehicleParams,
)
from hawheel_core.world import FixedObstacle, MapSpec

# --- defaults from the core dataclasses -----------------------------------------------


def _defaults(cls: type) -> dict[str, Any]:
    """Field name -> default of a dataclass (fields without a default are left out)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


_VEH = _defaults(VehicleParams)
_MPC = _defaults(MpcParams)
_GOAL = _defaults(GoalRegion)
_GP = _defaults(GlobalPlannerParams)
_SIM = _defaults(SimParams)
_LIDAR = _defaults(LidarParams)
_MAP = _defaults(MapSpec)
_OBST = _defaults(FixedObstacle)

# --- scalar and point types ---------------------------------------------------------------

Num = StrictFloat
Int = StrictInt
Bool = StrictBool


def _arity(*allowed: int):
    """Before-validator: a list of ``allowed`` numbers (element types checked afterwards)."""
    want = " or ".join(str(a) for a in allowed)

    def check(v: Any) -> Any:
        if not isinstance(v, list | tuple):
            raise PydanticCustomError("point_type", f"expected a list of {want} numbers")
        if len(v) not in allowed:
            raise PydanticCustomError(
                "point_arity", f"expected {want} numbers, got {len(v)}"
            )
        return v

    return check


Point = Annotated[tuple[Num, Num], BeforeValidator(_arity(2))]
"""[x, y] [m] (or [vx, vy] [m/s])."""
Pose = Annotated[tuple[Num, Num, Num], BeforeValidator(_arity(3))]
"""[x, y, theta] [m, m, rad]."""
Waypoint = Annotated[tuple[Num, ...], BeforeValidator(_arity(2, 3))]
"""[x, y] or [x, y, theta]."""


def _polygon_shape(v: list[tuple[float, float]]) -> list[tuple[float, float]]:
    if len(v) < 3:
        raise PydanticCustomError(
            "polygon_vertices", f"a polygon needs at least 3 vertices, got {len(v)}"
        )
    p = np.asarray(v, dtype=float)
    if geometry.polygon_self_intersects(p):
        raise PydanticCustomError(
            "polygon_self_intersects", "polygon is self-intersecting or degenerate"
        )
    if abs(geometry.polygon_area(p)) <= 1e-12:
        raise PydanticCustomError("polygon_area", "polygon has zero area")
    return v


Polygon = Annotated[list[Point], AfterValidator(_polygon_shape)]
"""Vertices [[x, y], ...] [m], at least 3, simple (not self-intersecting)."""


def _ped_id(v: Any) -> Any:
    # YAML turns `id: 1` into an int; ids are names, so accept and keep the text.
    if isinstance(v, int) and not isinstance(v, bool):
        return str(v)
    return v


PedId = Annotated[str, BeforeValidator(_ped_id), Field(min_length=1)]

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True)


class _Model(BaseModel):
    model_config = _STRICT


# --- map ----------------------------------------------------------------------------


class ObstacleModel(_Model):
    """A fixed obstacle of limited size (a virtual box, thesis 3.3)."""

    position: Point
    radius: Num = Field(gt=0)
    n_sides: Int = Field(_OBST["n_sides"], ge=3)


class RosMapModel(_Model):
    """A ROS ``map_server`` map imported as the binary layer."""

    yaml: str = Field(min_length=1, description="Path of the map YAML, relative to the scenario")


class MapModel(_Model):
    bounds: tuple[Point, Point] = Field(description="[[xmin, ymin], [xmax, ymax]] [m]")
    resolution: Num = Field(_MAP["resolution"], gt=0, description="Cell size [m]")
    walls: list[Polygon] = Field(default_factory=list)
    obstacles: list[ObstacleModel] = Field(default_factory=list)
    ros_map: RosMapModel | None = None


# --- crowds and pedestrians -------------------------------------------------------


class CrowdModel(_Model):
    """A crowd cluster: a polygon with a probability or a people-count series."""

    polygon: Polygon
    probability: Num | None = Field(None, ge=0, le=1)
    counts: list[Annotated[Int, Field(ge=0)]] | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _one_of(self) -> CrowdModel:
        if (self.probability is None) == (self.counts is None):
            raise PydanticCustomError(
                "crowd_one_of", "give exactly one of 'probability' or 'counts'"
            )
        return self


class ReplayModel(_Model):
    """A recorded track (CSV ``t,ped_id,x,y``) shifted into the scenario frame.

    Recorded positions are rotated by ``rotation`` about the recording's origin,
    then shifted by ``offset``; the sample at ``t_start`` becomes t = 0.
    """

    file: str = Field(
        min_length=1,
        description="Dataset name in the pedestrian data directory (e.g. 'zara1') or a CSV path",
    )
    ped_id: Int
    t_start: Num = 0.0
    offset: Point = (0.0, 0.0)
    rotation: Num = 0.0


Behaviour = Literal["constant", "social_force", "replay"]


class PedestrianModel(_Model):
    id: PedId
    position: Point | None = Field(None, description="Start [m]; from the track for replay")
    velocity: Point | None = Field(None, description="Start velocity [m/s]; from the track")
    behaviour: Behaviour = "constant"
    goal: Point | None = None
    replay: ReplayModel | None = None

    @model_validator(mode="after")
    def _by_behaviour(self) -> PedestrianModel:
        if self.behaviour == "replay":
            if self.replay is None:
                raise PydanticCustomError("replay_missing", "behaviour 'replay' needs 'replay'")
        else:
            missing = [k for k in ("position", "velocity") if getattr(self, k) is None]
            if missing:
                raise PydanticCustomError(
                    "ped_missing", "behaviour '{b}' needs {m}",
                    {"b": self.behaviour, "m": " and ".join(missing)},
                )
            if self.replay is not None:
                raise PydanticCustomError(
                    "replay_unused", "'replay' given but behaviour is '{b}'",
                    {"b": self.behaviour},
                )
        return self


# --- robot --------------------------------------------------------------------------------


class VehicleModel(_Model):
    """VehicleParams, every field optional."""

    wheel_radius: Num = Field(_VEH["wheel_radius"], gt=0)
    track: Num = Field(_VEH["track"], gt=0)
    length: Num = Field(_VEH["length"], gt=0)
    width: Num = Field(_VEH["width"], gt=0)
    footprint_offset: Num = _VEH["footprint_offset"]
    w_max: Num = Field(_VEH["w_max"], gt=0)
    wheel_speed_max: Num = Field(_VEH["wheel_speed_max"], gt=0)


class RobotModel(_Model):
    pose: Pose
    speed: Num = Field(0.0, ge=0)
    vehicle: VehicleModel = Field(default_factory=VehicleModel)


# --- planners and simulation ----------------------------------------------------------------


class GoalRegionModel(_Model):
    center: Point
    size: Annotated[Point, AfterValidator(lambda v: _positive_pair(v, "size"))] = _GOAL["size"]
    heading: Num | None = _GOAL["heading"]
    heading_tolerance: Num = Field(_GOAL["heading_tolerance"], gt=0)
    speed: Num = Field(_GOAL["speed"], ge=0)


def _positive_pair(v: tuple[float, float], what: str) -> tuple[float, float]:
    if v[0] <= 0 or v[1] <= 0:
        raise PydanticCustomError("positive", f"{what} must be positive")
    return v


class GlobalPlannerModel(_Model):
    """GlobalPlannerParams; only ``goal_region`` is required."""

    goal_region: GoalRegionModel
    planner: Literal["rrt", "lattice"] = _GP["planner"]
    database: str = Field(_GP["database"], min_length=1)
    iterations: Int = Field(_GP["iterations"], ge=1)
    w_p: Num = Field(_GP["w_p"], ge=0)
    crowd_cost: Literal["exposure", "thesis"] = _GP["crowd_cost"]
    n_sigma: Int = Field(_GP["n_sigma"], ge=1)
    goal_bias: Num = Field(_GP["goal_bias"], ge=0, le=1)
    gamma: Num | None = Field(_GP["gamma"], gt=0)
    start_speed: Num = Field(_GP["start_speed"], ge=0)
    time_limit: Num | None = Field(_GP["time_limit"], gt=0)
    segment_spacing: Num = Field(_GP["segment_spacing"], gt=0)


def _nonzero_eps(v: float) -> float:
    if v == 0:
        raise PydanticCustomError("eps_zero", "eps must not be 0 (T(theta, eps) is singular)")
    return v


class MpcModel(_Model):
    """MpcParams (SPEC section 3), every field optional."""

    tau: Num = Field(_MPC["tau"], gt=0)
    horizon: Int = Field(_MPC["horizon"], ge=2)
    eps: Annotated[Num, AfterValidator(_nonzero_eps)] = _MPC["eps"]
    q: Num = Field(_MPC["q"], ge=0)
    r: Num = Field(_MPC["r"], gt=0)
    n_aux: Num = Field(_MPC["n_aux"], gt=0.5, description="> 0.5 so the terminal weight exists")
    v_max: Num = Field(_MPC["v_max"], gt=0)
    a_max: Num = Field(_MPC["a_max"], gt=0)
    speed_mode: Literal["polygon", "thesis"] = _MPC["speed_mode"]
    speed_polygon_sides: Int = Field(_MPC["speed_polygon_sides"], ge=3)
    soft_position: Bool = _MPC["soft_position"]
    dl_sl: Num = Field(_MPC["dl_sl"], ge=0)
    s_p: Num = Field(_MPC["s_p"], gt=0)
    s_a: Num = Field(_MPC["s_a"], gt=0)
    dv_sl_max: Num = Field(_MPC["dv_sl_max"], ge=0)
    l1_weight: Num = Field(_MPC["l1_weight"], gt=0)
    ped_side: Num = Field(_MPC["ped_side"], gt=0)
    ped_sides: Int = Field(_MPC["ped_sides"], ge=3)
    v_still: Num = Field(_MPC["v_still"], ge=0)
    wall_range: Num = Field(_MPC["wall_range"], gt=0)
    max_walls: Int = Field(_MPC["max_walls"], ge=0)
    wall_margin: Num = Field(_MPC["wall_margin"], ge=0)
    ped_margin: Num = Field(_MPC["ped_margin"], ge=0)
    turn_clearance: Num = Field(_MPC["turn_clearance"], ge=0)
    footprint: Literal["point", "rectangle"] = _MPC["footprint"]
    reverse_speed: Num = Field(_MPC["reverse_speed"], ge=0)
    switch_radius: Num = Field(_MPC["switch_radius"], gt=0)
    goal_tolerance: Num = Field(_MPC["goal_tolerance"], gt=0)
    heading_tolerance: Num = Field(_MPC["heading_tolerance"], gt=0)
    k_theta: Num = Field(_MPC["k_theta"], gt=0)
    max_iter: Int = Field(_MPC["max_iter"], ge=1)
    time_limit: Num = Field(_MPC["time_limit"], gt=0)
    backend: str = Field(_MPC["backend"], min_length=1)


class SimModel(_Model):
    duration: Num = Field(_SIM["duration"], gt=0)
    substeps: Int = Field(_SIM["substeps"], ge=1)
    perception: Bool = _SIM["perception"]
    detector_noise: Num = Field(_SIM["detector_noise"], ge=0)
    lidar: Bool = _SIM["lidar"]
    stop_on_collision: Bool = _SIM["stop_on_collision"]
    wall_clock_limits: Bool = _SIM["wall_clock_limits"]


class LidarModel(_Model):
    fov: Num = Field(_LIDAR["fov"], gt=0, le=2 * math.pi, description="[rad]")
    resolution: Num = Field(_LIDAR["resolution"], gt=0, description="[rad]")
    range_max: Num = Field(_LIDAR["range_max"], gt=0, description="[m]")
    rate_hz: Num = Field(_LIDAR["rate_hz"], gt=0, description="[Hz]")


# --- the whole file -------------------------------------------------------------------------


class Scenario(_Model):
    """A scenario file (format version 1)."""

    model_config = ConfigDict(
        **_STRICT, title="hawheel scenario", json_schema_extra={"$id": "hawheel-scenario-v1"}
    )

    version: Literal[1]
    name: str = ""
    description: str = Field("", description="What the scenario must show")
    seed: Int = Field(0, ge=0)
    map: MapModel
    crowds: list[CrowdModel] = Field(default_factory=list)
    pedestrians: list[PedestrianModel] = Field(default_factory=list)
    robot: RobotModel
    goals: list[Waypoint] = Field(
        default_factory=list, description="MPC waypoints [x, y] or [x, y, theta]"
    )
    global_planner: GlobalPlannerModel | None = None
    mpc: MpcModel = Field(default_factory=MpcModel)
    sim: SimModel = Field(default_factory=SimModel)
    lidar: LidarModel = Field(default_factory=LidarModel)


#: (pydantic section model, core dataclass) pairs whose field names must match one to one.
SECTIONS: tuple[tuple[type[BaseModel], type], ...] = (
    (VehicleModel, VehicleParams),
    (MpcModel, MpcParams),
    (GoalRegionModel, GoalRegion),
    (GlobalPlannerModel, GlobalPlannerParams),
    (SimModel, SimParams),
    (LidarModel, LidarParams),
)
