"""One tab's Play panel: job buttons and progress, its own timeline, plots, metrics.

The jobs (plan, closed loop) and their results are shared by every tab
(:mod:`workbench.jobs`); the playback position is this tab's own. The timeline is a
thread ticking at ``FPS``: playback time advances by ``speed / FPS`` per tick and
every moving node of this tab is set inside one ``atomic()`` (``SceneRenderer.show_time``). The time
slider is set from that thread under ``_own_update``, so its ``on_update`` can tell
its own updates (ignored) from a user's scrub (``event.client`` set).
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np

from hawheel_core.trace import Plan, Trace
from workbench import facade
from workbench.inputs import choice_value, guard_choice
from workbench.jobs import Jobs
from workbench.render import SceneRenderer, legend_markdown
from workbench.store import ScenarioStore

FPS = 30.0
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")
PLOT_EVERY = 6  # refresh the plot cursors every 6th frame (5 Hz)
Notify = Callable[[Any, str, str], None]


#: Metric names whose unit the key does not spell.
_METRIC_LABELS = {
    "rms_accel": "RMS acceleration [m/s²]", "max_jerk": "Max jerk [m/s³]",
    "rms_jerk": "RMS jerk [m/s³]", "steps": "Controller steps", "seed": "Seed",
    "success": "Success (reached, no contact)",
}
_UNITS = (("_mps2", "m/s²"), ("_mps", "m/s"), ("_ms", "ms"), ("_m", "m"), ("_s", "s"))
_WORDS = {"mpc": "MPC", "rms": "RMS", "p": "P", "cmd": "command", "min": "min.",
          "max": "max.", "accel": "acceleration", "p99": "99th percentile"}


def metric_label(key: str) -> str:
    """``"min_pedestrian_distance_m"`` -> ``"Min. pedestrian distance [m]"``;
    ``"mpc_step_ms_p99"`` -> ``"MPC step 99th percentile [ms]"``."""
    if key in _METRIC_LABELS:
        return _METRIC_LABELS[key]
    words = key.split("_")
    unit = ""
    for i in range(len(words) - 1, 0, -1):  # the unit may sit before a statistic
        for suffix, u in _UNITS:
            if "_" + words[i] == suffix:
                unit = u
                del words[i]
                break
        if unit:
            break
    text = " ".join(_WORDS.get(w, w) for w in words if w)
    text = text[:1].upper() + text[1:]
    return f"{text} [{unit}]" if unit else text


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, int | float | np.integer | np.floating):
        return f"{float(v):.4g}"
    return str(v)


def metrics_markdown(m: dict | None, plan: Plan | None = None,
                     events: tuple[tuple[float, str], ...] = (),
                     compare: tuple[str, str, dict | None] | None = None) -> str:
    """A markdown table of metrics (numbers rounded), the plan's figures and the run's
    first events; ``compare`` = (this run's chair, the baseline's, its metrics): one
    column per chair, side by side."""
    cols = 1 if compare is None else 2
    head = "| metric | value |" if compare is None else \
        f"| metric | {compare[0]} | {compare[1]} |"
    lines = [head, "|---" * (cols + 1) + "|"]
    if plan is not None:
        pad = " |" * (cols - 1)
        lines += [f"| plan found | {plan.found} |{pad}", f"| plan cost | {plan.cost:.3g} |{pad}",
                  f"| plan crowd cost | {plan.crowd_cost:.3g} |{pad}",
                  f"| plan time | {plan.seconds:.2f} s |{pad}",
                  f"| tree nodes | {plan.tree_nodes} |{pad}"]
    other = (compare[2] or {}) if compare is not None else {}
    keys = list(m or {}) + [k for k in other if k not in (m or {})]
    for k in keys:
        row = f"| {metric_label(k)} | {_cell((m or {}).get(k))} |"
        lines.append(row + (f" {_cell(other.get(k))} |" if compare is not None else ""))
    if len(lines) == 2:
        return "No run yet."
    if events:
        lines += ["", "**Events**", ""]
        lines += [f"- t = {t:.1f} s: {text}" for t, text in events[:15]]
        if len(events) > 15:
            lines.append(f"- ... {len(events) - 15} more")
    return "\n".join(lines)


class Playback:
    """One tab's Play panel: job buttons and progress, its own timeline (time, speed,
    play / pause) driving its own moving nodes (``renderer``), plots and metrics. The
    jobs and their results are shared (:class:`workbench.jobs.Jobs`)."""

    def __init__(self, gui: Any, store: ScenarioStore, renderer: SceneRenderer,
                 notify: Notify, jobs: Jobs, atomic: Callable[[], Any]) -> None:
        self.gui, self.store, self.renderer, self.notify = gui, store, renderer, notify
        self.jobs, self._atomic = jobs, atomic
        self.trace: Trace | None = None
        self.metrics: dict | None = None
        self.baseline: Trace | None = None  # a compared baseline chair's run
        self.baseline_metrics: dict | None = None
        self.t = 0.0
        self.playing = False
        self.frame_ms: list[float] = []
        self._own_update = False
        self._stop = threading.Event()
        self._frame = 0
        self._plots: list[Any] = []
        self._plot_specs: list[Any] = []
        self._plot_step = -1
        with gui.add_folder("Plan & run"):
            self._add_job_controls()
        with gui.add_folder("Compare"):
            self.baseline_sel = gui.add_dropdown(
                "Baseline", tuple(facade.CHAIR_LABELS[c] for c in facade.BASELINES))
            guard_choice(self.baseline_sel, notify)
            self.compare_btn = gui.add_button("Run MPC and baseline", icon="users")
            self.compare_btn.on_click(lambda e: self.start_job("compare", e.client))
        with gui.add_folder("Timeline"):
            self._add_timeline_controls()
        with gui.add_folder("View", expand_by_default=False):
            b = gui.add_button("Top-down 2-D", icon="map")
            b.on_click(lambda e: self.set_view(e.client, top_down=True))
            b = gui.add_button("Perspective 3-D", icon="box")
            b.on_click(lambda e: self.set_view(e.client, top_down=False))
            gui.add_markdown(legend_markdown())
        with gui.add_folder("Layers", expand_by_default=False):
            self.layer_boxes = {}
            for label, prefix in SceneRenderer.LAYERS.items():
                cb = gui.add_checkbox(label, True)
                cb.on_update(lambda e, p=prefix: self.set_layer(p, bool(e.target.value)))
                self.layer_boxes[label] = cb
        self._plots_folder = gui.add_folder("Plots")
        with self._plots_folder:
            self._plot_box = gui.add_markdown("No run yet.")
        with gui.add_folder("Metrics"):
            self.metrics_md = gui.add_markdown("No run yet.")
        self.refresh()
        self._thread = threading.Thread(target=self._loop, name="playback", daemon=True)
        self._thread.start()

    def _add_job_controls(self) -> None:
        gui = self.gui
        self.planner = gui.add_dropdown("Planner", ("rrt", "lattice"))
        guard_choice(self.planner, self.notify)
        self.plan_btn = gui.add_button("Plan", icon="route")
        self.plan_btn.on_click(lambda e: self.start_job("plan", e.client))
        self.run_btn = gui.add_button("Run closed loop", icon="player-play")
        self.run_btn.on_click(lambda e: self.start_job("run", e.client))
        self.both_btn = gui.add_button("Plan + run")
        self.both_btn.on_click(lambda e: self.start_job("both", e.client))
        self.progress = gui.add_progress_bar(0.0, animated=False)
        self.job_text = gui.add_markdown("Idle.")

    def _add_timeline_controls(self) -> None:
        gui = self.gui
        self.play_btn = gui.add_button("Play", icon="player-play")
        self.play_btn.on_click(lambda _e: self.play())
        self.pause_btn = gui.add_button("Pause", icon="player-pause")
        self.pause_btn.on_click(lambda _e: self.pause())
        self.slider = gui.add_slider("Time [s]", min=0.0, max=1.0, step=0.05,
                                     initial_value=0.0)
        self.slider.on_update(self._on_slider)
        self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
        guard_choice(self.speed, self.notify)

    def refresh(self) -> None:
        """Follow the scenario: its planner is the default choice."""
        gp = self.store.snapshot.world.global_planner
        if gp is not None:
            self.planner.value = gp.planner
        self.plan_btn.disabled = gp is None
        self.both_btn.disabled = False

    def set_view(self, client: Any, top_down: bool) -> None:
        """This tab's camera: straight down on the map with a narrow field of view (a
        near-orthographic 2-D plan, +y up), or the perspective overview."""
        if client is None:
            return
        w = self.store.snapshot.world
        b = np.asarray(w.map.bounds, float)
        c, size = (b[0] + b[1]) / 2, float(max(b[1] - b[0]))
        cam = client.camera
        if top_down:
            fov = 0.35
            h = 1.15 * size / (2 * np.tan(fov / 2))
            cam.fov = fov
            cam.position = (float(c[0]), float(c[1]) - 1e-3 * size, h)
            cam.look_at = (float(c[0]), float(c[1]), 0.0)
        else:
            cam.fov = float(np.radians(50.0))
            cam.position = (float(c[0]) + 0.1 * size, float(c[1] - 0.75 * size), 0.9 * size)
            cam.look_at = (float(c[0]) + 0.1 * size, float(c[1]), 0.0)
        cam.up = (0.0, 0.0, 1.0)

    def set_layer(self, prefix: str, visible: bool) -> None:
        """Show or hide a layer in this tab only (each tab draws its layers itself)."""
        self.renderer.set_layer(prefix, visible)

    # --- jobs (shared) ----------------------------------------------------------------
    @property
    def plan(self) -> Plan | None:
        return self.jobs.plan

    @property
    def kernels(self) -> Any:
        return self.jobs.kernels

    def busy(self) -> bool:
        return self.jobs.busy()

    def start_job(self, kind: str, client: Any = None) -> bool:
        """Start 'plan', 'run', 'both' or 'compare' for every tab; False if one is running."""
        label = choice_value(self.baseline_sel, facade.CHAIR_LABELS["orca"])
        chair = next(c for c in facade.BASELINES if facade.CHAIR_LABELS[c] == label)
        return self.jobs.start(kind, client, planner=choice_value(self.planner, "rrt"),
                               chair=chair)

    def wait(self, timeout: float | None = None) -> None:
        self.jobs.wait(timeout)

    def _publish_plan(self, plan: Plan, version: int) -> None:
        self.jobs.publish_plan(plan, version)

    def _publish_trace(self, trace: Trace, m: dict | None, version: int) -> None:
        self.jobs.publish_trace(trace, m, version)

    # --- what the jobs show in this tab ------------------------------------------------
    def show_job(self, text: str, value: float, animated: bool) -> None:
        self.job_text.content = text
        self.progress.value, self.progress.animated = value, animated

    def show_plan(self, plan: Plan | None) -> None:
        self.renderer.show_plan(plan)
        self.metrics_md.content = metrics_markdown(None, plan)

    def show_trace(self, trace: Trace, m: dict | None) -> None:
        self.pause()
        self.trace, self.metrics = trace, m
        self.renderer.set_trace(trace)
        if self.baseline is not None:
            self.renderer.set_baseline(self.baseline, trace)
        self._reset_timeline()
        self._build_plots(trace)
        self._show_metrics()

    def show_baseline(self, trace: Trace, m: dict | None) -> None:
        """A baseline chair's run: its chair and path beside the MPC's, both metric
        columns, one timeline for both."""
        self.pause()
        self.renderer.set_baseline(trace, self.trace)
        self.baseline, self.baseline_metrics = trace, m  # after: drawn once it is set
        self._reset_timeline()
        self._show_metrics()

    def _t_end(self) -> float:
        ends = [float(tr.t[-1]) for tr in (self.trace, self.baseline)
                if tr is not None and len(tr.t)]
        return max(ends, default=0.0)

    def _reset_timeline(self) -> None:
        self._own_update = True
        try:
            self.slider.max = max(self._t_end(), 0.05)
            self.slider.value = 0.0
        finally:
            self._own_update = False
        self.t = 0.0
        with self._atomic():
            self.renderer.show_time(0.0)

    def _show_metrics(self) -> None:
        events = tuple(self.trace.events) if self.trace is not None else ()
        compare = None
        if self.baseline is not None:
            compare = (facade.chair_label(self.trace.chair if self.trace else "mpc"),
                       facade.chair_label(self.baseline.chair), self.baseline_metrics)
        self.metrics_md.content = metrics_markdown(self.metrics, self.plan, events, compare)

    def forget_run(self) -> None:
        """Drop the run: no trace, an empty timeline, no plots, no run metrics."""
        self.pause()
        self.trace, self.metrics = None, None
        self.baseline, self.baseline_metrics = None, None
        self.renderer.set_trace(None)
        self.renderer.set_baseline(None)
        self.t = 0.0
        self._own_update = True
        try:
            self.slider.value = 0.0
            self.slider.max = 1.0
        finally:
            self._own_update = False
        for p in self._plots:
            p.remove()
        self._plots, self._plot_specs, self._plot_step = [], [], -1
        self._plot_box.content = "No run yet."
        self.metrics_md.content = metrics_markdown(None, self.plan)

    # --- plots ---------------------------------------------------------------------
    def _build_plots(self, trace: Trace) -> None:
        import viser.uplot as up

        for p in self._plots:
            p.remove()
        self._plots = []
        w = self.store.snapshot.world
        t = np.asarray(trace.t, float)
        ones = np.ones_like(t)
        specs = [("speed v [m/s]", np.asarray(trace.speed, float), [w.mpc.v_max]),
                 # what a_max bounds: P's command acceleration (larger axis), issue 14
                 ("P acceleration, larger axis [m/s^2]", np.asarray(trace.accel_p_cmd, float),
                  [w.mpc.a_max, -w.mpc.a_max]),
                 ("angular speed w [rad/s]", np.asarray(trace.omega, float),
                  [w.robot.vehicle.w_max, -w.robot.vehicle.w_max])]
        self._plot_specs = []
        self._plot_box.content = ""
        with self._plots_folder:
            for title, y, limits in specs:
                y = np.nan_to_num(y)
                series = [up.Series(label="t [s]"), up.Series(label=title, stroke="#1f77b4",
                                                              width=1.5)]
                data = [t, y]
                for lim in limits:
                    series.append(up.Series(label="limit", stroke="#d62728", dash=[6, 4],
                                            width=1))
                    data.append(lim * ones)
                series.append(up.Series(label="now", stroke="#000000", width=0,
                                        points={"show": True, "size": 9, "fill": "#000000"}))
                data.append(np.full_like(t, np.nan))
                # An explicit y range: uPlot's auto range breaks on the NaN of "now".
                lo = min(float(y.min(initial=0.0)), *limits, 0.0)
                hi = max(float(y.max(initial=0.0)), *limits, 0.0)
                pad = 0.1 * max(hi - lo, 1e-3)
                scales = {"x": {"time": False},
                          "y": {"auto": False, "range": [lo - pad, hi + pad]}}
                h = self.gui.add_uplot(tuple(data), tuple(series), title=title,
                                              scales=scales, aspect=2.0)
                self._plots.append(h)
                self._plot_specs.append((data, y))
        self._update_plot_cursor(0)

    def _update_plot_cursor(self, k: int) -> None:
        self._plot_step = k
        for h, (data, y) in zip(self._plots, self._plot_specs, strict=True):
            now = np.full_like(y, np.nan)
            if 0 <= k < len(y):
                now[k] = y[k]
            h.data = (*data[:-1], now)

    # --- timeline ------------------------------------------------------------------
    def play(self) -> None:
        if self.trace is None and self.baseline is None:
            return
        if self.t >= self._t_end():
            self.t = 0.0
        self.playing = True

    def pause(self) -> None:
        self.playing = False

    def _speed(self) -> float:
        return float(str(choice_value(self.speed, "1x")).rstrip("x"))

    def _on_slider(self, event: Any) -> None:
        if self._own_update or event.client is None:
            return  # our own timeline update
        self.playing = False
        self.seek(float(self.slider.value))

    def seek(self, t: float) -> int:
        """Show time t (user scrub or tests); returns the step shown."""
        self.t = t
        with self._atomic():
            k = self.renderer.show_time(t)
            self._update_plot_cursor(k)
            if self._t_end() > 0 and abs(float(self.slider.value) - t) > 1e-6:
                self._own_update = True
                try:
                    self.slider.value = min(round(t, 2), float(self.slider.max))
                finally:
                    self._own_update = False
        return k

    def tick(self) -> None:
        """One playback frame: advance, show, move the slider."""
        t_end = self._t_end()
        if t_end <= 0.0:
            self.playing = False
            return
        t0 = time.perf_counter()
        self.t = min(self.t + self._speed() / FPS, t_end)
        with self._atomic():  # one flush per frame: scene, slider and plots
            k = self.renderer.show_time(self.t)
            self._own_update = True
            try:
                self.slider.value = round(self.t, 2)
            finally:
                self._own_update = False
            self._frame += 1
            if self._frame % PLOT_EVERY == 0 and k != self._plot_step:
                self._update_plot_cursor(k)
        if self.t >= t_end:
            self.playing = False
        self.frame_ms.append(1e3 * (time.perf_counter() - t0))
        del self.frame_ms[:-1000]

    def _loop(self) -> None:
        period = 1.0 / FPS
        nxt = time.perf_counter()
        while not self._stop.is_set():
            if self.playing:
                try:
                    self.tick()
                except Exception:
                    traceback.print_exc()
                    self.playing = False
            nxt += period
            delay = nxt - time.perf_counter()
            if delay < 0:
                nxt = time.perf_counter()
                delay = 0.0
            self._stop.wait(delay)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

