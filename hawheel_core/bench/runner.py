"""``hawheel bench``: run a suite's episodes per planner, in parallel, and report.

A job is (suite, seed, planner, human model); its scene is a pure function of (suite,
seed), and the MPC's wall-time cap is lifted unless ``realtime`` (its step times are
measured either way), so results depend neither on the workers nor on the machine's
load. Jobs run in-process, over a ``ProcessPoolExecutor`` or on a ``dask.distributed``
scheduler. Outputs in ``out``: ``episodes.jsonl``, ``summary.json``,
``summary_ci.json`` (mean, 95 % bootstrap interval, n), ``table.md``, ``metrics.png``
and ``worst_<planner>.png``; with ``save_scenes`` every episode's world as a scenario
file that ``hawheel run`` replays to the same trace.

Output formats: ``docs/internals.md`` (hawheel bench).
"""

from __future__ import annotations

import json
import math
import os
import sys
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import as_completed
from dataclasses import dataclass, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import sim
from hawheel_core.bench.episode import (
    PLANNERS,
    Episode,
    episode_world,
    outcome_of,
    run_episode,
)
from hawheel_core.bench.metrics import (
    OUTCOME_SHARES,
    SEARCH_MPC_PLANNERS,
    TABLE_METRICS,
    TIMED_PLANNERS,
    bootstrap_ci,
    contact_records,
    episode_metrics,
)
from hawheel_core.bench.scenes import SUITES, make_scene
from hawheel_core.bench.variants import MpcVariant
from hawheel_core.fileio import atomic_write
from hawheel_core.workers import process_pool

#: Planners ``hawheel bench`` runs: the loop's chairs, the search-or-MPC ones and the
#: oracle (issue 22; blind scenes only: ``hawheel_core/oracle``).
BENCH_PLANNERS = (*PLANNERS, *SEARCH_MPC_PLANNERS, "oracle")

#: Steps kept per trajectory for the plots (every ``TRAJ_STRIDE``-th).
TRAJ_STRIDE = 2


@dataclass(frozen=True)
class Job:
    """One episode to run."""

    suite: str
    seed: int
    planner: str
    humans: str | None = None
    time_limit: float | None = None
    """Override of the scene's time cap [s] (short smoke runs)."""
    blind: bool = False
    """Reactive humans ignore the chair (whatever the suite says)."""
    realtime: bool = False
    """Keep the MPC's QP wall-time cap (``MpcParams.time_limit``, ``sim.wall_clock_limits``);
    off by default so that an episode does not depend on the machine's load."""
    save_scene: str | None = None
    """Directory to write the episode's world to as a scenario file (``--save-scenes``)."""
    perception: bool = False
    """The chair drives on lidar-perceived people and walls (``--perception``); the record
    then has the tracking quality (``mot.py``: mota, id_switches, vel_rmse_mps, ...)."""
    variant: MpcVariant | None = None
    """A named MPC variant (``bench.variants``): ``planner`` is its name, and the episode
    runs its base planner with its MPC parameters."""

    @property
    def runs(self) -> str:
        """The planner the episode runs (a variant's base)."""
        return self.planner if self.variant is None else self.variant.base


#: QP wall-time cap [s] of deterministic runs: far above any solve, so the iteration
#: cap ``max_iter`` is what ends a hard solve, identically on every machine.
DETERMINISTIC_QP_TIME_S = 10.0


def job_scene(job: Job) -> Any:
    """The scene of ``job`` with its overrides (time cap, blind people, QP time cap):
    what ``run_job`` runs, and what the workbench rebuilds an episode from."""
    scene = make_scene(job.suite, job.seed, humans=job.humans)  # type: ignore[arg-type]
    if job.variant is not None:
        scene = replace(scene, world=replace(scene.world,
                                             mpc=job.variant.apply(scene.world.mpc)))
    if job.time_limit is not None:
        scene = replace(scene, time_limit=float(job.time_limit))
    if job.blind and scene.humans != "replay":
        scene = replace(scene, see_robot=False)
    if not job.realtime:
        mpc = replace(scene.world.mpc, time_limit=DETERMINISTIC_QP_TIME_S)
        return replace(scene, world=replace(scene.world, mpc=mpc))
    return replace(scene, world=replace(
        scene.world, sim=replace(scene.world.sim, wall_clock_limits=True)))


