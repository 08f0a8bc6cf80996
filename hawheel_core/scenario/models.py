"""Pydantic v2 models of the scenario file format (SPEC sections 7 and 12).

Every model forbids unknown keys and non-finite numbers. Numbers are strict
(``true`` or ``"3"`` is not a number; an integer is accepted where a float is
expected). The parameter sections (``mpc``, ``sim``, ``lidar``, ``robot.vehicle``,
``global_planner``) are generated from the core dataclasses (``section_model``), every
other declared field takes its default, bounds and description from there
(``declared``): each parameter is declared once, in ``hawheel_core.params`` /
``hawheel_core.world``.

Field-level checks (ranges, point arity, polygon shape) live here and are
collected together by pydantic; cross-field checks (inside a wall, outside the
bounds, duplicate ids) are in ``checks.py``.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import itertools
import sys
import types
import typing
from typing import Annotated, Any, Literal

import numpy as np
import pydantic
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
from hawheel_core.params import (  # noqa: F401  (the limits are re-exported)
    MAX_DURATION,
    MAX_HORIZON,
    MAX_ITERATIONS,
    MAX_POLYGON_SIDES,
    MAX_POLYGONS,
    MAX_QP_ITERATIONS,
    MAX_SUBSTEPS,
    MIN_TAU,
    Behaviour,
    GlobalPlannerParams,
    GoalRegion,
    LidarParams,
    MpcParams,
    SimParams,
    VehicleParams,
)
from hawheel_core.paramspec import Spec, spec_of
from hawheel_core.world import CrowdCluster, FixedObstacle, MapSpec, PedestrianSpec, RobotSpec

# --- limits: sizes that bound a file's time and memory (issue 21) ------------------------
# Far above any real use (the thesis scenarios use horizon 20, 16 sides, < 40 vertices, < 30
# pedestrians); each bounds one dimension of the work, see scenarios/README.md "Limits".
# The limits of single parameters (MAX_HORIZON, MIN_TAU, ...) are their declared bounds in
# ``hawheel_core.params``, imported above.

MAX_POLYGON_VERTICES = 10_000
"""Vertices of one wall or crowd polygon."""
MAX_TOTAL_VERTICES = 20_000
"""Vertices of all walls and crowd polygons together."""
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
MAX_STEPS = 20_000
"""sim.duration / mpc.tau controller steps of one run."""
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


# --- models generated from the declarations (``hawheel_core.paramspec.param``) ---------------


@functools.cache
def _module_docs(module: str) -> dict[str, dict[str, str]]:
    """Class name -> field name -> docstring of every class in ``module`` (parsed once)."""
    try:
        tree = ast.parse(inspect.getsource(sys.modules[module]))
    except (OSError, TypeError, KeyError):
        return {}
    out: dict[str, dict[str, str]] = {}
    for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
        docs = out.setdefault(cls.name, {})
        for a, b in itertools.pairwise(cls.body):
            if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                    and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                    and isinstance(b.value.value, str)):
                docs[a.target.id] = " ".join(inspect.cleandoc(b.value.value).split())
    return out


def field_docs(cls: type) -> dict[str, str]:
    """Field name -> its docstring (the string under it in the class body), one line."""
    return _module_docs(cls.__module__).get(cls.__name__, {})


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _description(cls: type, name: str, spec: Spec, note: str | None) -> str | None:
    doc = field_docs(cls).get(name)
    parts = [f"[{spec.unit}]"] if spec.unit and f"[{spec.unit}]" not in (doc or "") else []
    parts += [p for p in (doc, note) if p]
    return " ".join(parts) or None


def _each(name: str, spec: Spec):
    """After-validator: every element of a tuple within ``spec``'s bounds."""
    def check(v: tuple) -> tuple:
        for x in v:
            why = spec.violation(x)
            if why is not None:
                if why == "must be > 0":
                    why = "must be positive"
                raise PydanticCustomError("bounds", f"{name} {why}")
        return v
    return check


def _nonzero(name: str, reason: str):
    def check(v: float) -> float:
        if v == 0:
            raise PydanticCustomError("nonzero", f"{name} must not be 0 ({reason})")
        return v
    return check


_SCALARS: dict[Any, Any] = {float: Num, int: Int, bool: Bool, str: str}


