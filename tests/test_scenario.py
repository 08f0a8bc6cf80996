"""The scenario edge: every shipped file loads, converts and round-trips; conversion values."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hawheel_core import api, crowd
from hawheel_core.params import GlobalPlannerParams, LidarParams, MpcParams, SimParams
from hawheel_core.scenario import (
    Scenario,
    ScenarioError,
    dump_scenario,
    load_scenario,
    load_world,
    parse_scenario,
    save_scenario,
    scenario_json_schema,
    scenario_to_data,
    to_world,
    validate_data,
)
from hawheel_core.scenario.models import SECTIONS
from hawheel_core.scenario.yamlio import parse_yaml
from hawheel_core.world import World


def _load(text: str) -> object:
    return parse_yaml(text).data


REPO = Path(__file__).resolve().parents[1]
FILES = sorted((REPO / "scenarios").rglob("*.yaml"))
IDS = [str(p.relative_to(REPO / "scenarios")) for p in FILES]

MINIMAL = """\
version: 1
map:
  bounds: [[0, 0], [10, 10]]
robot:
  pose: [1, 1, 0]
"""


def test_every_thesis_experiment_and_the_default_exist() -> None:
    names = {p.stem for p in (REPO / "scenarios" / "thesis").glob("*.yaml")}
    want = {"6_1_1", "6_1_2", "6_1_3", "6_1_4_slack", "6_1_4_noslack", "6_1_5a", "6_1_5b",
            "6_1_5c", "6_2a", "6_2b", "6_2c", "6_2d"}
    assert want <= names
    assert (REPO / "scenarios" / "default.yaml").is_file()


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_file_loads_converts_and_round_trips(path: Path, tmp_path: Path) -> None:
    s = load_scenario(path)
    assert s.description.strip(), "every shipped scenario says what it must show"
    world = load_world(path)
    assert isinstance(world, World)
    assert world.name == s.name
    assert len(world.pedestrians) == len(s.pedestrians)
    assert len(world.map.walls) - world.map.traced_walls == len(s.map.walls)
    # dump -> parse gives an equal model, and dumping again gives the same text
    text = dump_scenario(s)
    again = parse_scenario(text)
    assert again == s
    assert dump_scenario(again) == text
    # save -> load gives an equal model
    out = tmp_path / path.name
    save_scenario(s, out)
    assert load_scenario(out) == s
    assert to_world(load_scenario(out), base_dir=path.parent).map.resolution == s.map.resolution


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_file_data_matches_the_json_schema(path: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    data = _load(path.read_text())
    jsonschema.validate(data, scenario_json_schema())


def test_schema_is_json_with_the_spec_keys() -> None:
    schema = json.loads(json.dumps(scenario_json_schema()))
    props = set(schema["properties"])
    assert {"version", "name", "seed", "map", "crowds", "pedestrians", "robot", "goals",
            "global_planner", "mpc", "sim"} <= props
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) == {"version", "map", "robot"}
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.Draft202012Validator.check_schema(schema)
    bad = _load(MINIMAL) | {"colour": "red"}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)


@pytest.mark.parametrize(("model", "cls"), SECTIONS, ids=[c.__name__ for _, c in SECTIONS])
def test_section_fields_and_defaults_are_the_dataclass_ones(model, cls) -> None:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    assert set(model.model_fields) == set(fields)
    for name, f in fields.items():
        if f.default is not dataclasses.MISSING:
            assert model.model_fields[name].default == f.default, name


def test_minimal_file_converts_to_the_core_defaults() -> None:
    w = to_world(parse_scenario(MINIMAL))
    assert w.mpc == MpcParams()
    assert w.sim == SimParams()
    assert w.lidar == LidarParams()
    assert w.global_planner is None
    assert w.seed == 0
    np.testing.assert_array_equal(w.map.bounds, [[0, 0], [10, 10]])
    np.testing.assert_array_equal(w.robot.pose, [1, 1, 0])
    assert math.isclose(w.mpc.s, 9.67, abs_tol=5e-3)


def test_every_section_maps_one_to_one() -> None:
    text = MINIMAL + """\
goals: [[2, 2], [3, 3, 1.5]]
global_planner:
  planner: lattice
  database: thesis
  iterations: 123
  w_p: 2.5
  crowd_cost: thesis
  n_sigma: 7
  goal_bias: 0.05
  gamma: 3.0
  start_speed: 0.35
  time_limit: 9.0
  segment_spacing: 0.5
  goal_region: {center: [8, 8], size: [1, 2], heading: 1.0, heading_tolerance: 0.2, speed: 0.0}