def run_job(job: Job) -> dict[str, Any]:
    """Run one episode; never raises (an exception becomes ``outcome: error``)."""
    rec: dict[str, Any] = {"suite": job.suite, "seed": job.seed, "planner": job.planner}
    planner = job.runs
    if job.variant is not None:  # what rebuilds the episode (the workbench's Bench tab)
        rec["variant"] = {"base": job.variant.base, "mpc": dict(job.variant.overrides)}
    try:
        scene = job_scene(job)
        rec["time_limit"] = float(scene.time_limit)
        rec["realtime"] = job.realtime
        rec["perception"] = job.perception
        if job.save_scene is not None and planner not in ("oracle", *SEARCH_MPC_PLANNERS):
            rec["scene_file"] = save_scene(scene, planner, Path(job.save_scene),
                                           job.perception, name=job.planner)
        rec["label"] = scene.label
        rec["humans"] = scene.humans
        rec["see_robot"] = scene.see_robot
        if planner == "oracle":
            ep = _oracle_episode(scene, rec)
            if ep is None:
                return rec
        elif planner in SEARCH_MPC_PLANNERS:
            ep = search_mpc_episode(scene, job.perception, planner)
        else:
            ep = run_episode(scene, planner, job.perception)
        rec["outcome"] = ep.outcome.value
        rec.update(episode_metrics(ep))
        if job.perception and planner != "oracle":
            from hawheel_core import mot
            world = episode_world(scene, _loop_chair(planner), True)
            rec.update(mot.perception_metrics(ep.trace, world))
        rec["contacts"] = contact_records(ep.trace)
        rec["error"] = 0.0
        tr = ep.trace
        rec["_traj"] = {"pose": tr.pose[::TRAJ_STRIDE, :2].tolist() + tr.pose[-1:, :2].tolist(),
                        "ped": np.round(tr.ped_pos[::TRAJ_STRIDE], 3).tolist(),
                        "goal": np.asarray(scene.goal, float).tolist(),
                        "walls": [np.asarray(w, float).tolist() for w in scene.world.map.walls]}
        if planner in TIMED_PLANNERS:
            rec["_solve_ms"] = [float(x) for x in tr.solve_ms if np.isfinite(x)]
    except Exception as exc:  # noqa: BLE001 - one bad episode must not stop a suite
        rec.update({"outcome": "error", "error": 1.0, **dict.fromkeys(OUTCOME_SHARES, 0.0),
                    "message": f"{type(exc).__name__}: {exc}",
                    "traceback": traceback.format_exc(limit=6)})
    return rec


def _loop_chair(planner: str) -> str:
    """The ``sim.chair`` of a bench planner's world (search or MPC: the MPC's settings)."""
    return "mpc" if planner in SEARCH_MPC_PLANNERS else planner


def search_mpc_episode(scene: Any, perception: bool = False,
                       planner: str = "search_mpc") -> Episode:
    """The ``planner`` (``SEARCH_MPC_PLANNERS``) episode of ``scene``: the MPC's world
    (``episode_world``) driven by ``oracle.receding.search_or_mpc_chair`` with the
    planner's spec (``SEARCH_PLANNERS``) through ``sim.simulate``."""
    from hawheel_core.oracle.guided import GUIDED_PLANNERS, search_guided_chair
    from hawheel_core.oracle.receding import SEARCH_PLANNERS, search_or_mpc_chair

    world = episode_world(scene, "mpc", perception)
    chair = (search_guided_chair(world, *GUIDED_PLANNERS[planner])
             if planner in GUIDED_PLANNERS else
             search_or_mpc_chair(world, SEARCH_PLANNERS[planner]))
    trace = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
    outcome, end_t = outcome_of(trace, scene.time_limit)
    return Episode(scene=scene, planner=planner, outcome=outcome, trace=trace,
                   end_t=end_t)


