"""Workbench responsiveness in headless Chromium (software WebGL).

Measures, in one process (the server) driving Debian Chromium through Playwright:

- ``http_up_s``: from loading the default scenario to the first HTTP 200 of the app;
- ``first_render_s``: from ``page.goto`` to the end of the first screenshot showing the
  chair (the last asset to arrive) after viser faded the canvas in
  (``canvas_shown_s``: canvas shown + two animation frames); median of a few loads;
- ``tree_visible_s``: from ``SceneRenderer.show_plan`` with a 20,000-segment tree to the
  end of the first screenshot that shows the tree's colour over the floor; median of a
  few trees (an upper bound: ``tree_not_yet_s`` is the end of the last screenshot
  without it, ``screenshot_s`` the cost of one screenshot);
- ``frame_ms``: server-side cost of one playback tick (``Playback.tick``: chair, 20
  pedestrians with boxes, lidar rays and hits, MPC horizon, slider, plot cursor) with
  the browser connected; median over 300 ticks (p90 too).

- ``fresh_first_plan_s``: a fresh machine's ``hawheel-workbench`` start: a new Python
  process with empty caches (``HAWHEEL_CACHE`` and ``NUMBA_CACHE_DIR`` set to new
  temporary folders: the kernels compile) builds
  the app on the default scenario as ``hawheel-workbench`` does (plan and run at once)
  until the first plan is shown (``fresh_playing_s``: until the closed loop is ready
  to play); ``warm_first_plan_s`` the same with that cache filled (a second start).
  The phases of the first plan (database, swept cells, planner) are timed in another
  fresh process through ``hawheel_core.api`` (``fresh_phases``). ``--fresh-only`` runs
  this part alone (no browser needed). Each start also reports its CPU time and what
  numba compiled (``workbench.kernels.CompileWatch``: functions, seconds of outermost
  compilations, the part before the plan was shown), ``fresh_phases`` the compile time
  inside the plan (``plan_compile_s``) and the MPC controller setup
  (``mpc_setup_s``, ``mpc_compile_s``); ``fresh_max_poll_gap_s`` is the longest wait of
  a Python thread polling every 50 ms meanwhile (does the GIL let the server's thread
  answer the page while the kernels compile?).

``--warm-ab``: the MPC kernels compiled in a background thread during the first plan
against after it, twice each, empty ``NUMBA_CACHE_DIR`` (the workbench does not do it:
numba compiles under one global lock and mostly holds the GIL).

- ``plan_to_drawn_s``: Plan clicked in the page (RRT*, ``--iterations``) to the tree's
  colour in the page's screenshot (``plan_seconds``: the planner's own time);
  ``run_to_playing_s``: Run clicked to the first playback tick after Play is clicked
  once the trace is there; ``progress_gap_*_s``: the longest time the page's job text
  went unchanged from the click to the job's end, timed in the page (a
  MutationObserver; ``progress_poll_gap_*_s`` the same seen by Playwright's polls of
  the DOM every ~30 ms, ``progress_sent_gap_*_s`` between the server's updates of
  that page's text and bar); ``core_report_gap_*_s``: the longest interval between
  the core's fraction reports (phases without a fraction report none).

Targets: first render <= 5 s, tree visible <= 4 s, frame <= 2 ms, progress gap <= 0.5 s.
Last line: one JSON object.  Usage: ``python benchmarks/workbench.py [--repeats 3]
[--fresh-only]``.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hawheel_core.trace import Plan, Trace  # noqa: E402
from workbench import facade  # noqa: E402
from workbench.make_mesh import chair_pixel_count  # noqa: E402
from workbench.render import TREE_RGB  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-dev-shm-usage", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
SHOWN_JS = ("() => { const c = document.querySelector('canvas');"
            " return c && parseFloat(getComputedStyle(c).opacity) >= 1; }")
TWO_FRAMES_JS = ("() => new Promise(r => requestAnimationFrame(() =>"
                 " requestAnimationFrame(() => r(true))))")


def synthetic_tree(n: int, bounds: np.ndarray, seed: int) -> Plan:
    rng = np.random.default_rng(seed)
    a = rng.uniform(bounds[0] + 0.5, bounds[1] - 0.5, (n, 2))
    ang = rng.uniform(0, 2 * np.pi, n)
    b = a + 0.8 * np.column_stack([np.cos(ang), np.sin(ang)])
    xy = np.linspace(bounds[0] + 1, bounds[1] - 1, 40)
    samples = np.column_stack([np.arange(40.0), xy, np.zeros(40), np.full(40, 0.5)])
    return Plan(found=True, path=samples[:, 1:5], samples=samples,
                waypoints=np.column_stack([xy[::8], np.full(5, np.nan)]), cost=1.0,
                crowd_cost=0.0, duration_s=40.0, tree_segments=np.stack([a, b], axis=1),
                iterations=n, tree_nodes=n)


def synthetic_trace(K: int, J: int, beams: int, N: int, bounds: np.ndarray) -> Trace:
    """A recorded run with J walking pedestrians and two lidar units of ``beams`` rays."""
    rng = np.random.default_rng(0)
    t = 0.2 * np.arange(K)
    c = (bounds[0] + bounds[1]) / 2
    pose = np.column_stack([c[0] + 5 * np.cos(t / 10), c[1] + 5 * np.sin(t / 10), t / 10 + 1.57])
    p0 = rng.uniform(bounds[0] + 1, bounds[1] - 1, (J, 2))
    v = rng.normal(0, 0.5, (J, 2))
    ped_pos = p0[None] + t[:, None, None] * v[None]
    ped_vel = np.broadcast_to(v, (K, J, 2)).copy()
    pred = pose[:, None, :2] + np.linspace(0, 3, N + 1)[None, :, None] * np.array([0.5, 0.5])
    origin = np.stack([pose[:, :2] + 0.4, pose[:, :2] - 0.4], axis=1)
    ang = np.linspace(-2.35, 2.35, beams)
    r = rng.uniform(1, 8, (K, 2, beams, 1))
    hits = origin[:, :, None, :] + r * np.stack([np.cos(ang), np.sin(ang)], -1)[None, None]
    z = np.zeros(K)
    return Trace(t=t, pose=pose, speed=0.5 + z, omega=z, accel=z, u=np.zeros((K, 2)),
                 predicted=pred, ped_ids=tuple(f"p{j}" for j in range(J)), ped_pos=ped_pos,
                 ped_vel=ped_vel, waypoint_index=z.astype(int), status=z.astype(np.int8),
                 solve_ms=z, waypoints=np.zeros((1, 3)), lidar_origin=origin,
                 lidar_hits=hits.astype(np.float32))


ROOT = Path(__file__).resolve().parent.parent
# Run in a new process: the app as hawheel-workbench builds it, timed from the start.
START_JS = r"""
import time
t0 = time.perf_counter()
import json, sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import viser
from workbench import facade
from workbench.app import Workbench
from workbench.kernels import CompileWatch
watch = CompileWatch().install()
sc = facade.load(facade.DEFAULT_SCENARIO)
server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
ready = facade.planner_ready(facade.to_world(sc, facade.DEFAULT_SCENARIO.parent))
app = Workbench(server, sc, facade.DEFAULT_SCENARIO)
t_app = time.perf_counter() - t0
pb = app.playback
t_plan = t_play = None
c_plan = n_plan = None
texts = []
gap, last = 0.0, time.perf_counter()
while time.perf_counter() - t0 < 900:
    now = time.perf_counter()
    gap, last = max(gap, now - last), now
    if not texts or texts[-1] != pb.job_text.content:
        texts.append(pb.job_text.content)
    if t_plan is None and pb.plan is not None:
        t_plan = time.perf_counter() - t0
        c_plan, n_plan = watch.seconds, watch.count
    if pb.trace is not None or "failed" in pb.job_text.content:
        t_play = time.perf_counter() - t0
        break
    time.sleep(0.05)
