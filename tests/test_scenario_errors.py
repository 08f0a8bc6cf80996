"""Bad scenario files: each gives ScenarioError naming the field path and line, exit 1 from
``hawheel validate`` without a traceback, and leaves every file untouched (saving too)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hawheel_core import fileio
from hawheel_core import scenario as sc
from hawheel_core.cli import main as cli_main
from hawheel_core.scenario import ScenarioError, load_scenario, parse_scenario, save_scenario

GOOD = """\
version: 1
map:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.1
  walls:
    - [[4, 4], [6, 4], [6, 6], [4, 6]]
  obstacles:
    - {position: [8, 2], radius: 0.5}
crowds:
  - {polygon: [[1, 6], [3, 6], [3, 8]], probability: 0.5}
pedestrians:
  - {id: p1, position: [2, 2], velocity: [0.5, 0], behaviour: constant}
  - {id: p2, position: [8, 8], velocity: [0, -0.5]}
robot:
  pose: [1, 1, 0]
goals:
  - [9, 9]
global_planner:
  goal_region: {center: [9, 5], size: [1, 1]}
mpc: {v_max: 0.7}
"""


def _sub(old: str, new: str) -> str:
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


#: name -> (file text, expected field path, expected 1-based line, word in the message)
BAD: dict[str, tuple[str | bytes, str, int | None, str]] = {
    "unknown_key": (_sub("mpc: {", "colour: red\nmpc: {"), "colour", 20, "unknown key"),
    "unknown_nested_key": (_sub("  resolution: 0.1\n", "  resolution: 0.1\n  scale: 2\n"),
                           "map.scale", 5, "unknown key"),
    "misspelt_key": (_sub("mpc: {v_max: 0.7}", "mpc: {v_mx: 0.7}"), "mpc.v_mx", 20,
                     "did you mean 'v_max'?"),
    "section_not_a_mapping": (_sub("mpc: {v_max: 0.7}", "mpc: 0.7"), "mpc", 20,
                              "expected a mapping"),
    "walls_not_a_list": (_sub("  walls:\n    - [[4, 4], [6, 4], [6, 6], [4, 6]]\n",
                              "  walls: 3\n"), "map.walls", 5, "expected a list"),
    "wrong_type": (_sub("version: 1\n", "version: 1\nseed: zero\n"), "seed", 2, "integer"),
    "missing_field": (_sub("robot:\n  pose: [1, 1, 0]\n", ""), "robot", 1, "required"),
    "missing_nested": (_sub("{position: [8, 2], radius: 0.5}", "{position: [8, 2]}"),
                       "map.obstacles[0].radius", 8, "required"),
    "yaml_syntax": (_sub("  pose: [1, 1, 0]\n", "  pose: [1, 1, 0\n"), "", 16, "YAML"),
    "yaml_tab": (_sub("  resolution: 0.1\n", "\tresolution: 0.1\n"), "", 4, "YAML"),
    "polygon_2_vertices": (_sub("[[4, 4], [6, 4], [6, 6], [4, 6]]", "[[4, 4], [6, 4]]"),
                           "map.walls[0]", 6, "3 vertices"),
    "self_intersecting": (_sub("[[4, 4], [6, 4], [6, 6], [4, 6]]",
                               "[[4, 4], [6, 6], [6, 4], [4, 6]]"),
                          "map.walls[0]", 6, "self-intersecting"),
    "collinear_polygon": (_sub("[[1, 6], [3, 6], [3, 8]]", "[[1, 6], [2, 6], [3, 6]]"),
                          "crowds[0].polygon", 10, "polygon"),
    "probability_1_5": (_sub("probability: 0.5", "probability: 1.5"),
                        "crowds[0].probability", 10, "less than or equal to 1"),
    "probability_and_counts": (_sub("probability: 0.5", "probability: 0.5, counts: [1]"),
                               "crowds[0]", 10, "exactly one"),
    "negative_count": (_sub("probability: 0.5", "counts: [3, -1]"),
                       "crowds[0].counts[1]", 10, "greater than or equal to 0"),
    "start_inside_wall": (_sub("pose: [1, 1, 0]", "pose: [5, 5, 0]"), "robot.pose", 15, "walls[0]"),
    "start_outside_bounds": (_sub("pose: [1, 1, 0]", "pose: [-1, 1, 0]"), "robot.pose", 15,
                             "outside"),
    "goal_outside_bounds": (_sub("  - [9, 9]\n", "  - [9, 12]\n"), "goals[0]", 17, "outside"),
    "goal_inside_obstacle": (_sub("  - [9, 9]\n", "  - [8.2, 2.1]\n"), "goals[0]", 17,
                             "obstacles[0]"),
    "pedestrian_inside_wall": (_sub("position: [2, 2]", "position: [5.5, 4.5]"),
                               "pedestrians[0].position", 12, "walls[0]"),
    "goal_region_outside": (_sub("center: [9, 5]", "center: [9.8, 5]"),
                            "global_planner.goal_region", 19, "bounds"),
    "resolution_0": (_sub("resolution: 0.1", "resolution: 0"), "map.resolution", 4,
                     "greater than 0"),
    "bounds_inverted": (_sub("bounds: [[0, 0], [10, 10]]", "bounds: [[0, 10], [10, 0]]"),
                        "map.bounds", 3, "min must be < max"),
    "duplicate_ids": (_sub("id: p2", "id: p1"), "pedestrians[1].id", 13, "duplicate id 'p1'"),
    "nan": (_sub("position: [2, 2]", "position: [.nan, 2]"), "pedestrians[0].position[0]", 12,
            "finite"),
    "inf": (_sub("radius: 0.5", "radius: .inf"), "map.obstacles[0].radius", 8, "finite"),
    "bad_behaviour": (_sub("behaviour: constant", "behaviour: walking"),
                      "pedestrians[0].behaviour", 12, "'walking'"),
    "replay_without_track": (_sub("behaviour: constant", "behaviour: replay"),
                             "pedestrians[0]", 12, "replay"),
    "velocity_3_numbers": (_sub("velocity: [0.5, 0]", "velocity: [0.5, 0, 1]"),
                           "pedestrians[0].velocity", 12, "expected 2 numbers, got 3"),
    "pose_2_numbers": (_sub("pose: [1, 1, 0]", "pose: [1, 1]"), "robot.pose", 15,
                       "expected 3 numbers"),
    "bad_version": (_sub("version: 1", "version: 2"), "version", 1, "1"),
    "bool_as_number": (_sub("mpc: {v_max: 0.7}", "mpc: {v_max: true}"), "mpc.v_max", 20,
                       "number"),
    "v_max_0": (_sub("mpc: {v_max: 0.7}", "mpc: {v_max: 0}"), "mpc.v_max", 20, "greater than 0"),
    "horizon_1": (_sub("mpc: {v_max: 0.7}", "mpc: {horizon: 1}"), "mpc.horizon", 20,
                  "greater than or equal to 2"),
    "eps_0": (_sub("mpc: {v_max: 0.7}", "mpc: {eps: 0}"), "mpc.eps", 20, "eps"),
    "duplicate_key": (_sub("mpc: {v_max: 0.7}\n", "mpc: {v_max: 0.7}\nmpc: {v_max: 0.5}\n"),
                      "mpc", 21, "twice"),
    "top_level_list": ("- 1\n- 2\n", "", 1, "mapping"),
    "empty_file": ("", "", None, "empty"),
    "binary_garbage": (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe" + bytes(range(256)), "", 1, "UTF-8"),
    "control_characters": ("version: 1\x00\x07\n", "", 1, "YAML"),
    "recursive_alias": (GOOD + "goals: &a [*a]\n", "", 21, "recursive alias"),
    "billion_laughs": (GOOD.replace("goals:\n  - [9, 9]\n", "") + "".join(
        f"{k}: &{k} [{', '.join([f'*{p}'] * 10) if p else '1'}]\n"
        for p, k in zip(["", *"abcdef"], "abcdefg", strict=True)) + "goals: *g\n",
        "", 24, "aliases are expanded"),
    "deeply_nested": (GOOD + "goals: " + "[" * 1000 + "]" * 1000 + "\n", "", 21, "levels deep"),
}


def _write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / f"{name}.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def test_the_good_file_is_valid() -> None:
    parse_scenario(GOOD)


def test_at_least_15_kinds() -> None:
    assert len(BAD) >= 15


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_file_names_field_and_line(name: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    content, field, line, word = BAD[name]
    path = _write(tmp_path, name, content)
    before = path.read_bytes()
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    problems = info.value.problems
    hits = [p for p in problems if p.path == field]
    assert hits, f"no problem at {field!r}: {problems}"
    assert any(p.line == line for p in hits), [(p.path, p.line) for p in problems]
    assert any(word in p.message for p in hits), [p.message for p in hits]
    assert all(p.source == str(path) for p in problems)
    # one line per problem: "<file>:<line>: <field>: <message>"
    text = str(info.value)
    assert len(text.splitlines()) == len(problems)
    prefix = f"{path}:{line}: " if line is not None else f"{path}: "
    assert any(s.startswith(prefix + (f"{field}: " if field else "")) for s in text.splitlines())
    # the CLI says the same and exits 1
    assert cli_main(["validate", str(path)]) == 1
    err = capsys.readouterr().err
    assert prefix in err and "Traceback" not in err
    assert path.read_bytes() == before


def test_every_offending_field_is_named_at_once() -> None:
    text = (GOOD.replace("version: 1", "version: 3")
            .replace("velocity: [0.5, 0]", "velocity: [0.5]")
            .replace("probability: 0.5", "probability: -0.1")
            .replace("mpc: {v_max: 0.7}", "mpc: {v_max: -1, horizon: 0, colour: 1}"))
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="multi.yaml")
    got = {(p.path, p.line) for p in info.value.problems}
    assert {("version", 1), ("pedestrians[0].velocity", 12), ("crowds[0].probability", 10),
            ("mpc.v_max", 20), ("mpc.horizon", 20), ("mpc.colour", 20)} <= got
    assert str(info.value).splitlines()[0].startswith("multi.yaml:")


def test_cross_field_problems_are_all_reported() -> None:
    text = (GOOD.replace("pose: [1, 1, 0]", "pose: [5, 5, 0]")
            .replace("  - [9, 9]\n", "  - [9, 12]\n  - [5, 5.5]\n")
            .replace("id: p2", "id: p1"))
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    got = {p.path for p in info.value.problems}
    assert {"robot.pose", "goals[0]", "goals[1]", "pedestrians[1].id"} <= got


def test_validate_subprocess_exit_1_no_traceback(tmp_path: Path) -> None:
    paths = [_write(tmp_path, n, BAD[n][0]) for n in sorted(BAD)]
    good = _write(tmp_path, "good", GOOD)
    before = {p: p.read_bytes() for p in [*paths, good]}
    extra = [str(tmp_path / "missing.yaml"), str(tmp_path)]  # a missing file, a directory
    r = subprocess.run([sys.executable, "-m", "hawheel_core.cli", "validate", str(good),
                        *map(str, paths), *extra], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    assert "Traceback" not in r.stderr + r.stdout
    for p in paths:
        assert str(p) in r.stderr, p.name
    assert f"{tmp_path / 'missing.yaml'}: file not found" in r.stderr
    assert f"{tmp_path}: is a directory" in r.stderr
    assert f"{good}: ok" in r.stdout
    assert all(p.read_bytes() == b for p, b in before.items())
    ok = subprocess.run([sys.executable, "-m", "hawheel_core.cli", "validate", str(good)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and ok.stderr == ""


# --- saving never damages the target ---------------------------------------------------------


@pytest.fixture
def existing(tmp_path: Path) -> Path:
    d = tmp_path / "dir"
    d.mkdir()
    target = d / "s.yaml"
    target.write_text("# my precious file\nversion: 1\n")
    return target


def _assert_untouched(target: Path, content: bytes) -> None:
    assert target.read_bytes() == content
    assert sorted(p.name for p in target.parent.iterdir()) == [target.name]


def test_save_into_a_read_only_directory(existing: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    content = existing.read_bytes()
    os.chmod(existing.parent, 0o555)
    try:
        if os.access(existing.parent, os.W_OK):
            # root ignores the mode bits: fail where the kernel would (creating the temp file)
            real_open = os.open

            def denied(path: object, flags: int, *args: object, **kwargs: object) -> int:
                if flags & os.O_CREAT:
                    raise PermissionError(13, "Permission denied", str(existing.parent))
                return real_open(path, flags, *args, **kwargs)

            monkeypatch.setattr(fileio.os, "open", denied)
        with pytest.raises(ScenarioError) as info:
            save_scenario(parse_scenario(GOOD), existing)
        assert str(existing) in str(info.value)
        assert "Permission denied" in str(info.value)
    finally:
        os.chmod(existing.parent, 0o755)
    _assert_untouched(existing, content)


@pytest.mark.parametrize("fail_at", ["replace", "fsync", "write"])
def test_save_failing_midway_leaves_target_and_no_temp(existing: Path, fail_at: str,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    content = existing.read_bytes()

    def boom(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied")

    if fail_at == "replace":
        monkeypatch.setattr(sc.os, "replace", boom)
    elif fail_at == "fsync":
        monkeypatch.setattr(sc.os, "fsync", boom)
    else:
        real_fdopen = os.fdopen

        class HalfFull:
            """The temp file's object: the disk fills half-way through the first write."""

            def __init__(self, f) -> None:
                self.f = f

            def write(self, data: bytes) -> int:
                self.f.write(bytes(data[: len(data) // 2]))
                self.f.flush()
                raise OSError(28, "No space left on device")

            def __getattr__(self, name: str):
                return getattr(self.f, name)

            def __enter__(self):
                return self

            def __exit__(self, *exc: object) -> None:
                self.f.close()

        monkeypatch.setattr(fileio.os, "fdopen",
                            lambda fd, *a, **k: HalfFull(real_fdopen(fd, *a, **k)))
    with pytest.raises(ScenarioError) as info:
        save_scenario(parse_scenario(GOOD), existing)
    assert str(existing) in str(info.value)
    assert "cannot save" in str(info.value)
    _assert_untouched(existing, content)


def test_save_under_a_regular_file(existing: Path) -> None:
    content = existing.read_bytes()
    with pytest.raises(ScenarioError) as info:
        save_scenario(parse_scenario(GOOD), existing / "child.yaml")
    assert str(existing / "child.yaml") in str(info.value)
    _assert_untouched(existing, content)


def test_save_onto_a_directory(existing: Path) -> None:
    with pytest.raises(ScenarioError):
        save_scenario(parse_scenario(GOOD), existing.parent)
    _assert_untouched(existing, existing.read_bytes())


def test_save_of_an_invalid_model_writes_nothing(existing: Path) -> None:
    content = existing.read_bytes()
    s = parse_scenario(GOOD)
    s.goals = [(50.0, 50.0)]  # each field valid, the whole not: outside the bounds
    with pytest.raises(ScenarioError) as info:
        save_scenario(s, existing)
    assert any(p.path == "goals[0]" for p in info.value.problems)
    _assert_untouched(existing, content)