def _oracle_episode(scene: Any, rec: dict[str, Any]) -> Any:
    """The oracle's verdict into ``rec``; its replayed episode, None when unsolved."""
    from hawheel_core.oracle.policy import UNSOLVED, run_oracle, verdict_fields

    res = run_oracle(scene)
    rec.update(verdict_fields(res.verdict))
    if res.episode is None:
        rec.update({"outcome": res.verdict.status, "error": 0.0, **UNSOLVED})
    return res.episode


def save_scene(scene: Any, planner: str, folder: Path, perception: bool = False,
               name: str | None = None) -> str:
    """Write the episode's world (``episode_world``) as ``folder/SUITE_SEED_NAME.yaml``
    (``name``: the run's planner name, default ``planner``; atomically); returns the
    path."""
    from hawheel_core.scenario import save_scenario
    from hawheel_core.scenario.fromworld import world_to_scenario

    world = episode_world(scene, planner, perception)
    name = name or planner
    desc = (f"hawheel bench {scene.suite} seed {scene.seed} ({scene.label}), chair {name}: "
            f"humans {scene.humans}{'' if scene.see_robot else ' ignoring the chair'}")
    path = folder / f"{scene.suite}_{scene.seed:04d}_{name}.yaml"
    save_scenario(world_to_scenario(world, desc), path)
    return str(path)


def oracle_refusal(suite: str) -> str:
    """Why the oracle cannot run on ``suite`` (its people see the chair), else ''."""
    if SUITES[suite] == "replay" or not make_scene(suite, 0).see_robot:
        return ""
    return (f"oracle needs people who ignore the chair, and suite {suite!r} has people who "
            "see it (use circle_blind, ethucy or --blind)")