print(json.dumps({"app_s": t_app, "first_plan_s": t_plan, "playing_s": t_play,
                  "planner_ready": ready, "job": pb.job_text.content,
                  "plan_seconds": getattr(pb.plan, "seconds", None),
                  "cpu_s": time.process_time(), "compile_s": watch.seconds,
                  "compiled": watch.count, "compile_by_plan_s": c_plan,
                  "compiled_by_plan": n_plan, "texts": texts[:40], "max_poll_gap_s": gap}))
app.stop()
server.stop()
"""
PHASES_JS = r"""
import time
t0 = time.perf_counter()
import json, sys
sys.path.insert(0, sys.argv[1])
from workbench.kernels import CompileWatch
watch = CompileWatch().install()
from hawheel_core import api
from hawheel_core.maps import build_layered_map
from workbench import facade
w = facade.to_world(facade.load(facade.DEFAULT_SCENARIO), facade.DEFAULT_SCENARIO.parent)
t1 = time.perf_counter()
db = api.planner_database(w.global_planner.database)
t2 = time.perf_counter()
layers = build_layered_map(w)
t3 = time.perf_counter()
c3 = time.process_time()
api._swept_for(db, layers.resolution, w.robot.vehicle)
t4 = time.perf_counter()
c4 = time.process_time()
k4 = watch.seconds
p = facade.plan(w)
t5 = time.perf_counter()
k5, n5 = watch.seconds, watch.count
c5 = time.process_time()
t6 = time.perf_counter()
from hawheel_core import sim
from hawheel_core.mpc import controller
ctl = controller.make_controller(w.mpc, w.robot.vehicle, sim.waypoints_of(w, p))
t7 = time.perf_counter()
print(json.dumps({"plan_compile_s": k5 - k4, "compile_before_plan_s": k4,
                  "compiled_by_plan": n5,
                  "mpc_setup_s": t7 - t6, "mpc_setup_cpu_s": time.process_time() - c5,
                  "mpc_compile_s": watch.seconds - k5, "compiled": watch.count,
                  "import_load_s": t1 - t0, "database_s": t2 - t1, "layers_s": t3 - t2,
                  "swept_cells_s": t4 - t3, "swept_cells_cpu_s": c4 - c3, "plan_s": t5 - t4,
                  "plan_cpu_s": c5 - c4, "found": bool(p.found),
                  "cpu_s": time.process_time()}))
