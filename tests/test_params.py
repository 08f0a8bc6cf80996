"""Parameter sets: derived quantities against the thesis's numbers; each parameter declared
once (``paramspec.param``): the core refuses values out of bounds, the scenario file's
schema has the same bounds, ``api.with_params`` validates overrides."""

import dataclasses
import math
import typing

import numpy as np
import pytest
from pydantic import ValidationError

from hawheel_core import api
from hawheel_core.params import (
    GlobalPlannerParams,
    GoalRegion,
    LidarParams,
    MpcParams,
    SimParams,
    VehicleParams,
)
from hawheel_core.paramspec import SPEC, ParamSet, spec_of
from hawheel_core.scenario import ScenarioError, parse_scenario, scenario_json_schema, to_world
from hawheel_core.scenario.models import SECTIONS, field_docs
from hawheel_core.world import FixedObstacle, MapSpec, PedestrianSpec, RobotSpec


def test_terminal_weight_matches_thesis() -> None:
    # Thesis 6.1.1: q = r = 1, k = -1/(2 tau) -> s = 9.67.
    assert MpcParams().s == pytest.approx(9.6667, abs=1e-3)


def test_terminal_weight_solves_the_lyapunov_equation() -> None:
    # Scalar (A + B k)' s (A + B k) - s = -(q + k^2 r) for the double integrator.
    p = MpcParams(q=2.0, r=0.5, n_aux=3.0, tau=0.1)
    a_cl = 1.0 + p.tau * p.k_aux
    assert a_cl * p.s * a_cl - p.s == pytest.approx(-(p.q + p.k_aux**2 * p.r))


def test_virtual_box_radius_for_a_square_of_half_a_metre() -> None:
    assert MpcParams().ped_radius == pytest.approx(0.5 / math.sqrt(2.0))


def test_dv_max_and_footprint_circumradius() -> None:
    assert MpcParams().dv_max == pytest.approx(0.07)
    assert VehicleParams().circumradius == pytest.approx(math.hypot(0.525, 0.33))


# --- one declaration: bounds checked in the core, the same in the file's schema --------------

GOAL = GoalRegion(center=(1.0, 2.0))
#: One valid instance of every declared parameter set.
INSTANCES: tuple[ParamSet, ...] = (
    VehicleParams(), MpcParams(), GOAL, GlobalPlannerParams(goal_region=GOAL), SimParams(),
    LidarParams(), FixedObstacle(position=np.zeros(2), radius=0.3),
    MapSpec(bounds=np.array([[0.0, 0.0], [5.0, 5.0]])),
    RobotSpec(pose=np.zeros(3)),
    PedestrianSpec(id="a", position=np.zeros(2), velocity=np.zeros(2), v_pref=1.2),
)


def _outside(bound: str, b: float, is_int: bool) -> float:
    """The value just beyond bound ``bound`` (``ge``, ``gt``, ``le``, ``lt``) of ``b``."""
    if bound in ("gt", "lt"):
        return int(b) if is_int else b
    down = bound == "ge"
    if is_int:
        return int(b) - 1 if down else int(b) + 1
    return math.nextafter(b, -math.inf if down else math.inf)


def _bounded_cases():
    for obj in INSTANCES:
        hints = typing.get_type_hints(type(obj))
        for f in dataclasses.fields(obj):
            spec = spec_of(f)
            is_int = hints[f.name] is int
            pair = typing.get_origin(hints[f.name]) is tuple
            for bound, b in spec.bounds().items():
                yield pytest.param(obj, f.name, bound, b, is_int, pair,
                                   id=f"{type(obj).__name__}.{f.name}.{bound}")


BOUNDED = list(_bounded_cases())


def test_the_bounded_fields_are_many() -> None:
    # Guards the loops below against an empty metadata walk.
    assert len(BOUNDED) >= 80 and len(FILE_BOUNDED) >= 75


@pytest.mark.parametrize(("obj", "name", "bound", "b", "is_int", "pair"), BOUNDED)
def test_replace_out_of_bounds_raises_naming_field_and_bound(obj, name, bound, b, is_int,
                                                             pair) -> None:
    bad = _outside(bound, b, is_int)
    value = (bad, bad) if pair else bad
    op = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}[bound]
    with pytest.raises(ValueError, match=rf"{type(obj).__name__}\.{name} = .*must be "
                                         rf"{op} {b:g}".replace("+", r"\+")):
        dataclasses.replace(obj, **{name: value})
    if bound in ("ge", "le"):  # the bound itself is inside
        ok = int(b) if is_int else float(b)
        dataclasses.replace(obj, **{name: (ok, ok) if pair else ok})