def make_jobs(suite: str, seeds: Iterable[int], planners: Iterable[str],
              humans: str | None = None, time_limit: float | None = None,
              realtime: bool = False, blind: bool = False,
              save_scenes: str | os.PathLike[str] | None = None,
              perception: bool = False, variants: Iterable[MpcVariant] = ()) -> list[Job]:
    """Jobs of a suite (each planner, then each named MPC variant, on every seed);
    ValueError for an unknown suite or planner or a variant named like another planner."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; expected one of {', '.join(SUITES)}")
    planners, variants = list(planners), list(variants)
    bad = [p for p in planners if p not in BENCH_PLANNERS]
    if bad or not (planners or variants):
        raise ValueError(f"unknown planner(s) {bad}; expected some of "
                         f"{', '.join(BENCH_PLANNERS)}")
    names = [v.name for v in variants]
    clash = sorted({n for n in names if n in BENCH_PLANNERS or names.count(n) > 1})
    if clash:
        raise ValueError(f"variant name(s) {', '.join(clash)}: a bench planner's name or "
                         "used twice in the run")
    if "oracle" in planners and not blind and oracle_refusal(suite):
        raise ValueError(oracle_refusal(suite))
    if time_limit is not None and not time_limit > 0:
        raise ValueError(f"time_limit must be positive, got {time_limit}")
    save = None if save_scenes is None else str(save_scenes)
    runs: list[tuple[str, MpcVariant | None]] = [(p, None) for p in planners]
    runs += [(v.name, v) for v in variants]
    return [Job(suite, int(s), p, humans, time_limit, realtime=realtime, blind=blind,
                save_scene=save, perception=perception, variant=v)
            for p, v in runs for s in seeds]


def _execute(jobs: list[Job], workers: int, scheduler: str | None,
             on_done: Callable[[dict[str, Any]], None]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    if scheduler:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        with Client(scheduler, timeout="10s") as client:
            futures = client.map(run_job, jobs, pure=False)
            for fut in dask_completed(futures):
                rec = fut.result()
                out.append(rec)
                on_done(rec)
        return out
    if workers <= 1:
        for job in jobs:
            rec = run_job(job)
            out.append(rec)
            on_done(rec)
        return out
    with process_pool(workers, mp_context=get_context("spawn")) as ex:
        futs = [ex.submit(run_job, j) for j in jobs]
        for fut in as_completed(futs):
            rec = fut.result()
            out.append(rec)
            on_done(rec)
    return out


#: Tracking-quality fields of ``--perception`` records (``mot.MotResult.as_dict``).
PERCEPTION_METRICS = ("mota", "motp_m", "id_switches", "pos_rmse_m", "vel_rmse_mps")


def summarise(records: list[dict[str, Any]]) -> tuple[dict[str, dict[str, float]],
                                                      dict[str, dict[str, list[float]]]]:
    """``({planner: {metric: mean}}, {planner: {metric: [mean, lo, hi, n]}})``."""
    keys = [k for k, *_ in TABLE_METRICS] + ["error", "speed_violation_frac",
                                             "infeasible_steps", "guard_steps",
                                             "solve_ms_median", "collision_speed"]
    keys += [k for k in PERCEPTION_METRICS if any(k in r for r in records)]
    means: dict[str, dict[str, float]] = {}
    cis: dict[str, dict[str, list[float]]] = {}
    for planner in sorted({r["planner"] for r in records}, key=_planner_order):
        rows = [r for r in records if r["planner"] == planner]
        means[planner], cis[planner] = {}, {}
        for key in keys:
            if key == "solve_ms_p99":
                pooled = [x for r in rows for x in r.get("_solve_ms", [])]
                v = float(np.percentile(pooled, 99)) if pooled else math.nan
                means[planner][key] = v
                cis[planner][key] = [v, v, v, float(len(pooled))]
                continue
            x = np.array([r.get(key, math.nan) for r in rows], dtype=float)
            if key in (*OUTCOME_SHARES, "error"):
                x = np.nan_to_num(x)
            mean, lo, hi, n = bootstrap_ci(x)
            means[planner][key] = mean
            cis[planner][key] = [mean, lo, hi, float(n)]
        means[planner]["episodes"] = float(len(rows))
    return means, cis


def _planner_order(p: str) -> tuple[int, str]:
    """The bench's planners in their order, then named variants by name."""
    return (BENCH_PLANNERS.index(p), "") if p in BENCH_PLANNERS else (len(BENCH_PLANNERS), p)


def _fmt(v: float, scale: float) -> str:
    if not math.isfinite(v):
        return "–"
    x = v * scale
    return f"{x:.1f}" if scale == 100.0 else f"{x:.2f}"


def markdown_table(cis: dict[str, dict[str, list[float]]], title: str = "") -> str:
    """Rows = metrics, columns = planners, cells ``mean [low, high]``."""
    planners = list(cis)
    lines = [f"#### {title}", ""] if title else []
    lines.append("| metric | " + " | ".join(planners) + " |")
    lines.append("|---|" + "---|" * len(planners))
    for key, label, unit, scale in TABLE_METRICS:
        cells = []
        for p in planners:
            mean, lo, hi, n = cis[p].get(key, [math.nan] * 4)
            if not math.isfinite(mean):
                cells.append("–")
            elif key == "solve_ms_p99" or lo == hi:
                cells.append(_fmt(mean, scale))
            else:
                cells.append(f"{_fmt(mean, scale)} [{_fmt(lo, scale)}, {_fmt(hi, scale)}]")
        lines.append(f"| {label} ({unit}) | " + " | ".join(cells) + " |")
    n = {p: int(cis[p]["success"][3]) for p in planners}
    lines.append("")
    lines.append("episodes: " + ", ".join(f"{p} {n[p]}" for p in planners)
                 + "; time to goal over successful episodes; 95 % bootstrap intervals.")
    return "\n".join(lines) + "\n"