"""

# A/B: the MPC kernels compiled in a background thread while the first plan runs
# ("bg") against after it ("seq"); empty NUMBA_CACHE_DIR, HAWHEEL_CACHE as given.
WARM_AB_JS = r"""
import threading, time, sys, json
t0 = time.perf_counter()
sys.path.insert(0, sys.argv[1])
mode = sys.argv[2]
import numpy as np
from workbench import facade
w = facade.to_world(facade.load(facade.DEFAULT_SCENARIO), facade.DEFAULT_SCENARIO.parent)
res = {}
def mpc():
    from hawheel_core.mpc import controller
    controller.make_controller(w.mpc, w.robot.vehicle, np.array([[1.0, 1, 0], [5, 5, 0]]))
    res["mpc_ready_s"] = time.perf_counter() - t0
th = threading.Thread(target=mpc)
if mode == "bg":
    th.start()
p = facade.plan(w)
res["plan_s"] = time.perf_counter() - t0
if mode == "seq":
    th.start()
th.join()
res.update(both_s=time.perf_counter() - t0, cpu_s=time.process_time(), cost=p.cost)
print(json.dumps(res))
"""


def warm_ab() -> dict:
    """Does compiling the MPC kernels in a background thread during the first plan help?"""
    out: dict = {"load_avg_start": round(os.getloadavg()[0], 2)}
    for mode in ("seq", "bg", "seq", "bg"):
        with tempfile.TemporaryDirectory() as nb:
            env = dict(os.environ, NUMBA_CACHE_DIR=nb)
            r = subprocess.run([sys.executable, "-c", WARM_AB_JS, str(ROOT), mode], env=env,
                               cwd=ROOT, capture_output=True, text=True, timeout=1200,
                               check=True)
        d = json.loads(r.stdout.strip().splitlines()[-1])
        print(f"MPC warm {mode}: plan {d['plan_s']:.1f} s, MPC ready {d['mpc_ready_s']:.1f} s, "
              f"both {d['both_s']:.1f} s, CPU {d['cpu_s']:.1f} s", flush=True)
        for k, v in d.items():
            out.setdefault(f"{mode}_{k}", []).append(round(v, 2))
    out["load_avg_end"] = round(os.getloadavg()[0], 2)
    return out


def _fresh(code: str, cache: str, numba_cache: str) -> dict:
    env = dict(os.environ, HAWHEEL_CACHE=cache, NUMBA_CACHE_DIR=numba_cache)
    out = subprocess.run([sys.executable, "-c", code, str(ROOT)], env=env, cwd=ROOT,
                         capture_output=True, text=True, timeout=1200, check=True)
    return json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1])


def _f(d: dict, key: str) -> float:
    v = d.get(key)
    return round(float(v), 2) if isinstance(v, int | float) else float("nan")


def fresh_start() -> dict:
    """Time-to-first-plan of a fresh and of a warm workbench start (see the docstring)."""
    out: dict = {"load_avg_start": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as nb:
        cold = _fresh(START_JS, cache, nb)
        files = sorted(p.name for p in Path(cache).iterdir())
        mb = sum(p.stat().st_size for p in Path(cache).iterdir()) / 1e6
        nb_files = sum(1 for _ in Path(nb).rglob("*.nbc"))
        warm = _fresh(START_JS, cache, nb)
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as nb:
        phases = _fresh(PHASES_JS, cache, nb)
    for name, r in (("fresh start (empty HAWHEEL_CACHE and NUMBA_CACHE_DIR)", cold),
                    ("warm start (same caches)", warm)):
        print(f"{name}, planner ready {r['planner_ready']}: app built {r['app_s']:.2f} s, "
              f"first plan shown {_f(r, 'first_plan_s')} s, playing {_f(r, 'playing_s')} s, "
              f"CPU {r['cpu_s']:.1f} s; numba compiled {r['compiled']} functions in "
              f"{r['compile_s']:.1f} s ({r['compiled_by_plan']} / "
              f"{_f(r, 'compile_by_plan_s')} s before the plan was shown); longest gap of a "
              f"50 ms polling thread {r['max_poll_gap_s']:.2f} s; {r['job']}",
              flush=True)
    print("  job texts shown (fresh): " + " | ".join(cold["texts"]), flush=True)
    print(f"  caches after the fresh start: {mb:.1f} MB ({', '.join(files)}), "
          f"{nb_files} numba cache files", flush=True)
    print("fresh first plan through the api: " + ", ".join(
        f"{k} {v:.2f}" for k, v in phases.items() if isinstance(v, float)), flush=True)
    out.update(fresh_first_plan_s=_f(cold, "first_plan_s"),
               fresh_playing_s=_f(cold, "playing_s"), fresh_cpu_s=_f(cold, "cpu_s"),
               fresh_compile_s=_f(cold, "compile_s"), fresh_compiled=cold["compiled"],
               fresh_max_poll_gap_s=_f(cold, "max_poll_gap_s"),
               warm_first_plan_s=_f(warm, "first_plan_s"),
               warm_playing_s=_f(warm, "playing_s"), warm_cpu_s=_f(warm, "cpu_s"),
               warm_compile_s=_f(warm, "compile_s"), warm_compiled=warm["compiled"],
               fresh_cache_mb=round(mb, 1),
               fresh_phases={k: round(v, 2) if isinstance(v, float) else v
                             for k, v in phases.items()},
               load_avg_end=round(os.getloadavg()[0], 2))
    return out


def view_pixels(page) -> np.ndarray:
    """The 3D view left of the GUI panel, below the software-WebGL toast (a page clip
    avoids Playwright's element-stability wait)."""
    from PIL import Image

    png = page.screenshot(clip={"x": 0, "y": 160, "width": 870, "height": 640},
                          animations="disabled", timeout=60_000)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int32)


