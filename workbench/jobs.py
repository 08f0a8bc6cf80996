"""Plan and closed-loop jobs of the shared scenario: one at a time, results for every tab.

A job runs in a worker thread and reports through every view's progress bar and job
text (:class:`workbench.playback.Playback` of each browser tab). Its results (plan,
trace, metrics) replace the shown ones only if the scenario has not changed meanwhile
(version check); a new plan drops the old run, a scenario change drops both. A
"compare" job runs the MPC (unless its run is there) and a baseline chair
(``sim.chair``: ORCA, social force, straight line) through the same closed loop, on
the same plan, and publishes both. Phases
without a fraction (the planner's set-up, numba compiling) show a striped bar and
their seconds; a thread refreshes the text every ``REFRESH_S`` while a job runs.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

from hawheel_core.trace import Plan, Trace
from workbench import facade
from workbench.kernels import FIRST_RUN, CompileWatch
from workbench.store import ScenarioStore

REFRESH_S = 0.25  # longest time the job text goes without an update while a job runs
Notify = Callable[[Any, str, str], None]


class Jobs:
    def __init__(self, store: ScenarioStore, notify: Notify,
                 iterations: int | None = None) -> None:
        self.store, self.notify, self.iterations = store, notify, iterations
        self.plan: Plan | None = None
        self.trace: Trace | None = None
        self.metrics: dict | None = None
        self.baseline: Trace | None = None  # a compared baseline chair's run
        self.baseline_metrics: dict | None = None
        # each view has show_plan / show_trace / show_baseline / forget_run / show_job
        self.views: list[Any] = []
        self._views_lock = threading.Lock()
        self._job: threading.Thread | None = None
        self._job_lock = threading.Lock()
        self._text_lock = threading.Lock()
        self.text, self.bar = "Idle.", (0.0, False)  # what every view shows
        self._status: str | None = None  # a phase without a fraction
        self._status_detail = ""
        self._status_t0 = 0.0
        self._shown_at = 0.0
        self._progress: tuple[float, str] | None = None
        self._job_t0 = 0.0
        self.progress_log: list[tuple[float, float]] = []  # (perf_counter, fraction)
        self.kernels = CompileWatch(self._on_compile).install()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._refresh_loop, name="job-text",
                                        daemon=True)
        self._thread.start()

    # --- views ------------------------------------------------------------------------
    def add_view(self, view: Any) -> None:
        with self._views_lock:
            self.views.append(view)
        view.show_job(self.text, *self.bar)
        if self.plan is not None:
            view.show_plan(self.plan)
        if self.trace is not None:
            view.show_trace(self.trace, self.metrics)
        if self.baseline is not None:
            view.show_baseline(self.baseline, self.baseline_metrics)

    def remove_view(self, view: Any) -> None:
        with self._views_lock:
            if view in self.views:
                self.views.remove(view)

    def _each(self) -> list[Any]:
        with self._views_lock:
            return list(self.views)

    def _show(self, text: str | None = None, value: float | None = None,
              animated: bool | None = None) -> None:
        if text is not None:
            self.text = text
        v, a = self.bar
        self.bar = (v if value is None else value, a if animated is None else animated)
        for view in self._each():
            view.show_job(self.text, *self.bar)

    # --- results ----------------------------------------------------------------------
    def clear(self) -> None:
        """The scenario changed: no plan, no run."""
        self.plan, self.trace, self.metrics = None, None, None
        self.baseline, self.baseline_metrics = None, None
        for view in self._each():
            view.forget_run()
            view.show_plan(None)

    def publish_plan(self, plan: Plan, version: int) -> None:
        if self.store.snapshot.version != version:
            return  # the scenario changed meanwhile: the plan is stale
        self.trace, self.metrics = None, None  # the old runs followed the old plan
        self.baseline, self.baseline_metrics = None, None
        self.plan = plan
        for view in self._each():
            view.forget_run()
            view.show_plan(plan)

    def publish_trace(self, trace: Trace, m: dict | None, version: int) -> None:
        if self.store.snapshot.version != version:
            return
        self.trace, self.metrics = trace, m
        for view in self._each():
            view.show_trace(trace, m)

    def publish_baseline(self, trace: Trace, m: dict | None, version: int) -> None:
        """A baseline chair's run on the shown plan, played next to the MPC's."""
        if self.store.snapshot.version != version:
            return
        self.baseline, self.baseline_metrics = trace, m
        for view in self._each():
            view.show_baseline(trace, m)

    # --- jobs -------------------------------------------------------------------------
    def busy(self) -> bool:
        return self._job is not None and self._job.is_alive()

    def start(self, kind: str, client: Any = None, planner: str | None = None,
              chair: str = "orca") -> bool:
        """Start 'plan', 'run', 'both' or 'compare' (the MPC and the baseline ``chair``)
        in the background; False if one is running."""
        with self._job_lock:
            if self.busy():
                self.notify(client, "Busy", "A plan or run is in progress.")
                return False
            self._job = threading.Thread(target=self._job_main,
                                         args=(kind, client, planner, chair),
                                         name=f"job-{kind}", daemon=True)
            self._job.start()
            return True

    def wait(self, timeout: float | None = None) -> None:
        j = self._job
        if j is not None:
            j.join(timeout)

    def _job_main(self, kind: str, client: Any, planner: str | None,
                  chair: str = "orca") -> None:
        self._job_t0, self._progress = time.perf_counter(), None
        self.progress_log = [(self._job_t0, 0.0)]
        snap = self.store.snapshot
        world = snap.world
        plan = self.plan
        try:
            if kind == "plan" and world.global_planner is None:
                raise RuntimeError("the scenario has no global planner: set a goal region first")
            if kind in ("plan", "both") and world.global_planner is not None:
                try:
                    plan = self._do_plan(world, snap.version, planner)
                except Exception as exc:
                    if kind == "plan":
                        raise
                    # Plan + run: fall back to the scenario's goals for the MPC.
                    self.notify(client, "plan failed, running on the goals",
                                facade.describe_error(exc))
                    plan = None
            if kind in ("run", "both"):
                self._do_run(world, plan, snap.version)
            if kind == "compare":
                self._do_compare(world, plan, snap.version, chair)
            self._end_status()
            self._show(value=100.0)
        except Exception as exc:
            self._end_status()
            self.say(f"**{kind} failed:** {facade.describe_error(exc)}")
            self.notify(client, f"{kind} failed", facade.describe_error(exc))
            traceback.print_exc()

    def _do_plan(self, world: Any, version: int, planner: str | None) -> Plan:
        if not facade.planner_ready(world):
            self.say("Building the primitive database first (once; this can "
                     "take minutes, see the server's terminal)...")
        else:  # the planner's set-up reports no fraction: say so, with the seconds
            self.set_status("planning", "setting up the search, ")
        t0 = time.perf_counter()
        plan = facade.plan(world, planner=planner, iterations=self.iterations,
                           progress=self.set_progress, status=self.set_status)
        self.set_status("planning", "drawing the plan, ")   # the refresher keeps ticking
        self.publish_plan(plan, version)
        self._end_status()
        self.say(f"Planned in {time.perf_counter() - t0:.1f} s (found: {plan.found}).")
        return plan

    def _closed_loop(self, world: Any, plan: Plan | None, chair: str | None,
                     label: str) -> tuple[Trace, dict]:
        self.set_progress(0.0, label)
        trace = facade.run(world, plan if plan is not None and plan.found else None,
                           progress=lambda f, _t: self.set_progress(f, label), chair=chair)
        try:
            m = facade.metrics(trace, world)
        except Exception as exc:  # metrics are optional for playback
            m = {"metrics error": str(exc)}
        self._end_status()
        return trace, m

    def _do_run(self, world: Any, plan: Plan | None, version: int,
                chair: str | None = None) -> Trace:
        trace, m = self._closed_loop(world, plan, chair, "closed loop")
        self.publish_trace(trace, m, version)
        self.say(f"Run done: {len(trace.t)} steps, reached {trace.reached}.")
        return trace

    def _do_compare(self, world: Any, plan: Plan | None, version: int, chair: str) -> None:
        """The MPC's run (kept if shown) and the baseline ``chair``'s on the same plan."""
        if self.trace is None or self.trace.chair != "mpc":
            self._do_run(world, plan, version, chair="mpc")
        trace, m = self._closed_loop(world, plan, chair, f"{facade.chair_label(chair)} run")
        self.publish_baseline(trace, m, version)
        self.say(f"Compared: MPC {len(self.trace.t) if self.trace else 0} steps, "
                 f"{facade.chair_label(chair)} {len(trace.t)} steps "
                 f"(reached: {trace.reached}).")

    # --- progress text ----------------------------------------------------------------------
    def set_progress(self, frac: float, text: str) -> None:
        if self._status is not None:
            if frac <= 0.0:
                return  # a 0 % report does not hide what the job is doing
            self._status = None
        self.progress_log.append((time.perf_counter(), float(frac)))
        del self.progress_log[:-10000]
        self._progress = (float(frac), text)
        self._show(value=100.0 * frac, animated=False)
        self._show_progress()

    def _show_progress(self) -> None:
        with self._text_lock:
            shown = self._progress
            if shown is None:
                return
            frac, text = shown
            self._shown_at = now = time.perf_counter()
            self._show(f"{text}: {100 * frac:.0f} % ({now - self._job_t0:.1f} s)")

    def say(self, text: str) -> None:
        """A job's own words (done, failed, ...): the refresher stops overwriting them."""
        with self._text_lock:
            self._status, self._progress = None, None
            self._show(text)

    def set_status(self, text: str, detail: str = "") -> None:
        """A phase without a fraction (preparing, compiling): the text, ``detail``, its
        seconds and a striped bar."""
        if text != self._status:
            self._status, self._status_t0 = text, time.perf_counter()
        self._status_detail = detail
        self._show(value=100.0, animated=True)
        self._show_status()

    def _show_status(self) -> None:
        with self._text_lock:
            text = self._status
            if text is None:
                return
            self._shown_at = time.perf_counter()
            self._show(f"{text}: {self._status_detail}{self._shown_at - self._status_t0:.1f} s")

    def _end_status(self) -> None:
        self._status, self._progress = None, None
        self._show(animated=False)

    def _on_compile(self, area: str, name: str) -> None:
        """numba started compiling a kernel (any thread): say so while a job runs."""
        if self.busy():
            self.set_status(f"compiling {area} ({FIRST_RUN})",
                            f"{self.kernels.count} compiled so far, ")

    def _refresh_loop(self) -> None:
        while not self._stop.wait(REFRESH_S / 2):
            if self.busy() and time.perf_counter() - self._shown_at >= REFRESH_S:
                if self._status is not None:
                    self._show_status()
                elif self._progress is not None:
                    self._show_progress()

    def stop(self) -> None:
        self.kernels.uninstall()
        self._stop.set()
        self._thread.join(timeout=2.0)
