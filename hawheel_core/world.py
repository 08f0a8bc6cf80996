"""The scenario as the core sees it: frozen dataclasses over numpy arrays.

``scenario`` is the only producer: it validates a YAML file with pydantic and
converts it once into a :class:`World`. Nothing in the core reads files or knows
pydantic; everything downstream (maps, MPC, planners, simulator) takes a World or
parts of it. Scalar parameters are declared with ``param`` (unit, default, bounds;
``paramspec``) and checked on construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hawheel_core.params import (
    MAX_POLYGON_SIDES,
    Behaviour,
    GlobalPlannerParams,
    LidarParams,
    MpcParams,
    SimParams,
    VehicleParams,
)
from hawheel_core.paramspec import ParamSet, param


@dataclass(frozen=True)
class FixedObstacle(ParamSet):
    """A fixed obstacle of limited size, modelled as a virtual box (thesis 3.3)."""

    position: np.ndarray
    """Centre (2,) [m]."""
    radius: float = param(unit="m", gt=0)
    """Circumradius of its polygon [m]."""
    n_sides: int = param(4, ge=3, le=MAX_POLYGON_SIDES)
    """Vertices of its polygon."""


@dataclass(frozen=True)
class CrowdCluster(ParamSet):
    """A crowd polygon with a uniform occupancy probability (thesis 3.4)."""

    polygon: np.ndarray
    """Vertices (n, 2) [m], counter-clockwise or clockwise."""
    probability: float = param(ge=0, le=1)
    """Occupancy probability in [0, 1] (from ``counts`` via ``crowd.py`` if given so)."""
    counts: tuple[int, ...] | None = None
    """People-count series n_k the probability came from, if any."""


@dataclass(frozen=True)
class ReplayTrack:
    """A recorded pedestrian track, already shifted into the scenario frame."""

    t: np.ndarray
    """Sample times (m,) [s], increasing, relative to the simulation start."""
    xy: np.ndarray
    """Positions (m, 2) [m]."""


@dataclass(frozen=True)
class PedestrianSpec(ParamSet):
    """A pedestrian of the scenario at t = 0."""

    id: str
    """Name, unique in the scenario."""
    position: np.ndarray
    """Start position (2,) [m]."""
    velocity: np.ndarray
    """Start velocity (2,) [m/s]."""
    behaviour: Behaviour = "constant"
    """``constant`` velocity, ``social_force``, ``orca`` or ``replay`` (``agents``)."""
    goal: np.ndarray | None = None
    """Goal (2,) [m] for ``social_force`` and ``orca``; None keeps walking along the start
    velocity."""
    sees_chair: bool = param(True)
    """A reactive (social-force, ORCA) person avoids the chair; False ignores it."""
    v_pref: float | None = param(None, unit="m/s", gt=0)
    """Desired walking speed [m/s] of a reactive person (None: the model's default)."""
    track: ReplayTrack | None = None
    """The recorded track for ``replay``."""


@dataclass(frozen=True)
class RobotSpec(ParamSet):
    """The wheelchair at t = 0."""

    pose: np.ndarray
    """(x, y, theta) of the odometric centre C [m, m, rad]."""
    speed: float = param(0.0, unit="m/s", ge=0)
    """Start speed [m/s]."""
    vehicle: VehicleParams = field(default_factory=VehicleParams)


@dataclass(frozen=True)
class MapSpec(ParamSet):
    """The floor plan: bounds, walls and fixed obstacles as polygons."""

    bounds: np.ndarray
    """[[xmin, ymin], [xmax, ymax]] (2, 2) [m]."""
    resolution: float = param(0.1, unit="m", gt=0)
    """Cell size of the layered map [m]."""
    walls: tuple[np.ndarray, ...] = ()
    """Wall polygons, each (n, 2) [m]."""
    obstacles: tuple[FixedObstacle, ...] = ()
    """Fixed obstacles of limited size (virtual boxes)."""
    ros_occupancy: np.ndarray | None = None
    """Binary layer imported from a ROS map (rows = y cells, cols = x cells), or None."""
    ros_origin: np.ndarray | None = None
    """World position (2,) [m] of cell (0, 0)'s corner of the imported layer."""
    ros_resolution: float | None = None
    """Cell size [m] of the imported layer."""
    traced_walls: int = 0
    """How many of ``walls`` (the last ones) were traced from ``ros_occupancy``
    (``wall_trace``): the layered map takes the layer itself for them."""


@dataclass(frozen=True)
class World:
    """A whole scenario, validated and converted once at the edge."""

    name: str
    seed: int
    map: MapSpec
    robot: RobotSpec
    crowds: tuple[CrowdCluster, ...] = ()
    pedestrians: tuple[PedestrianSpec, ...] = ()
    goals: tuple[np.ndarray, ...] = ()
    """MPC waypoints, each (2,) [m] or (3,) with a final heading [rad]."""
    mpc: MpcParams = field(default_factory=MpcParams)
    global_planner: GlobalPlannerParams | None = None
    sim: SimParams = field(default_factory=SimParams)
    lidar: LidarParams = field(default_factory=LidarParams)
