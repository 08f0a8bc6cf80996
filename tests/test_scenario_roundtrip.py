"""Saving over a hand-written scenario keeps its comments and layout (scenario/roundtrip.py)."""

from __future__ import annotations

import difflib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hawheel_core.scenario import (
    dump_scenario,
    load_scenario,
    parse_scenario,
    save_scenario,
    scenario_to_data,
    validate_data,
)
from hawheel_core.scenario.roundtrip import dump_over

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
FILES = sorted(SCENARIOS.rglob("*.yaml"))

TEXT = """\
# A corridor with one walker (the header comment).
version: 1
name: "corridor"   # quoted on purpose
map:
  bounds: [[0, 0], [10, 4]]
  walls:
    # the north wall
    - [[0, 3.8], [10, 3.8], [10, 4], [0, 4]]
    # the south wall
    - [[0, 0], [10, 0], [10, 0.2], [0, 0.2]]
robot:
  pose: [1, 2, 0]     # start facing east
goals:
  - [9, 2]
pedestrians:
  - {id: a, position: [8, 2], velocity: [-0.5, 0]}   # head-on
  - {id: b, position: [5, 3], velocity: [0, 0]}      # standing
sim: {duration: 30}
"""


def _diff(a: str, b: str) -> list[str]:
    return [ln for ln in difflib.unified_diff(a.splitlines(), b.splitlines(), lineterm="", n=0)
            if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_unchanged_shipped_scenarios_come_out_byte_identical(path: Path) -> None:
    text = path.read_text()
    assert dump_scenario(load_scenario(path), text) == text


def test_an_edit_changes_only_its_lines_and_keeps_every_comment() -> None:
    sc = parse_scenario(TEXT)
    data = scenario_to_data(sc)
    data["robot"]["pose"] = [1.5, 2, 0]
    data["pedestrians"][0]["velocity"] = [-0.7, 0]
    out = dump_scenario(validate_data(data), TEXT)
    changed = _diff(TEXT, out)
    assert sorted(ln for ln in changed if ln[0] == "-") == [
        "-  - {id: a, position: [8, 2], velocity: [-0.5, 0]}   # head-on",
        "-  pose: [1, 2, 0]     # start facing east"]
    added = sorted(ln.split("#")[0].rstrip() + " #" + ln.split("#")[1]
                   for ln in changed if ln[0] == "+")
    assert added == ["+  - {id: a, position: [8, 2], velocity: [-0.7, 0]} # head-on",
                     "+  pose: [1.5, 2, 0] # start facing east"]
    assert parse_scenario(out) == validate_data(data)


def test_deleting_an_item_keeps_the_others_and_their_comments() -> None:
    data = scenario_to_data(parse_scenario(TEXT))
    del data["pedestrians"][0]
    out = dump_scenario(validate_data(data), TEXT)
    assert _diff(TEXT, out) == [
        "-  - {id: a, position: [8, 2], velocity: [-0.5, 0]}   # head-on"]


def test_new_items_and_sections_use_the_fresh_dump_style_in_model_order() -> None:
    data = scenario_to_data(parse_scenario(TEXT))
    data["pedestrians"].append({"id": "c", "position": [3, 1], "velocity": [0.2, 0]})
    data["mpc"] = {"v_max": 0.5}
    out = dump_scenario(validate_data(data), TEXT)
    lines = out.splitlines()
    assert "  - {id: c, position: [3, 1], velocity: [0.2, 0]}" in lines
    # a new section goes right after the section that precedes it in model order
    keys = list(scenario_to_data(validate_data(data)))
    prev = keys[keys.index("mpc") - 1]
    top = [ln.split(":")[0] for ln in lines if ln[:1].isalpha()]
    assert top[top.index("mpc") - 1] == prev
    assert "# the south wall" in out and "# head-on" in out
    assert parse_scenario(out) == validate_data(data)


def test_a_removed_field_is_removed() -> None:
    data = scenario_to_data(parse_scenario(TEXT))
    del data["sim"]
    out = dump_scenario(validate_data(data), TEXT)
    assert "sim:" not in out and parse_scenario(out) == validate_data(data)


def test_a_template_that_is_not_a_mapping_falls_back_to_a_fresh_dump() -> None:
    sc = parse_scenario(TEXT)
    assert dump_over(scenario_to_data(sc), "- just a list\n") is None
    assert dump_over(scenario_to_data(sc), "key: [unclosed\n") is None
    assert dump_scenario(sc, "- just a list\n") == dump_scenario(sc)


def test_save_with_template_writes_the_comment_keeping_text(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(TEXT)
    data = scenario_to_data(load_scenario(path))
    data["goals"] = [[9, 1.5]]
    sc = validate_data(data)
    written = save_scenario(sc, path, template=path.read_text())
    assert path.read_text() == written
    assert "# the north wall" in written and "# quoted on purpose" in written
    assert load_scenario(path) == sc


coords = st.floats(min_value=0.5, max_value=9.5, allow_nan=False).map(lambda v: round(v, 2))


@settings(max_examples=40, deadline=None)
@given(keep=st.lists(st.booleans(), min_size=2, max_size=2),
       extra=st.lists(st.tuples(coords, st.floats(min_value=0.5, max_value=3.5).map(
           lambda v: round(v, 2))), max_size=3),
       pose=st.tuples(coords, st.floats(min_value=0.5, max_value=3.5).map(lambda v: round(v, 2))))
def test_any_edit_reads_back_as_the_edited_scenario(keep, extra, pose) -> None:
    data = scenario_to_data(parse_scenario(TEXT))
    data["pedestrians"] = [p for p, k in zip(data["pedestrians"], keep, strict=True) if k] + [
        {"id": f"n{i}", "position": list(xy), "velocity": [0.1, 0]}
        for i, xy in enumerate(extra)]
    data["robot"]["pose"] = [pose[0], pose[1], 0]
    sc = validate_data(data)
    out = dump_scenario(sc, TEXT)
    assert parse_scenario(out) == sc
    assert "(the header comment)" in out and "# head-on" in out or not keep[0]