mpc: {horizon: 15, v_max: 0.5, soft_position: false, speed_mode: thesis, eps: -0.1}
sim: {duration: 12.5, substeps: 2, perception: true, detector_noise: 0.05}
lidar: {range_max: 8}
"""
    w = to_world(parse_scenario(text))
    assert w.global_planner == GlobalPlannerParams(
        goal_region=w.global_planner.goal_region, planner="lattice", database="thesis",
        iterations=123, w_p=2.5, crowd_cost="thesis", n_sigma=7, goal_bias=0.05, gamma=3.0,
        start_speed=0.35, time_limit=9.0, segment_spacing=0.5)
    gr = w.global_planner.goal_region
    assert (gr.center, gr.size, gr.heading, gr.heading_tolerance) == ((8, 8), (1, 2), 1.0, 0.2)
    assert w.mpc == MpcParams(horizon=15, v_max=0.5, soft_position=False, speed_mode="thesis",
                              eps=-0.1)
    assert w.sim == SimParams(duration=12.5, substeps=2, perception=True, detector_noise=0.05)
    assert w.lidar.range_max == 8.0
    assert [g.tolist() for g in w.goals] == [[2, 2], [3, 3, 1.5]]


def test_crowd_counts_become_the_spec_probability() -> None:
    text = MINIMAL + ("crowds:\n"
                      "  - {polygon: [[2, 2], [6, 2], [6, 5], [2, 5]], counts: [6, 80, 0]}\n")
    w = to_world(parse_scenario(text))
    area, a_h = 12.0, math.pi * 0.225**2
    want = np.mean([min(6 * a_h, area), min(80 * a_h, area), 0.0]) / area  # SPEC 1
    assert math.isclose(w.crowds[0].probability, want, rel_tol=1e-12)
    assert w.crowds[0].counts == (6, 80, 0)
    assert math.isclose(w.crowds[0].probability,
                        crowd.cluster_probability([6, 80, 0], area), rel_tol=1e-12)


def _write_tracks(path: Path) -> None:
    path.write_text("t,ped_id,x,y\n"
                    "0.0,7,1.0,0.0\n0.4,7,1.2,0.0\n0.8,7,1.4,0.0\n"
                    "0.4,8,5.0,5.0\n")


def test_replay_track_is_cut_rotated_and_shifted(tmp_path: Path) -> None:
    _write_tracks(tmp_path / "tracks.csv")
    text = MINIMAL + """\
pedestrians:
  - id: r1
    behaviour: replay
    replay: {file: tracks.csv, ped_id: 7, t_start: 0.4, offset: [2, 3],
             rotation: 1.5707963267948966}
"""
    (tmp_path / "s.yaml").write_text(text)
    w = load_world(tmp_path / "s.yaml")
    ped = w.pedestrians[0]
    np.testing.assert_allclose(ped.track.t, [0.0, 0.4])
    # rotate (1.2, 0) and (1.4, 0) by +90 degrees, then add (2, 3)
    np.testing.assert_allclose(ped.track.xy, [[2.0, 4.2], [2.0, 4.4]], atol=1e-12)
    np.testing.assert_allclose(ped.position, [2.0, 4.2], atol=1e-12)
    np.testing.assert_allclose(ped.velocity, [0.0, 0.5], atol=1e-12)
    assert ped.behaviour == "replay"


def test_replay_names_a_dataset_in_the_data_directory(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    data = tmp_path / "data"
    data.mkdir()
    _write_tracks(data / "mini.csv")
    monkeypatch.setenv("HAWHEEL_PEDESTRIAN_DATA", str(data))
    text = MINIMAL + ("pedestrians:\n  - {id: a, position: [2, 2], velocity: [0, 0], "
                      "behaviour: replay, replay: {file: mini, ped_id: 8}}\n")
    w = to_world(parse_scenario(text), base_dir=tmp_path / "elsewhere")
    np.testing.assert_allclose(w.pedestrians[0].track.xy, [[5.0, 5.0]])
    np.testing.assert_allclose(w.pedestrians[0].track.t, [0.4])
    np.testing.assert_allclose(w.pedestrians[0].position, [2, 2])  # given, kept


def test_replay_of_the_bundled_zara1() -> None:
    from hawheel_core.scenario import pedestrian_data_dir

    csv = pedestrian_data_dir() / "zara1.csv"
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    pid = int(rows[0, 1])
    mine = rows[rows[:, 1] == pid]
    text = MINIMAL + ("pedestrians:\n  - {id: z, behaviour: replay, "
                      f"replay: {{file: zara1, ped_id: {pid}, t_start: {mine[0, 0]}}}}}\n")
    track = to_world(parse_scenario(text)).pedestrians[0].track
    np.testing.assert_allclose(track.xy, mine[:, 2:4])
    np.testing.assert_allclose(track.t, mine[:, 0] - mine[0, 0])


def test_replay_problems_are_named(tmp_path: Path) -> None:
    _write_tracks(tmp_path / "tracks.csv")
    text = MINIMAL + """\