def test_nan_and_wrong_choices_raise() -> None:
    with pytest.raises(ValueError, match=r"MpcParams\.v_max = nan: must be > 0"):
        dataclasses.replace(MpcParams(), v_max=float("nan"))
    with pytest.raises(ValueError, match=r"MpcParams\.speed_mode = 'fast': must be one of "
                                         r"'polygon', 'thesis'"):
        dataclasses.replace(MpcParams(), speed_mode="fast")
    with pytest.raises(ValueError, match=r"MpcParams\.eps = 0: must not be 0"):
        MpcParams(eps=0)
    with pytest.raises(ValueError, match=r"GlobalPlannerParams\.database = '': must have"):
        GlobalPlannerParams(goal_region=GOAL, database="")
    with pytest.raises(ValueError, match=r"SimParams\.chair = 'robot'"):
        SimParams(chair="robot")
    # inf is a value (reverse_speed: no bound, the thesis); None where the type allows it.
    assert dataclasses.replace(MpcParams(), reverse_speed=math.inf).reverse_speed == math.inf
    assert GlobalPlannerParams(goal_region=GOAL, gamma=None).gamma is None


_SCHEMA_KEYS = {"ge": "minimum", "gt": "exclusiveMinimum", "le": "maximum",
                "lt": "exclusiveMaximum"}


def _numeric(prop: dict) -> dict:
    """The bounds of a schema property (of its number branch for ``X | None``)."""
    for branch in prop.get("anyOf", [prop]):
        found = {k: v for k, v in branch.items() if k in _SCHEMA_KEYS.values()}
        if found:
            return found
    return {}


@pytest.mark.parametrize(("model", "cls"), SECTIONS, ids=[c.__name__ for _, c in SECTIONS])
def test_schema_bounds_and_defaults_are_the_declared_ones(model, cls) -> None:
    props = scenario_json_schema()["$defs"][model.__name__]["properties"]
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        if typing.get_origin(hints[f.name]) is tuple:  # pairs: checked per element
            continue
        want = {_SCHEMA_KEYS[k]: v for k, v in spec.bounds().items()}
        assert _numeric(props[f.name]) == want, f.name
        if spec.min_length is not None:
            assert props[f.name]["minLength"] == spec.min_length
        if f.default is not dataclasses.MISSING:
            assert props[f.name]["default"] == f.default, f.name
        if spec.unit:
            assert f"[{spec.unit}]" in props[f.name]["description"], f.name


def _file_models() -> dict[type, type]:
    from hawheel_core.scenario.models import GoalRegionModel

    return {cls: model for model, cls in SECTIONS} | {GoalRegion: GoalRegionModel}


FILE_BOUNDED = [c for c in BOUNDED if type(c.values[0]) in _file_models()]


@pytest.mark.parametrize(("obj", "name", "bound", "b", "is_int", "pair"), FILE_BOUNDED)
def test_the_file_refuses_what_the_core_refuses(obj, name, bound, b, is_int, pair) -> None:
    model = _file_models()[type(obj)]
    bad = _outside(bound, b, is_int)
    probe = model.model_construct()
    with pytest.raises(ValidationError, match="should be|must be"):
        model.__pydantic_validator__.validate_assignment(probe, name, [bad, bad] if pair else bad)
    if bound in ("ge", "le"):
        ok = int(b) if is_int else float(b)
        model.__pydantic_validator__.validate_assignment(probe, name, [ok, ok] if pair else ok)


def test_every_parameter_has_a_docstring() -> None:
    for obj in INSTANCES:
        docs = field_docs(type(obj))
        missing = [f.name for f in dataclasses.fields(obj)
                   if f.name not in docs and (SPEC in f.metadata or type(obj) in _file_models())]
        assert not missing, f"{type(obj).__name__}: {missing}"


def test_every_number_and_text_parameter_is_declared_with_param() -> None:
    # A bare ``x: float = 1.0`` would reach the file without bounds or unit: use ``param``.
    for _, cls in SECTIONS:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            inner = [a for a in typing.get_args(tp) if a is not type(None)] or [tp]
            if inner[0] in (int, float, str) or typing.get_origin(inner[0]) is tuple:
                assert SPEC in f.metadata, f"{cls.__name__}.{f.name}: declare it with param()"


