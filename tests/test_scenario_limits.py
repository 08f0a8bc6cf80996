"""Issue 21 findings 2, 3 and 5 (file side): sizes bounded at the scenario edge, with the field
and line named; validation that does not grow quadratically; exact integers only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core import geometry
from hawheel_core.scenario import (
    ScenarioError,
    parse_scenario,
    scenario_json_schema,
    validate_data,
)
from hawheel_core.scenario import models as m
from hawheel_core.scenario.models import _self_intersects
from hawheel_core.scenario.yamlio import MAX_FILE_NODES, MAX_INT_CHARS

BASE = """version: 1
map:
  bounds: [[-100, -100], [100, 100]]
robot: {pose: [50, 50, 0]}
"""


def _problem(text: str) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="s.yaml")
    return [str(p) for p in info.value.problems]


@pytest.mark.parametrize(("section", "key", "bad", "good"), [
    ("mpc", "horizon", m.MAX_HORIZON + 1, m.MAX_HORIZON),
    ("mpc", "speed_polygon_sides", m.MAX_POLYGON_SIDES + 1, m.MAX_POLYGON_SIDES),
    ("mpc", "ped_sides", m.MAX_POLYGON_SIDES + 1, m.MAX_POLYGON_SIDES),
    ("mpc", "tau", 1e-9, m.MIN_TAU),
    ("mpc", "max_iter", m.MAX_QP_ITERATIONS + 1, m.MAX_QP_ITERATIONS),
    ("sim", "substeps", m.MAX_SUBSTEPS + 1, m.MAX_SUBSTEPS),
    ("sim", "duration", 1e9, m.MAX_DURATION),
])
def test_section_limits_name_field_and_line(section: str, key: str, bad: float,
                                            good: float) -> None:
    text = BASE + f"{section}:\n  {key}: {bad!r}\n"
    probs = _problem(text)
    assert any(p.startswith(f"s.yaml:6: {section}.{key}: ") for p in probs), probs
    if not (section == "sim" and key == "duration"):  # 3600 s at tau 0.2 is 18,000 steps: ok
        parse_scenario(BASE + f"{section}:\n  {key}: {good!r}\n")


def test_planner_iterations_and_obstacle_sides_bounded() -> None:
    gp = ("global_planner:\n  goal_region: {center: [10, 10]}\n"
          f"  iterations: {m.MAX_ITERATIONS + 1}\n")
    assert any("s.yaml:7: global_planner.iterations:" in p for p in _problem(BASE + gp))
    ob = BASE.replace("robot:", "  obstacles:\n    - {position: [1, 1], radius: 1, "
                      "n_sides: 1000000000}\nrobot:")
    assert any(p.startswith("s.yaml:5: map.obstacles[0].n_sides:") for p in _problem(ob))


def test_steps_grid_and_beams_bounded() -> None:
    probs = _problem(BASE + "mpc: {tau: 0.01}\nsim: {duration: 3600}\n"
                     "lidar: {resolution: 1.0e-7}\n")
    text = "\n".join(probs)
    assert "sim.duration: 3.6e+05 controller steps" in text
    assert "lidar.resolution: 4.71e+07 beams per scan" in text
    grid = BASE.replace("  bounds:", "  resolution: 0.001\n  bounds:")
    assert any(p.startswith("s.yaml:3: map.resolution: the grid would have 4e+10 cells")
               for p in _problem(grid))
    parse_scenario(BASE.replace("  bounds:", "  resolution: 0.07\n  bounds:"))  # 8.2e6 cells


def test_counts_of_things_bounded() -> None:
    goals = "goals:\n" + "".join(f"  - [1, {i % 50}]\n" for i in range(m.MAX_GOALS + 1))
    assert any(p.startswith("s.yaml:5: goals: List should have at most 1000 items")
               for p in _problem(BASE + goals))
    peds = "pedestrians:\n" + "".join(
        f"  - {{id: p{i}, position: [{i % 90}, 1], velocity: [0, 0]}}\n"
        for i in range(m.MAX_PEDESTRIANS + 1))
    assert any(p.startswith(f"s.yaml:5: pedestrians: List should have at most {m.MAX_PEDESTRIANS}")
               for p in _problem(BASE + peds))


def _circle(n: int, r: float = 10.0, cx: float = 0.0) -> list[list[float]]:
    a = 2 * math.pi * np.arange(n) / n
    return [[cx + r * math.cos(t), r * math.sin(t)] for t in a]


def _walls_yaml(polys: list[list[list[float]]]) -> str:
    rows = "".join("    - [" + ", ".join(f"[{x:.6f}, {y:.6f}]" for x, y in p) + "]\n"
                   for p in polys)
    return BASE.replace("robot:", "  walls:\n" + rows + "robot:")


def test_vertices_per_polygon_and_in_total_bounded() -> None:
    data = parse_scenario(BASE).model_dump(exclude_defaults=True)
    data["version"] = 1
    data["map"]["walls"] = [_circle(m.MAX_POLYGON_VERTICES + 1)]
    with pytest.raises(ScenarioError) as info:
        validate_data(data)
    assert any(p.path == "map.walls[0]" and "at most 10000 items" in p.message
               for p in info.value.problems)
    data["map"]["walls"] = [_circle(1000, 1.0, cx) for cx in np.linspace(-90, 40, 21)]
    with pytest.raises(ScenarioError) as info:
        validate_data(data)
    assert [str(p) for p in info.value.problems] == [
        "<data>: map.walls: 21000 polygon vertices in walls and crowds; at most 20000"]
    data["map"]["walls"] = data["map"]["walls"][:20]
    validate_data(data)


def test_big_wall_is_checked_exactly() -> None:
    """5,000-vertex walls (the issue's 35 s / 3.3 GB case): a circle is simple; the same
    circle with two vertices swapped crosses itself, and so does a vertex on an edge."""
    ring = _circle(5000)
    parse_scenario(_walls_yaml([ring]))
    crossed = [*ring]
    crossed[10], crossed[11] = crossed[11], crossed[10]
    assert any("map.walls[0]: polygon is self-intersecting" in p
               for p in _problem(_walls_yaml([crossed])))
    touching = [*ring[:2500], [0.0, 0.0], [ring[0][0] - 1e-3, 0.0], [0.0, 0.0 + 1e-3],
                *ring[2500:]]
    assert _self_intersects(np.asarray(touching))


def test_self_intersection_equals_the_all_pairs_reference() -> None:
    rng = np.random.default_rng(7)
    agree = 0
    for n in (3, 4, 5, 6, 8, 12, 20):
        for _ in range(60):
            p = np.round(rng.uniform(-5, 5, (n, 2)), 1)  # grid points: touching happens
            assert _self_intersects(p) == geometry.polygon_self_intersects(p), p.tolist()
            agree += 1
    spikes = [[[0, 0], [2, 0], [1, 0], [1, 1]], [[0, 0], [1, 0], [1, 0], [1, 1], [0, 1]],
              [[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]]]
    for p in spikes:
        assert _self_intersects(np.asarray(p, float)) == geometry.polygon_self_intersects(p)
    assert agree == 420


def test_many_unknown_keys_each_get_their_line() -> None:
    text = BASE + "".join(f"k{i}: 1\n" for i in range(5000))
    probs = _problem(text)
    assert len(probs) == 1001  # MAX_PROBLEMS listed, then the count of the rest
    assert probs[0] == "s.yaml:5: k0: unknown key"
    assert probs[999] == "s.yaml:1004: k999: unknown key"
    assert probs[-1] == "s.yaml: ... and 4000 more problems"


def test_file_node_cap_names_the_field() -> None:
    n = MAX_FILE_NODES // 3 + 10
    text = BASE + "goals:\n" + "".join(f"  - [1, {i % 50}]\n" for i in range(n))
    probs = _problem(text)
    assert len(probs) == 1
    assert f"more than {MAX_FILE_NODES} values in the file" in probs[0]
    assert probs[0].startswith("s.yaml:") and ": goals: more than" in probs[0]


def test_version_true_and_huge_integers_refused() -> None:
    probs = _problem(BASE.replace("version: 1", "version: true"))
    assert probs == ["s.yaml:1: version: expected the number 1, got a boolean"]
    probs = _problem(BASE + "seed: " + "9" * 5000 + "\n")
    assert probs == [f"s.yaml:5: seed: integer of 5000 characters; at most {MAX_INT_CHARS}"]
    probs = _problem(BASE + "mpc:\n  horizon: 0x" + "f" * 200 + "\n")
    assert probs[0].startswith("s.yaml:6: mpc.horizon: integer of 202 characters")
    probs = _problem(BASE + f"seed: {2**64}\n")
    assert probs[0].startswith("s.yaml:5: seed: Input should be less than or equal to")


def test_schema_lists_the_limits() -> None:
    schema = scenario_json_schema()
    defs = schema["$defs"]
    mpc = defs["MpcModel"]["properties"]
    assert mpc["horizon"]["maximum"] == m.MAX_HORIZON
    assert mpc["speed_polygon_sides"]["maximum"] == m.MAX_POLYGON_SIDES
    assert mpc["tau"]["minimum"] == m.MIN_TAU
    assert defs["SimModel"]["properties"]["substeps"]["maximum"] == m.MAX_SUBSTEPS
    assert defs["SimModel"]["properties"]["duration"]["maximum"] == m.MAX_DURATION
    assert schema["properties"]["pedestrians"]["maxItems"] == m.MAX_PEDESTRIANS
    assert schema["properties"]["goals"]["maxItems"] == m.MAX_GOALS
    assert defs["MapModel"]["properties"]["obstacles"]["maxItems"] == m.MAX_OBSTACLES
    assert str(m.MAX_GRID_CELLS) in defs["MapModel"]["properties"]["resolution"]["description"]
    assert str(m.MAX_LIDAR_BEAMS) in defs["LidarModel"]["properties"]["resolution"][
        "description"]
    assert defs["GlobalPlannerModel"]["properties"]["iterations"]["maximum"] == \
        m.MAX_ITERATIONS
