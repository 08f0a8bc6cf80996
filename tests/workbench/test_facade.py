"""The facade over the scenario edge and the core api."""

from __future__ import annotations

from pathlib import Path

import pytest

from workbench import facade


def test_bundled_scenarios_are_listed_and_load() -> None:
    names = facade.list_scenarios()
    assert "default.yaml" in names
    assert any(n.startswith("thesis/") for n in names)
    sc = facade.load(facade.DEFAULT_SCENARIO)
    w = facade.to_world(sc, facade.SCENARIO_DIR)
    assert w.global_planner is not None and len(w.pedestrians) > 0


def test_dump_then_parse_round_trips(small_path: Path) -> None:
    sc = facade.load(small_path)
    again = facade.parse(facade.dump(sc))
    assert facade.to_data(again) == facade.to_data(sc)


def test_bad_uploads_are_scenario_errors() -> None:
    with pytest.raises(facade.ScenarioError) as exc:
        facade.parse(b"version: 1\nmap: [unclosed\n")
    assert facade.describe_error(exc.value)
    with pytest.raises(facade.ScenarioError):
        facade.parse(b"!!python/object/apply:os.system ['true']\n")  # safe_load only
    with pytest.raises(facade.ScenarioError) as exc:
        facade.parse(b"#" * (facade.MAX_UPLOAD_BYTES + 1))
    assert "larger" in facade.describe_error(exc.value)


def test_progress_adapter_accepts_the_usual_shapes() -> None:
    got: list[tuple[float, str]] = []
    cb = facade._progress_adapter(lambda f, s: got.append((f, s)), "x")
    cb(0.25)
    cb(3, 4)
    cb(0.5, "text")
    cb(7)  # clipped
    assert [g[0] for g in got] == [0.25, 0.75, 0.5, 1.0]


def test_call_passes_only_accepted_keywords() -> None:
    def f(world, plan=None):
        return (world, plan)

    assert facade._call(f, world=1, plan=2, rng=3, progress=None) == (1, 2)


def test_missing_core_function_is_reported_by_name() -> None:
    with pytest.raises(facade.CoreUnavailableError, match="no_such_function"):
        facade._core("api", "no_such_function")


def test_first_plan_of_a_database_says_it_is_preparing(monkeypatch) -> None:
    from hawheel_core import api

    monkeypatch.setattr(api, "_SWEPT", {})  # as in a new process
    world = facade.to_world(facade.load(facade.DEFAULT_SCENARIO))
    seen: list[tuple[float, str]] = []
    p = facade.plan(world, iterations=200, progress=lambda f, text: seen.append((f, text)))
    assert p.found or p.iterations == 200
    assert seen[0] == (0.0, api.PREPARING)
    assert seen[-1][1] == "planning" and all(t == "planning" for _, t in seen[1:])
    seen.clear()
    facade.plan(world, iterations=200, progress=lambda f, text: seen.append((f, text)))
    assert seen and all(t == "planning" for _, t in seen)