# --- api.with_params ---------------------------------------------------------------------

BASE = """\
version: 1
map: {bounds: [[0, 0], [10, 10]]}
robot: {pose: [1, 1, 0]}
goals: [[8, 8]]
global_planner: {goal_region: {center: [8, 8]}}
"""


def test_with_params_equals_the_file_with_those_keys() -> None:
    w = to_world(parse_scenario(BASE))
    w2 = api.with_params(w, mpc={"v_max": 0.5, "horizon": 12}, sim={"duration": 30},
                         vehicle={"width": 0.7},
                         global_planner={"iterations": 99, "goal_region": {"size": [2, 3]}})
    text = (BASE.replace("goal_region: {center: [8, 8]}",
                         "iterations: 99, goal_region: {center: [8, 8], size: [2, 3]}")
            .replace("robot: {pose: [1, 1, 0]}",
                     "robot: {pose: [1, 1, 0], vehicle: {width: 0.7}}")
            + "mpc: {v_max: 0.5, horizon: 12}\nsim: {duration: 30}\n")
    f = to_world(parse_scenario(text))
    assert w2.mpc == f.mpc and w2.mpc.v_max == 0.5 and w2.mpc.horizon == 12
    assert w2.sim == f.sim and isinstance(w2.sim.duration, float)
    assert w2.global_planner == f.global_planner and w2.global_planner.iterations == 99
    assert np.array_equal(w2.robot.pose, f.robot.pose) and w2.robot.vehicle == f.robot.vehicle
    assert w2.robot.vehicle == VehicleParams(width=0.7)
    assert w.mpc == MpcParams() and w.robot.vehicle == VehicleParams()  # left as it was
    assert w2.map is w.map and w2.pedestrians is w.pedestrians


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"mpc": {"v_mx": 0.5}}, "mpc.v_mx: unknown key (did you mean 'v_max'?)"),
    ({"mcp": {"v_max": 0.5}}, "mcp: unknown parameter section (did you mean 'mpc'?)"),
    ({"mpc": {"v_max": 5.0}}, "mpc.v_max: Input should be less than or equal to 3"),
    ({"mpc": {"v_max": "fast"}}, "mpc.v_max: Input should be a valid number"),
    ({"mpc": {"horizon": 2.5}}, "mpc.horizon: Input should be a valid integer"),
    ({"sim": {"lidar": 1}}, "sim.lidar: Input should be a valid boolean"),
    ({"mpc": {"tau": math.inf}}, "mpc.tau: Input should be a finite number"),
    ({"mpc": {"speed_mode": "fast"}}, "mpc.speed_mode: Input should be 'polygon' or 'thesis'"),
    ({"mpc": {"eps": 0.0}}, "mpc.eps: eps must not be 0"),
    ({"global_planner": {"goal_region": {"size": [0, 1]}}},
     "global_planner.goal_region.size: size must be positive"),
    ({"sim": {"duration": 3000.0}, "mpc": {"tau": 0.1}},
     "sim.duration: 3e+04 controller steps (duration / mpc.tau); at most 20000"),
    ({"lidar": [1]}, "lidar: expected a mapping (key: value), got list"),
])
def test_with_params_refuses_bad_input(kwargs, message) -> None:
    w = to_world(parse_scenario(BASE))
    with pytest.raises(ScenarioError) as info:
        api.with_params(w, **kwargs)
    assert message in str(info.value)
    assert len(info.value.problems) == 1


def test_with_params_reports_every_problem_and_needs_the_section() -> None:
    w = to_world(parse_scenario(BASE.replace(
        "global_planner: {goal_region: {center: [8, 8]}}\n", "")))
    with pytest.raises(ScenarioError) as info:
        api.with_params(w, mpc={"v_max": -1, "q": -1}, global_planner={"iterations": 5})
    text = str(info.value)
    assert "mpc.v_max: Input should be greater than 0" in text
    assert "mpc.q: Input should be greater than or equal to 0" in text
    assert "global_planner: the world has no global_planner section" in text


def test_a_bound_the_file_model_missed_is_a_finding_not_a_traceback() -> None:
    s = parse_scenario(BASE)
    s.mpc.__dict__["tau"] = -1.0  # past pydantic, as a model without the bound would let it
    with pytest.raises(ScenarioError) as info:
        to_world(s)
    assert [(p.path, p.message) for p in info.value.problems] == [
        ("mpc", "MpcParams.tau = -1.0: must be >= 0.01 [s]")]
