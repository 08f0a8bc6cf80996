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
import shapely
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

# --- limits: sizes that bound a file's time and memory (issue 21) ------------------------
# Far above any real use (the thesis scenarios use horizon 20, 16 sides, < 40 vertices, < 30
# pedestrians); each bounds one dimension of the work, see scenarios/README.md "Limits".

MAX_HORIZON = 100
"""mpc.horizon [steps]: QP size grows linearly, the dense active-set solve cubically."""
MAX_POLYGON_SIDES = 64
"""mpc.speed_polygon_sides, mpc.ped_sides, map.obstacles[].n_sides [vertices]."""
MAX_POLYGON_VERTICES = 10_000
"""Vertices of one wall or crowd polygon."""
MAX_TOTAL_VERTICES = 20_000
"""Vertices of all walls and crowd polygons together."""
MAX_POLYGONS = 10_000
"""map.walls, crowds [polygons]."""
MAX_OBSTACLES = 1_000
"""map.obstacles."""
MAX_PEDESTRIANS = 200
"""pedestrians (social force and the lidar are quadratic / linear in them per step)."""
MAX_GOALS = 1_000
"""goals (MPC waypoints)."""
MAX_COUNTS = 10_000
"""crowds[].counts: people-count samples of one crowd."""
MAX_GRID_CELLS = 10_000_000
"""(map.bounds extent / map.resolution) cells of the occupancy grid (float64 layers:
80 MB each)."""
MAX_LIDAR_BEAMS = 3_600
"""lidar.fov / lidar.resolution beams per unit and scan."""
MAX_SUBSTEPS = 100
"""sim.substeps per controller step."""
MIN_TAU = 0.01
"""Lower bound of mpc.tau [s]."""
MAX_DURATION = 3_600.0
"""sim.duration [s] of simulated time."""
MAX_STEPS = 20_000
"""sim.duration / mpc.tau controller steps of one run."""
MAX_ITERATIONS = 100_000_000
"""global_planner.iterations (RRT* n_iter; the tree holds up to 2 n_iter nodes)."""
MAX_QP_ITERATIONS = 1_000_000
"""mpc.max_iter (QP solver iteration cap)."""
MAX_INT = 2**63 - 1
"""Largest id or count: a machine integer."""
MAX_TRACK_SAMPLES = 100_000
"""Samples of one inline replay track (an hour at 2.5 Hz, ETH/UCY's rate, is 9000)."""
MAX_SEED = 2**64 - 1
"""Largest seed (numpy's generators take 64-bit seeds)."""


def _not_bool(v: Any) -> Any:
    if isinstance(v, bool):
        raise PydanticCustomError("bool_type", "expected the number 1, got a boolean")
    return v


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


def _self_intersects(p: np.ndarray, tol: float = geometry.TOL) -> bool:
    """``geometry.polygon_self_intersects`` in O(n log n): the degenerate-ring tests
    (zero-length edge, collinear spike) in numpy, crossing or touching non-adjacent edges
    by GEOS's simplicity test of the ring (shapely) instead of all pairs of edges."""
    if len(p) > 1 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    if len(p) < 3:
        return True
    d = np.roll(p, -1, axis=0) - p
    lengths = np.hypot(d[:, 0], d[:, 1])
    if np.any(lengths <= tol):
        return True
    dn = np.roll(d, -1, axis=0)
    cr = d[:, 0] * dn[:, 1] - d[:, 1] * dn[:, 0]
    dot = np.sum(d * dn, axis=1)
    if np.any((np.abs(cr) <= tol * lengths * np.roll(lengths, -1)) & (dot < 0)):
        return True
    return not bool(shapely.is_simple(shapely.linearrings(p)))


def _polygon_shape(v: list[tuple[float, float]]) -> list[tuple[float, float]]:
    if len(v) < 3:
        raise PydanticCustomError(
            "polygon_vertices", f"a polygon needs at least 3 vertices, got {len(v)}"
        )
    p = np.asarray(v, dtype=float)
    if _self_intersects(p):
        raise PydanticCustomError(
            "polygon_self_intersects", "polygon is self-intersecting or degenerate"
        )
    if abs(geometry.polygon_area(p)) <= 1e-12:
        raise PydanticCustomError("polygon_area", "polygon has zero area")
    return v


Polygon = Annotated[list[Point], Field(max_length=MAX_POLYGON_VERTICES),
                    AfterValidator(_polygon_shape)]
"""Vertices [[x, y], ...] [m], at least 3, at most MAX_POLYGON_VERTICES, simple."""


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
    n_sides: Int = Field(_OBST["n_sides"], ge=3, le=MAX_POLYGON_SIDES)


class RosMapModel(_Model):
    """A ROS ``map_server`` map imported as the binary layer."""

    yaml: str = Field(min_length=1, description="Path of the map YAML, relative to the scenario")


