"""Editing the shared scenario from the browser.

The edit functions at the top are pure: each changes a scenario data dict (the
YAML's content) in place; :class:`Editor` wires them to GUI controls and floor
clicks and commits every change through :meth:`ScenarioStore.edit`, which
validates it (an invalid edit is refused with a notification to the tab that made
it, and nothing is lost). A floor click is the pointer ray met with the plane
z = 0: ``t = -o_z / d_z`` (rejected when the ray points away, t < 0).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from workbench import facade
from workbench.inputs import choice_value, guard_choice
from workbench.render import SceneRenderer
from workbench.store import ScenarioStore

MODES = ("view", "add goal", "set start", "goal region", "draw wall", "draw crowd",
         "add pedestrian", "move pedestrian")
BEHAVIOURS = ("constant", "social_force", "orca")
PICK_RADIUS_M = 0.6
#: Parameter fields: (section.field, name); the unit in the label, the bounds, default
#: and docstring in the hint come from the parameter's declaration (``facade.param_decl``).
PARAMETERS = (
    ("global_planner.iterations", "RRT* iterations"),
    ("global_planner.w_p", "Crowd weight"),
    ("mpc.v_max", "Max speed"),
    ("mpc.a_max", "Max accel"),
    ("mpc.horizon", "Horizon"),
    ("sim.duration", "Duration"),
)
Notify = Callable[[Any, str, str], None]


# --- pure edits on scenario data ----------------------------------------------
def floor_point(origin: Sequence[float], direction: Sequence[float]) -> tuple[float, float] | None:
    """Where a pointer ray meets the floor z = 0, or None."""
    oz, dz = float(origin[2]), float(direction[2])
    if abs(dz) < 1e-9:
        return None
    t = -oz / dz
    if t < 0:
        return None
    return float(origin[0] + t * direction[0]), float(origin[1] + t * direction[1])


def _r(v: float) -> float:
    return round(float(v), 3)


def add_goal(data: dict, xy: Sequence[float]) -> None:
    data.setdefault("goals", []).append([_r(xy[0]), _r(xy[1])])


def set_start(data: dict, xy: Sequence[float], heading: float) -> None:
    data["robot"]["pose"] = [_r(xy[0]), _r(xy[1]), _r(heading)]


def set_goal_region(data: dict, xy: Sequence[float], size: Sequence[float] = (1.0, 1.0)) -> None:
    gp = data.get("global_planner") or {}
    region = dict(gp.get("goal_region") or {})
    region["center"] = [_r(xy[0]), _r(xy[1])]
    region.setdefault("size", [float(size[0]), float(size[1])])
    gp["goal_region"] = region
    data["global_planner"] = gp


def add_wall_polygon(data: dict, points: Sequence[Sequence[float]]) -> None:
    data["map"].setdefault("walls", []).append([[_r(x), _r(y)] for x, y in points])


def wall_polyline(points: Sequence[Sequence[float]], thickness: float) -> list[list[list[float]]]:
    """An open polyline as one rectangle (thickness [m]) per segment."""
    out = []
    pts = np.asarray(points, float)
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        d = b - a
        n = float(np.hypot(*d))
        if n < 1e-9:
            continue
        off = np.array([-d[1], d[0]]) / n * thickness / 2
        out.append([[_r(x), _r(y)] for x, y in (a - off, b - off, b + off, a + off)])
    return out


def add_crowd(data: dict, points: Sequence[Sequence[float]], probability: float | None = None,
              counts: Sequence[int] | None = None) -> None:
    crowd: dict[str, Any] = {"polygon": [[_r(x), _r(y)] for x, y in points]}
    if counts:
        crowd["counts"] = [int(c) for c in counts]
    else:
        crowd["probability"] = float(probability if probability is not None else 0.5)
    data.setdefault("crowds", []).append(crowd)


def set_crowd(data: dict, index: int, probability: float | None = None,
              counts: Sequence[int] | None = None) -> None:
    crowd = data["crowds"][index]
    crowd.pop("probability", None)
    crowd.pop("counts", None)
    if counts:
        crowd["counts"] = [int(c) for c in counts]
    else:
        crowd["probability"] = float(probability if probability is not None else 0.5)


def polygon_targets(data: dict) -> list[str]:
    """The polygons whose vertices can be dragged: ``wall i`` and ``crowd i``."""
    walls = (data.get("map") or {}).get("walls") or []
    return ([f"wall {i}" for i in range(len(walls))]
            + [f"crowd {i}" for i in range(len(data.get("crowds") or []))])


def polygon_of(data: dict, target: str) -> list:
    """The vertex list of ``target`` (``wall i`` / ``crowd i``) inside ``data``."""
    kind, i = target.split()
    if kind == "wall":
        return data["map"]["walls"][int(i)]
    return data["crowds"][int(i)]["polygon"]


def move_vertex(data: dict, target: str, k: int, xy: Sequence[float]) -> None:
    polygon_of(data, target)[k] = [_r(xy[0]), _r(xy[1])]


def delete_crowd(data: dict, index: int) -> None:
    del data["crowds"][index]


def new_pedestrian_id(data: dict) -> str:
    ids = {p.get("id") for p in data.get("pedestrians", [])}
    k = len(ids) + 1
    while f"p{k}" in ids:
        k += 1
    return f"p{k}"


def add_pedestrian(data: dict, xy: Sequence[float], velocity: Sequence[float],
                   behaviour: str = "constant") -> str:
    pid = new_pedestrian_id(data)
    ped: dict[str, Any] = {"id": pid, "position": [_r(xy[0]), _r(xy[1])],
                           "velocity": [_r(velocity[0]), _r(velocity[1])],
                           "behaviour": behaviour}
    data.setdefault("pedestrians", []).append(ped)
    return pid


def nearest_pedestrian(data: dict, xy: Sequence[float], radius: float) -> str | None:
    """Id of the pedestrian whose start is nearest to ``xy`` within ``radius`` [m]."""
    best, best_d = None, radius
    for p in data.get("pedestrians", []):
        if p.get("position") is None:
            continue
        d = math.hypot(p["position"][0] - xy[0], p["position"][1] - xy[1])
        if d <= best_d:
            best, best_d = p["id"], d
    return best


def _ped(data: dict, pid: str) -> dict:
    for p in data.get("pedestrians", []):
        if p.get("id") == pid:
            return p
    raise KeyError(f"no pedestrian {pid!r}")


def move_pedestrian(data: dict, pid: str, xy: Sequence[float]) -> None:
    _ped(data, pid)["position"] = [_r(xy[0]), _r(xy[1])]


def set_pedestrian(data: dict, pid: str, velocity: Sequence[float], behaviour: str) -> None:
    p = _ped(data, pid)
    p["velocity"] = [_r(velocity[0]), _r(velocity[1])]
    p["behaviour"] = behaviour


def delete_pedestrian(data: dict, pid: str) -> None:
    data["pedestrians"] = [p for p in data.get("pedestrians", []) if p.get("id") != pid]


def set_section(data: dict, section: str, values: dict[str, Any]) -> None:
    """Set parameters of ``mpc``, ``sim`` or ``global_planner`` (must exist for the latter)."""
    if section == "global_planner" and not data.get("global_planner"):
        raise KeyError("the scenario has no global planner: set a goal region first")
    sec = dict(data.get(section) or {})
    sec.update(values)
    data[section] = sec


def param_text(world: Any, key: str) -> str:
    """The value in force of parameter ``section.field`` as text ("" if the section is
    absent, e.g. no global planner)."""
    section, name = key.split(".")
    sec = getattr(world, section, None)
    if sec is None:
        return ""
    v = getattr(sec, name)
    return str(v) if isinstance(v, int | str) else f"{float(v):g}"


def unit_text(unit: str) -> str:
    """A declared unit as shown: powers as superscripts (``m/s^2`` -> ``m/s²``)."""
    return unit.replace("^2", "²").replace("^3", "³")


def param_label(name: str, decl: facade.ParamDecl) -> str:
    """``name [unit]`` with the declared unit (``name`` alone for a pure number)."""
    return f"{name} [{unit_text(decl.unit)}]" if decl.unit else name


def bounds_text(decl: facade.ParamDecl) -> str:
    """The declared bounds as an interval: ``(0, 3]``, ``>= 0``; "" when unbounded."""
    b = decl.bounds
    lo = ("[", b["ge"]) if "ge" in b else ("(", b["gt"]) if "gt" in b else None
    hi = ("]", b["le"]) if "le" in b else (")", b["lt"]) if "lt" in b else None
    if lo and hi:
        return f"{lo[0]}{lo[1]:g}, {hi[1]:g}{hi[0]}"
    if lo:
        return f"{'>=' if lo[0] == '[' else '>'} {lo[1]:g}"
    if hi:
        return f"{'<=' if hi[0] == ']' else '<'} {hi[1]:g}"
    return ""


def param_hint(decl: facade.ParamDecl) -> str:
    """``key: docstring (bounds, default)`` from the declaration."""
    d = decl.default
    shown = "" if d is None else f"default {d:g}" if isinstance(d, int | float) else f"default {d}"
    extra = [t for t in (bounds_text(decl), shown) if t]
    tail = f" ({'; '.join(extra)})" if extra else ""
    return f"{decl.key}: {decl.doc}{tail}"


def number_limits(decl: facade.ParamDecl) -> dict[str, float]:
    """``min``, ``max`` and ``step`` of a number input from the declared closed bounds
    (step: a 1-2-5 value near a twentieth of the range)."""
    b = decl.bounds
    out = {k: float(b[n]) for k, n in (("min", "ge"), ("max", "le")) if n in b}
    if "min" in out and "max" in out and out["max"] > out["min"]:
        raw = (out["max"] - out["min"]) / 20
        e = 10.0 ** math.floor(math.log10(raw))
        out["step"] = min((m * e for m in (1, 2, 5, 10)), key=lambda x: abs(x - raw))
    return out


def parse_counts(text: str) -> list[int] | None:
    """``"3, 4, 5"`` -> [3, 4, 5]; empty -> None."""
    parts = [p for p in text.replace(";", ",").replace(" ", ",").split(",") if p.strip()]
    return [int(p) for p in parts] if parts else None


# --- GUI -------------------------------------------------------------------------
#: viser (1.1) sends a click, a rectangle selection and node drags, no pointer-move
#: ("hover") events; a drag on a node reports the pointer live, so a shift-drag on
#: the floor follows the cursor.
CURSOR_HINT = ("Cursor: click the floor for its world coordinates, or hold Shift and "
               "drag on the floor to follow the pointer.")


class Editor:
    """Edit controls (in the current GUI container) and floor-click handling."""

    def __init__(self, gui: Any, store: ScenarioStore, renderer: SceneRenderer,
                 notify: Notify) -> None:
        """``gui``: this tab's GUI (click mode, draft and selection are the tab's own);
        ``renderer``: this tab's moving scene (the draft is drawn there)."""
        self.gui, self.store, self.renderer, self.notify = gui, store, renderer, notify
        self.draft: list[tuple[float, float]] = []
        self._armed: str | None = None
        self.mode = gui.add_dropdown("Click mode", MODES, initial_value="view")
        guard_choice(self.mode, notify)
        self.mode.on_update(lambda _e: self._clear_draft())
        self.mode.on_update(lambda _e: setattr(self, "_armed", None))
        self.heading = gui.add_number("Start heading [deg]", 0.0, step=5.0)
        self.undo_btn = gui.add_button("Undo last edit", icon="arrow-back-up")
        self.undo_btn.on_click(self._undo)
        self.redo_btn = gui.add_button("Redo", icon="arrow-forward-up")
        self.redo_btn.on_click(self._redo)
        self.cursor = gui.add_markdown(CURSOR_HINT)
        self.status = gui.add_markdown("")
        self._vertex_handles: list[Any] = []
        self._handles_lock = threading.RLock()
        with gui.add_folder("Walls & crowds"):
            self._add_wall_controls()
            self._add_crowd_controls()
        with gui.add_folder("Pedestrians"):
            self._add_pedestrian_controls()
        with gui.add_folder("Goals"):
            b = gui.add_button("Clear goals")
            b.on_click(lambda e: self.commit(e.client, "clear goals",
                                             lambda d: d.__setitem__("goals", [])))
        with gui.add_folder("Parameters", expand_by_default=False):
            self._add_parameter_controls()
        self.refresh()

    def _add_wall_controls(self) -> None:
        gui = self.gui
        self.thickness = gui.add_number("Thickness [m]", 0.2, min=0.02, step=0.05)
        p_decl = facade.param_decl("crowds.probability")
        self.crowd_p = gui.add_number(param_label("New crowd p", p_decl), 0.5,
                                      **number_limits(p_decl))
        self.crowd_counts = gui.add_text("New counts", "")
        self.close_btn = gui.add_button("Close polygon")
        self.close_btn.on_click(self._close_polygon)
        self.finish_btn = gui.add_button("Finish wall polyline")
        self.finish_btn.on_click(self._finish_polyline)
        self.cancel_btn = gui.add_button("Cancel drawing")
        self.cancel_btn.on_click(lambda _e: self._clear_draft())
        self.drag_sel = gui.add_dropdown("Drag vertices of", ("-",))
        guard_choice(self.drag_sel, self.notify)
        self.drag_sel.on_update(lambda _e: self._show_vertex_handles())

    def _add_crowd_controls(self) -> None:
        gui = self.gui
        self.crowd_sel = gui.add_dropdown("Crowd", ("-",))
        guard_choice(self.crowd_sel, self.notify)
        self.crowd_sel.on_update(self._crowd_selected)
        p_decl = facade.param_decl("crowds.probability")
        self.crowd_edit_p = gui.add_number(param_label("Crowd probability", p_decl), 0.5,
                                           **number_limits(p_decl))
        self.crowd_edit_counts = gui.add_text("Crowd counts", "")
        b = gui.add_button("Apply to crowd")
        b.on_click(self._apply_crowd)
        b = gui.add_button("Delete crowd", color="red")
        b.on_click(self._delete_crowd)

    def _add_pedestrian_controls(self) -> None:
        gui = self.gui
        # What a click in "add pedestrian" mode creates ...
        self.new_vel = gui.add_vector2("New v [m/s]", (0.5, 0.0), step=0.1)
        self.new_beh = gui.add_dropdown("New: behaviour", BEHAVIOURS)
        guard_choice(self.new_beh, self.notify)
        # ... and the selected pedestrian's own fields (separate).
        self.ped_sel = gui.add_dropdown("Pedestrian", ("-",))
        guard_choice(self.ped_sel, self.notify)
        self.ped_sel.on_update(self._ped_selected)
        self.ped_vel = gui.add_vector2("Its velocity [m/s]", (0.0, 0.0), step=0.1)
        self.ped_beh = gui.add_dropdown("Its behaviour", BEHAVIOURS)
        guard_choice(self.ped_beh, self.notify)
        b = gui.add_button("Apply to pedestrian")
        b.on_click(self._apply_ped)
        b = gui.add_button("Delete pedestrian", color="red")
        b.on_click(self._delete_ped)

    def _add_parameter_controls(self) -> None:
        gui = self.gui
        self.planner = gui.add_dropdown("Planner", ("rrt", "lattice"))
        guard_choice(self.planner, self.notify)
        # Text fields: the browser clamps or blanks nothing; the scenario edge reads
        # each value as YAML would and the models refuse it with field and limit.
        decls = {key: facade.param_decl(key) for key, _name in PARAMETERS}
        self.params = {key: gui.add_text(param_label(name, decls[key]), "",
                                         hint=param_hint(decls[key]))
                       for key, name in PARAMETERS}
        b = gui.add_button("Apply parameters")
        b.on_click(self._apply_params)

    # --- plumbing ----------------------------------------------------------------
    def commit(self, client: Any, label: str, change: Callable[[dict], None]) -> bool:
        """Run an edit through the store; tell the client why if it is refused."""
        try:
            self.store.edit(label, change)
        except facade.ScenarioError as exc:
            self.notify(client, f"Edit refused: {label}", facade.describe_error(exc))
            return False
        except (KeyError, IndexError, ValueError) as exc:
            self.notify(client, f"Edit refused: {label}", str(exc))
            return False
        return True

    def refresh(self) -> None:
        """Sync the GUI with the current scenario (lists, parameter values)."""
        snap = self.store.snapshot
        d = snap.data
        crowds = [f"{i}" for i in range(len(d.get("crowds", [])))] or ["-"]
        self.crowd_sel.options = tuple(crowds)
        ids = [p["id"] for p in d.get("pedestrians", [])] or ["-"]
        self.ped_sel.options = tuple(ids)
        self.drag_sel.options = ("-", *polygon_targets(d))
        self._show_vertex_handles()
        w = snap.world
        if w.global_planner is not None:
            self.planner.value = w.global_planner.planner
        for key, field in self.params.items():  # the values in force
            field.value = param_text(w, key)
        self.status.content = (f"Undo depth: {self.store.undo_depth}, "
                               f"redo depth: {self.store.redo_depth}")

    # --- vertex dragging (this tab's handles) --------------------------------------------
    def _show_vertex_handles(self) -> None:
        """A 2-D drag handle on each vertex of the chosen polygon (none for "-")."""
        with self._handles_lock:  # option changes and scenario changes both rebuild
            for h in self._vertex_handles:
                h.remove()
            self._vertex_handles = []
            target = choice_value(self.drag_sel, "-")
            if target in (None, "-"):
                return
            try:
                pts = polygon_of(self.store.snapshot.data, target)
            except (KeyError, IndexError, ValueError):
                return
            scene = self.renderer.scene
            for k, (x, y) in enumerate(pts):
                h = scene.add_transform_controls(
                    f"/edit/vertices/{k}", scale=0.6, active_axes=(True, True, False),
                    disable_rotations=True, depth_test=False,
                    position=(float(x), float(y), 0.05))
                h.on_update(lambda e, k=k, target=target: self._vertex_moved(e, target, k))
                self._vertex_handles.append(h)

    def _vertex_moved(self, event: Any, target: str, k: int) -> None:
        if getattr(event, "phase", "end") != "end":
            return
        xy = tuple(float(v) for v in event.target.position[:2])
        if not self.commit(event.client, f"move {target} vertex {k}",
                           lambda d: move_vertex(d, target, k, xy)):
            self._show_vertex_handles()  # back where the scenario has it

    def _clear_draft(self) -> None:
        self.draft = []
        self.renderer.show_draft([], closed=False)

    def _undo(self, event: Any) -> None:
        label = self.store.undo()
        if label is None:
            self.notify(event.client, "Nothing to undo", "")

    def _redo(self, event: Any) -> None:
        label = self.store.redo()
        if label is None:
            self.notify(event.client, "Nothing to redo", "")

    # --- clicks --------------------------------------------------------------------
    def show_cursor(self, xy: tuple[float, float], live: bool = False) -> None:
        """The floor point under the pointer (``live``: while shift-dragging) or of the
        last click: in the panel and as a crosshair with its coordinates in the scene."""
        how = "under the pointer" if live else "last click"
        self.cursor.content = (f"Cursor ({how}): x = {xy[0]:.2f} m, y = {xy[1]:.2f} m "
                               "(world frame)")
        self.renderer.show_cursor(xy)

    def on_floor_click(self, client: Any, xy: tuple[float, float]) -> None:
        self.show_cursor(xy)
        mode = choice_value(self.mode, "view")
        if mode == "add goal":
            self.commit(client, "add goal", lambda d: add_goal(d, xy))
        elif mode == "set start":
            th = math.radians(float(self.heading.value))
            self.commit(client, "set start", lambda d: set_start(d, xy, th))
        elif mode == "goal region":
            self.commit(client, "set goal region", lambda d: set_goal_region(d, xy))
        elif mode in ("draw wall", "draw crowd"):
            self.draft.append(xy)
            self.renderer.show_draft(self.draft, closed=mode == "draw crowd")
        elif mode == "add pedestrian":
            vel = tuple(self.new_vel.value)
            beh = choice_value(self.new_beh, BEHAVIOURS[0])
            added: list[str] = []
            if self.commit(client, "add pedestrian",
                           lambda d: added.append(add_pedestrian(d, xy, vel, beh))):
                self.select_pedestrian(added[-1])
        elif mode == "move pedestrian":
            near = nearest_pedestrian(self.store.snapshot.data, xy, PICK_RADIUS_M)
            if self._armed is None and near is not None:
                self.ped_sel.value = near  # first click picks a pedestrian ...
                self._ped_selected(None)
                self._armed = near
                return
            pid = self._armed or self.ped_sel.value
            self._armed = None  # ... the next one puts it down
            self.commit(client, f"move {pid}", lambda d: move_pedestrian(d, pid, xy))

    def _close_polygon(self, event: Any) -> None:
        pts = list(self.draft)
        if len(pts) < 3:
            self.notify(event.client, "Need at least 3 points", "Click on the floor first.")
            return
        if self.mode.value == "draw crowd":
            counts_text = self.crowd_counts.value
            try:
                counts = parse_counts(counts_text)
            except ValueError:
                self.notify(event.client, "Bad counts", f"not integers: {counts_text!r}")
                return
            p = float(self.crowd_p.value)
            ok = self.commit(event.client, "add crowd", lambda d: add_crowd(d, pts, p, counts))
        else:
            ok = self.commit(event.client, "add wall", lambda d: add_wall_polygon(d, pts))
        if ok:
            self._clear_draft()

    def _finish_polyline(self, event: Any) -> None:
        pts = list(self.draft)
        if len(pts) < 2:
            self.notify(event.client, "Need at least 2 points", "Click on the floor first.")
            return
        polys = wall_polyline(pts, float(self.thickness.value))

        def change(d: dict) -> None:
            for poly in polys:
                add_wall_polygon(d, poly)

        if self.commit(event.client, "add wall polyline", change):
            self._clear_draft()

    # --- crowds / pedestrians / parameters --------------------------------------------
    def _crowd_index(self) -> int | None:
        v = self.crowd_sel.value
        return int(v) if v.isdigit() else None

    def _crowd_selected(self, _event: Any) -> None:
        i = self._crowd_index()
        crowds = self.store.snapshot.world.crowds
        if i is not None and i < len(crowds):
            self.crowd_edit_p.value = round(float(crowds[i].probability), 3)
            counts = crowds[i].counts
            self.crowd_edit_counts.value = ", ".join(map(str, counts)) if counts else ""

    def _apply_crowd(self, event: Any) -> None:
        i = self._crowd_index()
        if i is None:
            self.notify(event.client, "No crowd selected", "")
            return
        try:
            counts = parse_counts(self.crowd_edit_counts.value)
        except ValueError:
            self.notify(event.client, "Bad counts", self.crowd_edit_counts.value)
            return
        p = float(self.crowd_edit_p.value)
        self.commit(event.client, f"crowd {i}", lambda d: set_crowd(d, i, p, counts))

    def _delete_crowd(self, event: Any) -> None:
        i = self._crowd_index()
        if i is not None:
            self.commit(event.client, f"delete crowd {i}", lambda d: delete_crowd(d, i))

    def select_pedestrian(self, pid: str) -> None:
        """Make ``pid`` the selection and show its fields."""
        if pid in self.ped_sel.options:
            self.ped_sel.value = pid
            self._ped_selected(None)

    def _ped_selected(self, _event: Any) -> None:
        pid = self.ped_sel.value
        for p in self.store.snapshot.data.get("pedestrians", []):
            if p.get("id") == pid:
                if p.get("velocity") is not None:
                    self.ped_vel.value = tuple(float(v) for v in p["velocity"])
                if p.get("behaviour") in BEHAVIOURS:
                    self.ped_beh.value = p["behaviour"]

    def _apply_ped(self, event: Any) -> None:
        pid, vel, beh = self.ped_sel.value, tuple(self.ped_vel.value), self.ped_beh.value
        self.commit(event.client, f"edit {pid}", lambda d: set_pedestrian(d, pid, vel, beh))

    def _delete_ped(self, event: Any) -> None:
        pid = self.ped_sel.value
        self.commit(event.client, f"delete {pid}", lambda d: delete_pedestrian(d, pid))

    def _apply_params(self, event: Any) -> None:
        texts = {key: field.value for key, field in self.params.items()}
        planner = choice_value(self.planner, "rrt")
        try:
            values = {key: facade.parse_value(text, key) for key, text in texts.items()}
        except facade.ScenarioError as exc:
            self.notify(event.client, "Edit refused: parameters", facade.describe_error(exc))
            self.refresh()
            return

        def change(d: dict) -> None:
            for key, v in values.items():
                section, name = key.split(".")
                if section == "global_planner" and not d.get("global_planner"):
                    continue
                set_section(d, section, {name: v})
            if d.get("global_planner"):
                set_section(d, "global_planner", {"planner": planner})

        if not self.commit(event.client, "parameters", change):
            self.refresh()  # the fields show the values still in force