def _json_safe(rec: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in rec.items():
        if k.startswith("_"):
            continue
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        out[k] = v
    return out


def run_suite(suite: str, seeds: int | Iterable[int] = 100,
              planners: Iterable[str] = ("mpc", "orca", "sf", "straight"), workers: int = 1,
              scheduler: str | None = None, out: str | os.PathLike[str] | None = None,
              humans: str | None = None, progress: bool = True, plots: bool = True,
              time_limit: float | None = None, realtime: bool = False,
              blind: bool = False, save_scenes: str | os.PathLike[str] | None = None,
              perception: bool = False, variants: Iterable[MpcVariant] = ()
              ) -> dict[str, Any]:
    """Run a suite and write its reports to ``out`` (module docstring; ``variants``:
    named MPC variants, ``bench.variants``, beside ``planners``).

    Returns ``{"summary": {planner: {metric: mean}}, "ci": ..., "records": [...],
    "table": markdown}``.
    """
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if save_scenes is not None:
        Path(save_scenes).mkdir(parents=True, exist_ok=True)
    jobs = make_jobs(suite, seed_list, planners, humans, time_limit, realtime, blind,
                     save_scenes, perception, variants)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc=f"bench {suite}", file=sys.stderr, unit="ep")

    def done(rec: dict[str, Any]) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{rec['planner']} seed {rec['seed']}: {rec['outcome']}")

    try:
        records = _execute(jobs, int(workers), scheduler, done)
    finally:
        if bar is not None:
            bar.close()
    records.sort(key=lambda r: (_planner_order(r["planner"]), r["seed"]))
    summary, cis = summarise(records)
    table = markdown_table(cis, title=f"suite {suite}")
    if suite == "ethucy":
        for scene in sorted({r.get("label", "?").split()[0] for r in records}):
            sub = [r for r in records if r.get("label", "").split()[:1] == [scene]]
            table += "\n" + markdown_table(summarise(sub)[1], title=f"ethucy {scene}")
    result = {"summary": summary, "ci": cis, "records": records, "table": table}
    if any(r["planner"] == "oracle" for r in records):
        from hawheel_core.oracle.report import oracle_markdown, oracle_summary

        result["oracle"] = oracle_summary(records)
        if result["oracle"] is not None:
            result["table"] += "\n" + oracle_markdown(result["oracle"], suite)
    if out is not None:
        write_outputs(Path(out), suite, result, plots=plots)
    return result


def write_outputs(out: Path, suite: str, result: dict[str, Any], plots: bool = True) -> None:
    """Write the JSON lines, summaries, table and plots (atomic per file)."""
    out.mkdir(parents=True, exist_ok=True)

    def write(name: str, text: str) -> None:
        atomic_write(out / name, text)

    write("episodes.jsonl", "".join(json.dumps(_json_safe(r)) + "\n" for r in result["records"]))

    def clean(d: Any) -> Any:
        if isinstance(d, dict):
            return {k: clean(v) for k, v in d.items()}
        if isinstance(d, list):
            return [clean(v) for v in d]
        return None if isinstance(d, float) and not math.isfinite(d) else d

    write("summary.json", json.dumps(clean(result["summary"]), indent=1) + "\n")
    write("summary_ci.json", json.dumps(clean(result["ci"]), indent=1) + "\n")
    write("table.md", result["table"])
    if result.get("oracle") is not None:
        write("oracle.json", json.dumps(clean(result["oracle"]), indent=1) + "\n")
    if plots:
        from hawheel_core.bench.plots import plot_metrics, plot_worst

        plot_metrics(result["ci"], out / "metrics.png", title=f"suite {suite}")
        for planner in result["summary"]:
            rows = [r for r in result["records"] if r["planner"] == planner and "_traj" in r]
            if rows:
                plot_worst(rows, out / f"worst_{planner}.png", title=f"{suite}: {planner}")
