"""The shared scenario store and the pure edits: validated, undoable, serialised."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from workbench import editing as ed
from workbench import facade
from workbench.store import ScenarioStore


@pytest.fixture()
def store(small_path: Path) -> ScenarioStore:
    return ScenarioStore(facade.load(small_path), small_path)


def test_edit_commits_a_validated_scenario(store: ScenarioStore) -> None:
    seen = []
    store.subscribe(lambda snap, label: seen.append((snap.version, label)))
    store.edit("add goal", lambda d: ed.add_goal(d, (3.0, 4.0)))
    snap = store.snapshot
    assert snap.data["goals"][-1] == [3.0, 4.0]
    assert np.allclose(snap.world.goals[-1], [3.0, 4.0])
    assert seen == [(1, "add goal")]


def test_invalid_edit_is_refused_and_nothing_changes(store: ScenarioStore) -> None:
    before = store.snapshot
    with pytest.raises(facade.ScenarioError) as exc:
        store.edit("goal outside", lambda d: ed.add_goal(d, (30.0, 4.0)))
    assert "outside" in facade.describe_error(exc.value)
    with pytest.raises(facade.ScenarioError):
        store.edit("start in wall", lambda d: ed.set_start(d, (4.1, 3.0), 0.0))
    assert store.snapshot is before and store.undo_depth == 0


def test_undo_restores_the_previous_state(store: ScenarioStore) -> None:
    d0 = store.data()
    store.edit("add goal", lambda d: ed.add_goal(d, (3.0, 4.0)))
    store.edit("ped", lambda d: ed.add_pedestrian(d, (2, 3), (0.1, 0.2)))
    assert store.undo() == "ped"
    assert store.undo() == "add goal"
    assert store.data() == d0
    assert store.undo() is None


def test_concurrent_edits_are_serialised(store: ScenarioStore) -> None:
    n_threads, per = 6, 8
    n0 = len(store.data()["goals"])

    def worker(i: int) -> None:
        for j in range(per):
            store.edit(f"g{i}.{j}", lambda d, i=i, j=j: ed.add_goal(d, (1 + 0.5 * i, 1 + 0.5 * j)))

    ts = [threading.Thread(target=worker, args=(i,)) for i in range(n_threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    goals = store.data()["goals"]
    assert len(goals) == n0 + n_threads * per
    assert store.snapshot.version == n_threads * per
    assert len({tuple(g) for g in goals[n0:]}) == n_threads * per  # none lost


def test_wall_polyline_makes_rectangles_of_the_thickness() -> None:
    polys = ed.wall_polyline([(0, 0), (3, 0), (3, 4)], 0.2)
    assert len(polys) == 2
    from workbench.geometry3d import signed_area
    areas = [abs(signed_area(np.array(p))) for p in polys]
    assert areas == pytest.approx([3 * 0.2, 4 * 0.2])
    assert np.allclose(np.array(polys[0]).mean(axis=0), [1.5, 0.0])


def test_walls_crowds_pedestrians_and_params(store: ScenarioStore) -> None:
    store.edit("wall", lambda d: ed.add_wall_polygon(d, [(1, 5), (2, 5), (2, 5.2), (1, 5.2)]))
    assert len(store.snapshot.world.map.walls) == 4
    store.edit("crowd", lambda d: ed.add_crowd(d, [(1, 1), (3, 1), (3, 3)], counts=[2, 3]))
    c = store.snapshot.world.crowds[-1]
    assert c.counts == (2, 3) and 0 < c.probability <= 1
    store.edit("crowd p", lambda d: ed.set_crowd(d, 1, probability=0.3))
    assert store.snapshot.world.crowds[1].probability == pytest.approx(0.3)
    assert "counts" not in store.snapshot.data["crowds"][1]
    pid = ed.new_pedestrian_id(store.data())
    store.edit("ped", lambda d: ed.add_pedestrian(d, (2, 3), (0.1, 0.2), "constant"))
    store.edit("move", lambda d: ed.move_pedestrian(d, pid, (2.5, 3.5)))
    store.edit("vel", lambda d: ed.set_pedestrian(d, pid, (0.0, -0.4), "constant"))
    p = [q for q in store.snapshot.world.pedestrians if q.id == pid][0]
    assert np.allclose(p.position, [2.5, 3.5]) and np.allclose(p.velocity, [0, -0.4])
    store.edit("del", lambda d: ed.delete_pedestrian(d, pid))
    assert pid not in [q.id for q in store.snapshot.world.pedestrians]
    store.edit("params", lambda d: ed.set_section(d, "mpc", {"v_max": 0.5, "horizon": 12}))
    assert store.snapshot.world.mpc.v_max == 0.5 and store.snapshot.world.mpc.horizon == 12
    store.edit("region", lambda d: ed.set_goal_region(d, (8.0, 4.0)))
    assert store.snapshot.world.global_planner.goal_region.center == (8.0, 4.0)
    with pytest.raises(facade.ScenarioError):
        store.edit("bad", lambda d: ed.set_section(d, "mpc", {"v_max": -1.0}))
    assert store.snapshot.world.mpc.v_max == 0.5


def test_parse_counts() -> None:
    assert ed.parse_counts("3, 4 5;6") == [3, 4, 5, 6]
    assert ed.parse_counts("  ") is None
    with pytest.raises(ValueError):
        ed.parse_counts("3, x")


def test_redo_applies_an_undone_edit_again_until_a_new_edit(store: ScenarioStore) -> None:
    """Issue 18: redo."""
    store.edit("goal a", lambda d: ed.add_goal(d, (3.0, 4.0)))
    store.edit("goal b", lambda d: ed.add_goal(d, (5.0, 4.0)))
    with_b = store.snapshot.data
    assert store.undo() == "goal b" and store.redo_depth == 1
    assert store.redo() == "goal b" and store.snapshot.data == with_b
    assert store.redo() is None
    store.undo()
    store.edit("goal c", lambda d: ed.add_goal(d, (6.0, 4.0)))  # a new edit ends redo
    assert store.redo_depth == 0 and store.redo() is None
    assert store.snapshot.data["goals"][-1] == [6.0, 4.0]


class _Handle:
    """A GUI handle that records how it was made (label, initial value, keywords)."""

    def __init__(self, kind: str, label: str, args: tuple, kwargs: dict) -> None:
        self.kind, self.label, self.kwargs = kind, label, kwargs
        opts = args[0] if kind == "add_dropdown" and args else ()
        self.options = tuple(opts)
        self.value = kwargs.get("initial_value", opts[0] if opts else (args or [""])[-1])

    def on_update(self, _f: object) -> None: ...
    def on_click(self, _f: object) -> None: ...
    def remove(self) -> None: ...
    def __enter__(self) -> _Handle: return self
    def __exit__(self, *_a: object) -> None: ...


class _Gui:
    def __init__(self) -> None:
        self.handles: list[_Handle] = []

    def __getattr__(self, name: str):
        if not name.startswith("add_"):
            raise AttributeError(name)

        def add(label: str, *args: object, **kwargs: object) -> _Handle:
            self.handles.append(_Handle(name, label, args, kwargs))
            return self.handles[-1]
        return add


def _declared(key: str):
    """(unit, bounds, default) straight from the dataclass field's ``param()``."""
    import dataclasses
    import typing

    from hawheel_core.paramspec import spec_of
    from hawheel_core.world import World

    section, name = key.split(".")
    tp = typing.get_type_hints(World)[section]
    cls = next(a for a in (tp, *typing.get_args(tp)) if dataclasses.is_dataclass(a))
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return spec_of(f).unit, spec_of(f).bounds(), f.default