def _file_type(tp: Any, name: str, spec: Spec, nested: dict[type, type[BaseModel]]) -> Any:
    """The file's type of a core annotation: strict numbers, [x, y] lists for pairs,
    nested sections as their models; bounds of pairs and non-zero as validators."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(inner) != 1:
            raise TypeError(f"{name}: only X | None unions are supported, got {tp}")
        return _file_type(inner[0], name, spec, nested) | None
    if tp in nested:
        return nested[tp]
    if typing.get_origin(tp) is Literal:
        return tp
    if typing.get_origin(tp) is tuple and typing.get_args(tp) == (float, float):
        return (Annotated[Point, AfterValidator(_each(name, spec))] if spec.bounds()
                else Point)
    if tp not in _SCALARS:
        raise TypeError(f"{name}: no file type for {tp}")
    if spec.nonzero is not None:
        return Annotated[_SCALARS[tp], AfterValidator(_nonzero(name, spec.nonzero))]
    return _SCALARS[tp]


def declared(cls: type, name: str, note: str | None = None,
             default: Any = dataclasses.MISSING) -> Any:
    """The pydantic ``Field`` of ``cls.name``: its declared default (or ``default``), bounds
    (scalars) and description (unit, docstring, ``note``)."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    spec = spec_of(f)
    hint = _hints(cls)[name]
    kw: dict[str, Any] = {} if typing.get_origin(hint) is tuple else dict(spec.bounds())
    if spec.min_length is not None:
        kw["min_length"] = spec.min_length
    desc = _description(cls, name, spec, note)
    if desc is not None:
        kw["description"] = desc
    if default is not dataclasses.MISSING:
        return Field(default, **kw)
    if f.default_factory is not dataclasses.MISSING:
        return Field(default_factory=f.default_factory, **kw)
    if f.default is dataclasses.MISSING:
        return Field(..., **kw)
    return Field(f.default, **kw)


def section_model(cls: type, name: str, doc: str | None = None,
                  nested: dict[type, type[BaseModel]] | None = None,
                  notes: dict[str, str] | None = None) -> type[BaseModel]:
    """The pydantic model of the core parameter set ``cls``: one field per dataclass field,
    its type, default, bounds and description from the declaration (``declared``)."""
    nested = nested or {}
    hints = _hints(cls)
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        tp = _file_type(hints[f.name], f.name, spec_of(f), nested)
        fields[f.name] = (tp, declared(cls, f.name, (notes or {}).get(f.name)))
    model = pydantic.create_model(name, __base__=_Model, __module__=__name__, **fields)
    model.__doc__ = doc
    return model


# --- map ----------------------------------------------------------------------------


class ObstacleModel(_Model):
    """A fixed obstacle of limited size (a virtual box, thesis 3.3)."""

    position: Point
    radius: Num = declared(FixedObstacle, "radius")
    n_sides: Int = declared(FixedObstacle, "n_sides")


class RosMapModel(_Model):
    """A ROS ``map_server`` map imported as the binary layer."""

    yaml: str = Field(min_length=1, description="Path of the map YAML, relative to the scenario")


class MapModel(_Model):
    bounds: tuple[Point, Point] = Field(description="[[xmin, ymin], [xmax, ymax]] [m]")
    resolution: Num = declared(MapSpec, "resolution", note=(
        f"The grid (bounds extent / resolution) has at most {MAX_GRID_CELLS} cells."))
    walls: list[Polygon] = Field(default_factory=list, max_length=MAX_POLYGONS, description=(
        f"Wall polygons; with the crowd polygons at most {MAX_TOTAL_VERTICES} vertices"))
    obstacles: list[ObstacleModel] = Field(default_factory=list, max_length=MAX_OBSTACLES)
    ros_map: RosMapModel | None = None


# --- crowds and pedestrians -------------------------------------------------------


class CrowdModel(_Model):
    """A crowd cluster: a polygon with a probability or a people-count series."""

    polygon: Polygon
    probability: Num | None = declared(CrowdCluster, "probability", default=None)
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


class PedestrianModel(_Model):
    id: PedId
    position: Point | None = Field(None, description="Start [m]; from the track for replay")
    velocity: Point | None = Field(None, description="Start velocity [m/s]; from the track")
    behaviour: Behaviour = declared(PedestrianSpec, "behaviour")
    goal: Point | None = None
    sees_chair: Bool = declared(PedestrianSpec, "sees_chair")
    v_pref: Num | None = declared(PedestrianSpec, "v_pref")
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


VehicleModel = section_model(VehicleParams, "VehicleModel",
                             "VehicleParams, every field optional.")


class RobotModel(_Model):
    pose: Pose
    speed: Num = declared(RobotSpec, "speed")
    vehicle: VehicleModel = Field(default_factory=VehicleModel)  # type: ignore[valid-type]


# --- planners and simulation ----------------------------------------------------------------

GoalRegionModel = section_model(GoalRegion, "GoalRegionModel")
GlobalPlannerModel = section_model(
    GlobalPlannerParams, "GlobalPlannerModel",
    "GlobalPlannerParams; only ``goal_region`` is required.",
    nested={GoalRegion: GoalRegionModel})
MpcModel = section_model(MpcParams, "MpcModel", "MpcParams (SPEC section 3), every field optional.")
SimModel = section_model(SimParams, "SimModel", notes={
    "duration": f"At most {MAX_STEPS} controller steps (duration / mpc.tau)."})
LidarModel = section_model(LidarParams, "LidarModel", notes={
    "resolution": f"At most {MAX_LIDAR_BEAMS} beams (fov / resolution)."})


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