def tree_pixels(page) -> int:
    img = view_pixels(page)
    return int(np.sum(np.all(np.abs(img - np.array(TREE_RGB)) < 28, axis=2)))


JOB_TEXT_JS = r"""() => {
  const t = document.body.innerText.split("\n").map(s => s.trim());
  return t.find(s => /^(planning|compiling|preparing|closed loop|Planned|Run done|Building|\*\*)/
                .test(s)) || "";
}"""


# In the page: a MutationObserver notes (performance.now(), text) at each change of
# the job text, so the page's own update times are measured, not Playwright's polls.
WATCH_JS = r"""() => {
  const text = () => { const t = document.body.innerText.split("\n").map(s => s.trim());
    return t.find(s => /^(planning|compiling|preparing|closed loop|Planned|Run done|Building|\*\*)/
                  .test(s)) || ""; };
  window.__jobLog = [[performance.now(), text()]];
  if (window.__jobObs) window.__jobObs.disconnect();
  window.__jobObs = new MutationObserver(() => {
    const s = text(), log = window.__jobLog;
    if (s !== log[log.length - 1][1]) log.push([performance.now(), s]);
  });
  window.__jobObs.observe(document.body, {subtree: true, childList: true,
                                          characterData: true});
  return performance.now();
}"""
END_JS = "() => [performance.now(), window.__jobLog]"