def test_parameter_widgets_take_unit_and_bounds_from_the_declaration(
        store: ScenarioStore) -> None:
    """Every parameter field's label shows the declared unit and its hint the declared
    bounds and default; the crowd-probability inputs' min / max are the declared ones."""
    gui = _Gui()
    editor = ed.Editor(gui, store, renderer=None, notify=lambda *_a: None)
    by_label = {h.label: h for h in gui.handles}
    for key, name in ed.PARAMETERS:
        unit, bounds, default = _declared(key)
        h = editor.params[key]
        assert h.label == (f"{name} [{ed.unit_text(unit)}]" if unit else name)
        assert by_label[h.label] is h and h.kind == "add_text"
        assert h.kwargs["hint"].startswith(f"{key}: ")
        assert f"default {default:g}" in h.kwargs["hint"]
        for v in bounds.values():
            assert f"{v:g}" in h.kwargs["hint"], (key, h.kwargs["hint"])
    assert editor.params["mpc.v_max"].label == "Max speed [m/s]"
    assert editor.params["mpc.a_max"].label == "Max accel [m/s²]"
    assert "(0, 3]" in editor.params["mpc.v_max"].kwargs["hint"]
    unit, bounds, _ = _declared("crowds.probability")
    for h in (editor.crowd_p, editor.crowd_edit_p):
        assert h.kind == "add_number" and unit == "" and "[" not in h.label
        assert (h.kwargs["min"], h.kwargs["max"]) == (bounds["ge"], bounds["le"]) == (0, 1)
        assert h.kwargs["step"] == 0.05


def test_bounds_text_and_number_limits_follow_the_spec() -> None:
    decl = facade.ParamDecl("x.y", "m", {"gt": 0, "le": 3.0}, 0.7, "doc")
    assert ed.bounds_text(decl) == "(0, 3]" and ed.param_label("Y", decl) == "Y [m]"
    assert ed.number_limits(decl) == {"max": 3.0}          # an open bound gives no min
    decl = facade.ParamDecl("x.y", "", {"ge": 2, "le": 100}, 20, "doc")
    assert ed.bounds_text(decl) == "[2, 100]" and ed.param_label("Y", decl) == "Y"
    assert ed.number_limits(decl) == {"min": 2.0, "max": 100.0, "step": 5.0}
    assert ed.bounds_text(facade.ParamDecl("x.y", "", {"ge": 0}, 1, "")) == ">= 0"
    assert ed.param_hint(facade.ParamDecl("x.y", "", {}, None, "d")) == "x.y: d"