class MapModel(_Model):
    bounds: tuple[Point, Point] = Field(description="[[xmin, ymin], [xmax, ymax]] [m]")
    resolution: Num = Field(_MAP["resolution"], gt=0, description=(
        f"Cell size [m]; the grid (bounds extent / resolution) has at most {MAX_GRID_CELLS} "
        "cells"))
    walls: list[Polygon] = Field(default_factory=list, max_length=MAX_POLYGONS, description=(
        f"Wall polygons; with the crowd polygons at most {MAX_TOTAL_VERTICES} vertices"))
    obstacles: list[ObstacleModel] = Field(default_factory=list, max_length=MAX_OBSTACLES)
    ros_map: RosMapModel | None = None


# --- crowds and pedestrians -------------------------------------------------------


class CrowdModel(_Model):
    """A crowd cluster: a polygon with a probability or a people-count series."""

    polygon: Polygon
    probability: Num | None = Field(None, ge=0, le=1)
    counts: list[Annotated[Int, Field(ge=0, le=MAX_INT)]] | None = Field(
        None, min_length=1, max_length=MAX_COUNTS)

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
    then shifted by ``offset``; the sample at ``t_start`` becomes t = 0. Instead of
    ``file`` and ``ped_id``, ``samples`` may give the track inline ([t, x, y] rows,
    e.g. a benchmark scene written by ``hawheel bench --save-scenes``).
    """

    file: str | None = Field(
        None, min_length=1,
        description="Dataset name in the pedestrian data directory (e.g. 'zara1') or a CSV path",
    )
    ped_id: Int | None = Field(None, ge=-MAX_INT, le=MAX_INT)
    samples: list[Annotated[tuple[Num, Num, Num], BeforeValidator(_arity(3))]] | None = Field(
        None, min_length=1, max_length=MAX_TRACK_SAMPLES,
        description="Inline track rows [t, x, y] [s, m, m], t increasing")
    t_start: Num = 0.0
    offset: Point = (0.0, 0.0)
    rotation: Num = 0.0

    @model_validator(mode="after")
    def _file_or_samples(self) -> ReplayModel:
        if (self.file is None) == (self.samples is None):
            raise PydanticCustomError("replay_one_of", "give exactly one of 'file' or 'samples'")
        if self.file is not None and self.ped_id is None:
            raise PydanticCustomError("replay_ped_id", "'file' needs 'ped_id'")
        if self.samples is not None and any(
                b[0] <= a[0] for a, b in zip(self.samples, self.samples[1:], strict=False)):
            raise PydanticCustomError("replay_order", "'samples' times must increase")
        return self


Behaviour = Literal["constant", "social_force", "orca", "replay"]


class PedestrianModel(_Model):
    id: PedId
    position: Point | None = Field(None, description="Start [m]; from the track for replay")
    velocity: Point | None = Field(None, description="Start velocity [m/s]; from the track")
    behaviour: Behaviour = "constant"
    goal: Point | None = None
    sees_chair: Bool = Field(True, description="social_force/orca: avoid the chair (False: "
                                               "ignore it)")
    v_pref: Num | None = Field(None, gt=0, description="social_force/orca: desired speed [m/s]")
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
    iterations: Int = Field(_GP["iterations"], ge=1, le=MAX_ITERATIONS)
    w_p: Num = Field(_GP["w_p"], ge=0)
    crowd_cost: Literal["exposure", "thesis"] = _GP["crowd_cost"]
    n_sigma: Int = Field(_GP["n_sigma"], ge=1, le=1000)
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

    tau: Num = Field(_MPC["tau"], ge=MIN_TAU, le=10.0, description="[s]")
    horizon: Int = Field(_MPC["horizon"], ge=2, le=MAX_HORIZON, description="[steps]")
    eps: Annotated[Num, AfterValidator(_nonzero_eps)] = _MPC["eps"]
    q: Num = Field(_MPC["q"], ge=0)
    r: Num = Field(_MPC["r"], gt=0)
    n_aux: Num = Field(_MPC["n_aux"], gt=0.5, description="> 0.5 so the terminal weight exists")
    v_max: Num = Field(_MPC["v_max"], gt=0, le=3.0, description="[m/s] a wheelchair's range")
    a_max: Num = Field(_MPC["a_max"], gt=0, le=3.0, description="[m/s^2] a wheelchair's range")
    speed_mode: Literal["polygon", "thesis"] = _MPC["speed_mode"]
    speed_polygon_sides: Int = Field(_MPC["speed_polygon_sides"], ge=3, le=MAX_POLYGON_SIDES)
    soft_position: Bool = _MPC["soft_position"]
    dl_sl: Num = Field(_MPC["dl_sl"], ge=0)
    s_p: Num = Field(_MPC["s_p"], gt=0)
    s_a: Num = Field(_MPC["s_a"], gt=0)
    dv_sl_max: Num = Field(_MPC["dv_sl_max"], ge=0)
    l1_weight: Num = Field(_MPC["l1_weight"], gt=0)
    ped_side: Num = Field(_MPC["ped_side"], gt=0)
    ped_sides: Int = Field(_MPC["ped_sides"], ge=3, le=MAX_POLYGON_SIDES)
    v_still: Num = Field(_MPC["v_still"], ge=0)
    wall_range: Num = Field(_MPC["wall_range"], gt=0)
    max_walls: Int = Field(_MPC["max_walls"], ge=0, le=MAX_POLYGONS)
    wall_margin: Num = Field(_MPC["wall_margin"], ge=0)
    ped_margin: Num = Field(_MPC["ped_margin"], ge=0)
    turn_clearance: Num = Field(_MPC["turn_clearance"], ge=0)
    footprint: Literal["point", "rectangle"] = _MPC["footprint"]
    reverse_speed: Num = Field(_MPC["reverse_speed"], ge=0)
    switch_radius: Num = Field(_MPC["switch_radius"], gt=0)
    goal_tolerance: Num = Field(_MPC["goal_tolerance"], gt=0)
    heading_tolerance: Num = Field(_MPC["heading_tolerance"], gt=0)
    k_theta: Num = Field(_MPC["k_theta"], gt=0)
    max_iter: Int = Field(_MPC["max_iter"], ge=1, le=MAX_QP_ITERATIONS)
    time_limit: Num = Field(_MPC["time_limit"], gt=0)
    reference: Literal["trajectory", "waypoints"] = _MPC["reference"]
    backend: str = Field(_MPC["backend"], min_length=1)
    passing_people: Int = Field(_MPC["passing_people"], ge=0, le=3)
    passing_range: Num = Field(_MPC["passing_range"], ge=0)
    passing_hysteresis: Num = Field(_MPC["passing_hysteresis"], ge=0, le=1)
    passing_hysteresis_abs: Num = Field(_MPC["passing_hysteresis_abs"], ge=0)
    ped_growth: Num = Field(_MPC["ped_growth"], ge=0)
    personal_gap: Num = Field(_MPC["personal_gap"], ge=0)
    proxemic_weight: Num = Field(_MPC["proxemic_weight"], ge=0)
    people_filter: Literal["reach", "range"] = _MPC["people_filter"]
    max_people: Int = Field(_MPC["max_people"], ge=1)
    density_radius: Num = Field(_MPC["density_radius"], ge=0)
    density_speed: Num = Field(_MPC["density_speed"], ge=0)
    density_v_min: Num = Field(_MPC["density_v_min"], gt=0)


class SimModel(_Model):
    duration: Num = Field(_SIM["duration"], gt=0, le=MAX_DURATION, description=(
        f"[s]; at most {MAX_STEPS} controller steps (duration / mpc.tau)"))
    substeps: Int = Field(_SIM["substeps"], ge=1, le=MAX_SUBSTEPS)
    perception: Bool = _SIM["perception"]
    detector_noise: Num = Field(_SIM["detector_noise"], ge=0)
    detector_velocity: Literal["difference", "true"] = _SIM["detector_velocity"]
    lidar: Bool = _SIM["lidar"]
    stop_on_collision: Bool = _SIM["stop_on_collision"]
    wall_clock_limits: Bool = _SIM["wall_clock_limits"]
    chair: Literal["mpc", "orca", "sf", "straight"] = _SIM["chair"]
    goal_radius: Num | None = Field(_SIM["goal_radius"], gt=0)


class LidarModel(_Model):
    fov: Num = Field(_LIDAR["fov"], gt=0, le=2 * math.pi, description="[rad]")
    resolution: Num = Field(_LIDAR["resolution"], gt=0, description=(
        f"[rad]; at most {MAX_LIDAR_BEAMS} beams (fov / resolution)"))
    range_max: Num = Field(_LIDAR["range_max"], gt=0, le=1000.0, description="[m]")
    rate_hz: Num = Field(_LIDAR["rate_hz"], gt=0, le=1000.0, description="[Hz]")


# --- the whole file -------------------------------------------------------------------------


class Scenario(_Model):
    """A scenario file (format version 1)."""

    model_config = ConfigDict(
        **_STRICT, title="hawheel scenario", json_schema_extra={"$id": "hawheel-scenario-v1"}
    )

    version: Annotated[Literal[1], BeforeValidator(_not_bool)]
    name: str = ""
    description: str = Field("", description="What the scenario must show")
    seed: Int = Field(0, ge=0, le=MAX_SEED)
    map: MapModel
    crowds: list[CrowdModel] = Field(default_factory=list, max_length=MAX_POLYGONS)
    pedestrians: list[PedestrianModel] = Field(default_factory=list,
                                               max_length=MAX_PEDESTRIANS)
    robot: RobotModel
    goals: list[Waypoint] = Field(
        default_factory=list, max_length=MAX_GOALS,
        description="MPC waypoints [x, y] or [x, y, theta]"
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