def _page_gap(page, t_start: float) -> float:
    """Longest time [s] the page's job text stayed unchanged from ``t_start`` (page
    clock, ms) to now."""
    now, log = page.evaluate(END_JS)
    ts = [t_start] + [t for t, _ in log if t >= t_start] + [now]
    return float(np.max(np.diff(ts))) / 1e3


def job_timings(page, app, bounds: np.ndarray) -> dict:
    """Plan and Run clicked in the page: Plan to the tree drawn in the page, Run to
    playing, and the longest time the page's job text went unchanged while a job ran."""
    pb = app.playback

    def follow(done, limit: float) -> tuple[float, float, list[str]]:
        ts = time.perf_counter()
        last_text, last_change, gap, texts = page.evaluate(JOB_TEXT_JS), ts, 0.0, []
        while not done():
            now = time.perf_counter()
            text = page.evaluate(JOB_TEXT_JS)
            if text != last_text:
                gap, last_change, last_text = max(gap, now - last_change), now, text
                texts.append(text)
            if now - ts > limit:
                break
            time.sleep(0.03)
        return time.perf_counter() - ts, gap, texts

    sent: list[float] = []  # when the server sent this view a job text / bar update
    show_job = pb.show_job

    def logged_show_job(*a):
        sent.append(time.perf_counter())
        show_job(*a)

    pb.show_job = logged_show_job  # Jobs calls it on the view instance
    page.get_by_role("tab", name="Play").click()
    app.playback.renderer.show_plan(None)
    time.sleep(1.0)
    base = tree_pixels(page)
    t_page = page.evaluate(WATCH_JS)
    sent.clear()
    t_click = time.perf_counter()
    page.get_by_role("button", name="Plan", exact=True).click()
    t_job, gap_plan, texts = follow(lambda: not pb.busy() and pb.plan is not None, 600)
    page_gap_plan = _page_gap(page, t_page)
    sent_gap_plan = float(np.max(np.diff([t_click, *sent, time.perf_counter()])))
    ts = time.perf_counter()
    while tree_pixels(page) < base + 2_000 and time.perf_counter() - ts < 60:
        pass
    plan_drawn = t_job + (time.perf_counter() - ts)
    core_plan_gap = float(np.max(np.diff([t for t, _ in pb.jobs.progress_log]), initial=0.0))
    t_page = page.evaluate(WATCH_JS)
    sent.clear()
    t_click = time.perf_counter()
    page.get_by_role("button", name="Run closed loop").click()
    t_run, gap_run, texts_run = follow(lambda: not pb.busy() and pb.trace is not None, 600)
    page_gap_run = _page_gap(page, t_page)
    sent_gap_run = float(np.max(np.diff([t_click, *sent, time.perf_counter()])))
    pb.show_job = show_job
    ts = time.perf_counter()
    page.get_by_role("button", name="Play", exact=True).click()
    while pb.t <= 0.0 and time.perf_counter() - ts < 30:
        time.sleep(0.01)
    playing = t_run + (time.perf_counter() - ts)
    pb.pause()
    core_run_gap = float(np.max(np.diff([t for t, _ in pb.jobs.progress_log]), initial=0.0))
    print(f"Plan to drawn: {plan_drawn:.2f} s (planner {pb.plan.seconds:.2f} s); longest "
          f"time without a progress update: sent by the server {sent_gap_plan:.2f} s, "
          f"in the page {page_gap_plan:.2f} s (Playwright's polls {gap_plan:.2f} s), "
          f"between the core's fraction reports {core_plan_gap:.2f} s", flush=True)
    print(f"Run to playing: {playing:.2f} s; longest time without a progress update: sent "
          f"{sent_gap_run:.2f} s, in the page {page_gap_run:.2f} s (polls {gap_run:.2f} s), "
          f"core reports {core_run_gap:.2f} s", flush=True)
    return {"plan_to_drawn_s": round(plan_drawn, 3), "plan_seconds": round(pb.plan.seconds, 3),
            "run_to_playing_s": round(playing, 3),
            "progress_gap_plan_s": round(page_gap_plan, 3),
            "progress_gap_run_s": round(page_gap_run, 3),
            "progress_sent_gap_plan_s": round(sent_gap_plan, 3),
            "progress_sent_gap_run_s": round(sent_gap_run, 3),
            "progress_poll_gap_plan_s": round(gap_plan, 3),
            "progress_poll_gap_run_s": round(gap_run, 3),
            "core_report_gap_plan_s": round(core_plan_gap, 3),
            "core_report_gap_run_s": round(core_run_gap, 3),
            "plan_texts": texts[:8], "run_texts": texts_run[:8]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--fresh-only", action="store_true",
                    help="only the fresh-machine time-to-first-plan (no browser)")
    ap.add_argument("--warm-ab", action="store_true",
                    help="only the A/B of compiling the MPC kernels in a background thread")
    ap.add_argument("--skip-fresh", action="store_true",
                    help="skip the fresh-machine start (two fresh processes compiling)")
    ap.add_argument("--iterations", type=int, default=3000,
                    help="RRT* iterations of the Plan clicked in the page (default 3000)")
    args = ap.parse_args(argv)
    if args.warm_ab:
        print(json.dumps(warm_ab()))
        return 0
    fresh = {} if args.skip_fresh else fresh_start()
    if args.fresh_only:
        print(json.dumps(fresh))
        return 0
    if not Path(CHROMIUM).exists():
        print(f"{CHROMIUM} not found", file=sys.stderr)
        return 2
    import viser
    from playwright.sync_api import sync_playwright

    from workbench.app import Workbench

    load0 = round(os.getloadavg()[0], 2)
    t0 = time.perf_counter()
    sc = facade.load(facade.DEFAULT_SCENARIO)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = Workbench(server, sc, facade.DEFAULT_SCENARIO, autorun=False,
                    iterations=args.iterations)
    url = f"http://127.0.0.1:{server.get_port()}"
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            time.sleep(0.02)
    http_up = time.perf_counter() - t0
    print(f"http up: {http_up:.3f} s", flush=True)
    bounds = np.asarray(app.store.snapshot.world.map.bounds, float)
    out: dict[str, object] = {"http_up_s": round(http_up, 3), **fresh}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            renders, shown = [], []
            page = None
            for _ in range(args.repeats):
                if page is not None:
                    page.close()
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                ts = time.perf_counter()
                page.goto(url)
                page.wait_for_function(SHOWN_JS, timeout=120_000)
                page.evaluate(TWO_FRAMES_JS)
                shown.append(time.perf_counter() - ts)
                while chair_pixel_count(view_pixels(page)) < 10:  # the chair's GLB is drawn
                    if time.perf_counter() - ts > 120:
                        break
                renders.append(time.perf_counter() - ts)
            print("canvas shown: " + ", ".join(f"{r:.2f}" for r in shown) + " s", flush=True)
            print("first full render (chair drawn): " + ", ".join(f"{r:.2f}" for r in renders)
                  + " s", flush=True)
            time.sleep(1.0)
            base = tree_pixels(page)
            shots = []
            for _ in range(3):
                ts = time.perf_counter()
                tree_pixels(page)
                shots.append(time.perf_counter() - ts)
            print(f"one screenshot (detection latency): {np.median(shots):.2f} s", flush=True)
            trees, lower = [], []
            for i in range(args.repeats):
                app.playback.renderer.show_plan(None)
                time.sleep(1.0)
                base = tree_pixels(page)
                ts = time.perf_counter()
                app.playback.renderer.show_plan(synthetic_tree(20_000, bounds, seed=i))
                last_negative = 0.0
                while tree_pixels(page) < base + 20_000:
                    last_negative = time.perf_counter() - ts
                    if last_negative > 60:
                        break
                trees.append(time.perf_counter() - ts)
                lower.append(last_negative)
            print("20,000-segment tree visible: " + ", ".join(f"{t:.2f}" for t in trees)
                  + " s (not yet visible at " + ", ".join(f"{t:.2f}" for t in lower) + " s)",
                  flush=True)
            pb = app.playback
            pb._stop.set()  # tick by hand, timed
            pb._thread.join(2.0)
            pb._publish_trace(synthetic_trace(450, 20, 819, 20, bounds), {},
                              app.store.snapshot.version)
            pb.playing = True
            pb.frame_ms.clear()
            for _ in range(args.ticks):
                if not pb.playing:
                    pb.t = 0.0
                    pb.playing = True
                pb.tick()
                time.sleep(1.0 / 30.0)
            ms = np.array(pb.frame_ms)
            pb.jobs.clear()
            pb._stop.clear()  # the timeline thread again, for Play
            pb._thread = threading.Thread(target=pb._loop, daemon=True)
            pb._thread.start()
            out.update(job_timings(page, app, bounds))
            print(f"playback frame (20 pedestrians, 2 x 819 lidar beams): median "
                  f"{np.median(ms):.3f} ms, p90 {np.percentile(ms, 90):.3f} ms over {len(ms)}",
                  flush=True)
            browser.close()
        out.update(first_render_s=round(float(np.median(renders)), 3),
                   canvas_shown_s=round(float(np.median(shown)), 3),
                   tree_visible_s=round(float(np.median(trees)), 3),
                   tree_not_yet_s=round(float(np.median(lower)), 3),
                   screenshot_s=round(float(np.median(shots)), 3),
                   frame_ms=round(float(np.median(ms)), 3),
                   frame_p90_ms=round(float(np.percentile(ms, 90)), 3),
                   repeats=args.repeats, tree_segments=20_000, pedestrians=20)
    finally:
        app.stop()
        server.stop()
    out["load_avg_1min"] = [load0, round(os.getloadavg()[0], 2)]  # at start, at end
    if "first_render_s" in out and "plan_to_drawn_s" in out:
        print(f"summary (load {load0} -> {out['load_avg_1min'][1]}): first render "
              f"{out['first_render_s']} s (target <= 5), 20,000-segment tree "
              f"{out['tree_visible_s']} s (<= 4), frame {out['frame_ms']} ms (<= 2), Plan to "
              f"plan drawn {out['plan_to_drawn_s']} s, Run to playing "
              f"{out['run_to_playing_s']} s, longest wait for a progress update while "
              f"planning {out['progress_gap_plan_s']} s (<= 0.5)", flush=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