pedestrians:
  - {id: a, behaviour: replay, replay: {file: tracks.csv, ped_id: 99}}
  - {id: b, behaviour: replay, replay: {file: nothere.csv, ped_id: 7}}
  - {id: c, behaviour: replay, replay: {file: tracks.csv, ped_id: 7, t_start: 5}}
"""
    (tmp_path / "s.yaml").write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_world(tmp_path / "s.yaml")
    probs = info.value.problems
    assert [(p.path, p.line) for p in probs] == [
        ("pedestrians[0].replay.file", 7), ("pedestrians[1].replay.file", 8),
        ("pedestrians[2].replay.file", 9)]
    assert "ped_id 99" in probs[0].message
    assert "nothere.csv" in probs[1].message
    assert "t_start" in probs[2].message


def test_ros_map_is_imported_relative_to_the_file(tmp_path: Path) -> None:
    # 3 x 2 image, top row first: one black (occupied) pixel at the top-left
    (tmp_path / "m.pgm").write_bytes(b"P5\n3 2\n255\n" + bytes([0, 254, 254, 254, 254, 254]))
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    (tmp_path / "sub").mkdir()
    text = MINIMAL.replace("  bounds: [[0, 0], [10, 10]]\n",
                           "  bounds: [[0, 0], [10, 10]]\n  ros_map: {yaml: ../m.yaml}\n")
    (tmp_path / "sub" / "s.yaml").write_text(text)
    w = load_world(tmp_path / "sub" / "s.yaml")
    np.testing.assert_array_equal(w.map.ros_occupancy, [[False, False, False],
                                                        [True, False, False]])
    np.testing.assert_array_equal(w.map.ros_origin, [1.0, 2.0])
    assert w.map.ros_resolution == 0.5
    (tmp_path / "m.pgm").unlink()
    with pytest.raises(ScenarioError) as info:
        load_world(tmp_path / "sub" / "s.yaml")
    assert info.value.problems[0].path == "map.ros_map.yaml"
    assert info.value.problems[0].line == 4


def test_dump_is_readable_and_only_writes_what_is_set() -> None:
    s = parse_scenario(MINIMAL + "crowds:\n  - {polygon: [[2, 2], [3, 2], [3, 3]], "
                                 "probability: 0.5}\nmpc: {v_max: 0.5}\n")
    text = dump_scenario(s)
    assert text.splitlines()[0] == "version: 1"
    assert "  bounds: [[0, 0], [10, 10]]" in text
    assert "  - {polygon: [[2, 2], [3, 2], [3, 3]], probability: 0.5}" in text
    assert "mpc:\n  v_max: 0.5\n" in text
    assert "horizon" not in text and "lidar" not in text


def test_edits_by_model_copy_are_dumped() -> None:
    s = parse_scenario(MINIMAL)
    edited = s.model_copy(update={"goals": [(4.0, 5.0)], "seed": 3})
    again = parse_scenario(dump_scenario(edited))
    assert again.goals == [(4.0, 5.0)] and again.seed == 3


def test_edits_inside_an_absent_section_are_dumped() -> None:
    s = parse_scenario(MINIMAL)
    s.mpc.v_max = 0.5
    s.robot.vehicle.w_max = 0.8
    again = parse_scenario(dump_scenario(s))
    assert again.mpc.v_max == 0.5 and again.robot.vehicle.w_max == 0.8
    assert again == s
    data = scenario_to_data(s)
    assert data["mpc"] == {"v_max": 0.5}
    assert json.loads(json.dumps(data)) == data
    assert validate_data(data) == s


def test_validate_data_accepts_a_dict_and_names_fields_without_lines() -> None:
    data = _load(MINIMAL)
    assert isinstance(validate_data(data), Scenario)
    data["robot"]["pose"] = [1, 2]
    with pytest.raises(ScenarioError) as info:
        validate_data(data, source="<json>")
    (p,) = info.value.problems
    assert (p.path, p.line, p.source) == ("robot.pose", None, "<json>")
    assert str(p) == "<json>: robot.pose: expected 3 numbers, got 2"


def test_parse_accepts_bytes_with_a_bom() -> None:
    assert parse_scenario(b"\xef\xbb\xbf" + MINIMAL.encode()) == parse_scenario(MINIMAL)


def test_save_replaces_atomically_and_keeps_the_mode(tmp_path: Path) -> None:
    target = tmp_path / "s.yaml"
    target.write_text("old")
    os.chmod(target, 0o640)
    s = parse_scenario(MINIMAL)
    save_scenario(s, target)
    assert load_scenario(target) == s
    assert target.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_api_reexports_the_scenario_functions() -> None:
    for name in ("load_scenario", "save_scenario", "parse_scenario", "dump_scenario",
                 "validate_data", "to_world", "load_world", "ScenarioError"):
        assert getattr(api, name) is not None
    assert issubclass(api.ScenarioError, ValueError)


# --- property: any valid scenario survives dump -> parse ----------------------------------

_coord = st.floats(min_value=-50, max_value=50, allow_nan=False, allow_infinity=False)
_any_float = st.floats(allow_nan=False, allow_infinity=False, width=64)
_text = st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=30)
_point = st.tuples(_coord, _coord)


@st.composite
def _scenarios(draw: st.DrawFn) -> dict:
    ids = draw(st.lists(_text.filter(bool), unique=True, max_size=4))
    peds = [{"id": i, "position": list(draw(_point)), "velocity": list(draw(_point)),
             "behaviour": draw(st.sampled_from(["constant", "social_force"]))} for i in ids]
    x0, y0 = draw(_coord), draw(_coord)
    w, h = draw(st.floats(0.5, 20)), draw(st.floats(0.5, 20))
    crowds = [{"polygon": [[x0, y0], [x0 + w, y0], [x0 + w, y0 + h]],
               **draw(st.one_of(
                   st.builds(lambda p: {"probability": p}, st.floats(0, 1)),
                   st.builds(lambda c: {"counts": c},
                             st.lists(st.integers(0, 10**6), min_size=1, max_size=5))))}]
    data = {
        "version": 1, "name": draw(_text), "description": draw(_text),
        "seed": draw(st.integers(0, 2**63)),
        "map": {"bounds": [[-100, -100], [100, 100]], "resolution": draw(st.floats(0.1, 1))},
        "crowds": crowds, "pedestrians": peds,
        "robot": {"pose": [*draw(_point), draw(_any_float)]},
        "goals": draw(st.lists(st.one_of(st.tuples(_coord, _coord),
                                         st.tuples(_coord, _coord, _any_float)).map(list),
                               max_size=3)),
        "mpc": {"q": draw(st.floats(0, 1e9)), "backend": draw(_text.filter(bool))},
    }
    return data


@settings(max_examples=30, deadline=None)
@given(_scenarios())
def test_any_valid_scenario_round_trips(data: dict) -> None:
    s = validate_data(data)
    text = dump_scenario(s)
    assert parse_scenario(text) == s
    assert dump_scenario(parse_scenario(text)) == text


@pytest.mark.parametrize("tricky", ["yes", "null", "~", "0x10", "1e3", "007", "- a", "a: b",
                                    "#c", " lead", "trail ", "multi\nline\n", "'q'", '"d"',
                                    "{x: 1}", "[1]", "é ü 中", "", "true", ".nan", "0?", "a:#",
                                    "x?y", "\t?\n.a", "off", "0o17"])
def test_tricky_strings_round_trip(tricky: str) -> None:
    data = _load(MINIMAL)
    data["name"] = data["description"] = tricky
    data["pedestrians"] = [{"id": tricky or "x", "position": [2, 2], "velocity": [0, 0]}]
    s = validate_data(data)
    again = parse_scenario(dump_scenario(s))
    assert again == s and again.name == tricky and again.pedestrians[0].id == (tricky or "x")


def test_yaml_1_2_words_are_strings_and_octal_needs_0o() -> None:
    """YAML 1.2 (ruamel.yaml): ``off`` is the evade mode's name, not false; ``017`` is 17."""
    text = MINIMAL + "mpc: {evade: off}\nseed: 017\n"
    s = parse_scenario(text)
    assert s.mpc.evade == "off" and s.seed == 17
    assert _load("a: [yes, no, on, true, 0o17, 0x1f, 1e3, .inf]\n")["a"] == [
        "yes", "no", "on", True, 15, 31, 1000.0, math.inf]


def test_the_format_example_in_scenarios_readme_is_valid(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = (REPO / "scenarios" / "README.md").read_text()
    block = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    s = parse_scenario(block)
    assert s.map.ros_map is not None and s.pedestrians[2].replay is not None
    # without the files it refers to, the conversion names both
    empty = tmp_path / "no_data"
    empty.mkdir()
    monkeypatch.setenv("HAWHEEL_PEDESTRIAN_DATA", str(empty))
    with pytest.raises(ScenarioError) as info:
        to_world(s, base_dir=tmp_path)
    assert {p.path for p in info.value.problems} == {"map.ros_map.yaml",
                                                      "pedestrians[2].replay.file"}
