"""Issue 15's benchmark in one run: six suites, the MPC against ORCA, social force and the
straight line on the same seeds, every target checked.

Runs ``hawheel bench``'s suites (deterministic QPs, as the bench does) with each suite's
seed count from the issue (``SEEDS``; ``--scale`` multiplies them), prints per suite the
planners' table, each of the suite's targets as ok / MISSED, and the MPC's failed
episodes by class (the contact's label, whom and when; time-outs), whose reasons
``benchmarks/mpc_struck.py`` splits further. The RMS-jerk target is a ratio to the ORCA
chair of the same run, so it needs ``orca`` among the planners; otherwise it is *not
checked*, never passed. ``--from DIR ...`` checks the targets of runs already made
(``hawheel bench SUITE --out DIR/SUITE`` or this script's ``--out``; several DIRs are
merged, e.g. one per planner) without running anything. With ``--out`` each suite's
reports go to ``DIR/SUITE`` and ``DIR/targets.png`` draws every target. The last line is
one JSON object. Not covered here: the 50-person step p99 (``benchmarks/mpc_step.py``).

    python benchmarks/crowd_bench.py --first-seed 80000 [--scale 0.5]
        [--planners mpc,orca,sf,straight] [--suites circle_blind,ethucy] [--workers 1]
        [--out DIR] [--from DIR ...] [--mpc NAME:KEY=VALUE,...]
"""

from __future__ import annotations

import argparse
import json
import math
import operator
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hawheel_core.bench.runner import run_suite, summarise
from hawheel_core.bench.variants import MpcVariant, parse_variant

#: Episodes per suite (issue 15's benchmark; circle_blind's 500 "where time allows").
SEEDS = {"circle_blind": 500, "circle": 100, "square": 50, "corridor": 50, "doorway": 50,
         "ethucy": 96}
#: Largest RMS jerk of C, as a multiple of the ORCA chair's in the same suite.
JERK_RATIO = 1.5


@dataclass(frozen=True)
class Target:
    """One bound on one MPC metric of one suite (``ratio``: the metric over the ORCA
    chair's)."""

    suite: str
    metric: str
    op: str
    bound: float
    ratio: bool = False

    @property
    def name(self) -> str:
        return f"{self.metric}{' / orca' if self.ratio else ''} {self.op} {self.bound:g}"


def _targets() -> tuple[Target, ...]:
    """Issue 15's targets, suite by suite (its "Benchmark and targets")."""
    out = [Target("circle_blind", "success", ">=", 0.90),
           Target("circle_blind", "collision", "<=", 0.05),
           Target("circle", "success", ">=", 0.99), Target("circle", "collision", "<=", 0.0),
           Target("circle", "time_to_goal_s", "<=", 14.0),
           Target("circle", "intimate_space_frac", "<=", 0.10),
           Target("circle", "discomfort_frac", "<=", 0.02),
           Target("ethucy", "success", ">=", 0.60),
           Target("ethucy", "collision_at_fault", "<=", 0.0),
           Target("ethucy", "solve_ms_p99", "<=", 10.0)]
    for suite in ("square", "corridor", "doorway"):
        out += [Target(suite, "success", ">=", 1.0), Target(suite, "collision", "<=", 0.0)]
    out += [Target(s, "jerk_rms", "<=", JERK_RATIO, ratio=True) for s in SEEDS]
    return tuple(out)


TARGETS = _targets()
_OPS = {">=": operator.ge, "<=": operator.le}


def check(target: Target, summary: dict[str, dict[str, float]],
          planner: str = "mpc") -> dict[str, Any]:
    """``{suite, target, value, ok}`` of ``target`` on one suite's ``{planner: {metric:
    mean}}`` for ``planner`` (the MPC or a named variant of it); ``ok`` None (not checked)
    when the planner, the ORCA chair of a ratio or the value is missing."""
    row = {"suite": target.suite, "target": target.name, "value": None, "ok": None}
    mpc = summary.get(planner, {}).get(target.metric)
    if mpc is None or not math.isfinite(mpc):
        return row
    value = float(mpc)
    if target.ratio:
        ref = summary.get("orca", {}).get(target.metric)
        if ref is None or not math.isfinite(ref) or ref <= 0.0:
            return row
        value /= float(ref)
    # shares are means of 0/1 episodes: compare them as counts would, free of float dust
    ok = _OPS[target.op](round(value, 9), target.bound)
    return {**row, "value": value, "ok": bool(ok)}


def failures(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The MPC's episodes that did not arrive: seed, outcome, scene label and, for a
    contact, its label (``struck`` / ``at_fault`` / ``unseen``), whom and when."""
    out = []
    for r in records:
        if r["planner"] != "mpc" or r["outcome"] == "success":
            continue
        row = {"seed": r["seed"], "outcome": r["outcome"], "scene": r.get("label")}
        if r.get("contacts"):
            c = r["contacts"][0]
            row.update(fault=c.get("label"), other=c.get("with"), t=c.get("t"))
        out.append(row)
    return out


def from_dirs(folders: list[Path], suite: str) -> dict[str, Any] | None:
    """A suite's summary and records merged from ``folder/suite`` of each folder
    (``episodes.jsonl``; the step p99 from ``summary.json``, which only the run itself
    could pool over steps); None if no folder has the suite."""
    records: list[dict[str, Any]] = []
    p99: dict[str, float] = {}
    for folder in folders:
        path = folder / suite / "episodes.jsonl"
        if not path.is_file():
            continue
        records += [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        saved = folder / suite / "summary.json"
        if saved.is_file():
            for planner, row in json.loads(saved.read_text()).items():
                if isinstance(row, dict) and row.get("solve_ms_p99") is not None:
                    p99[planner] = float(row["solve_ms_p99"])
    if not records:
        return None
    summary, _ = summarise(records)
    for planner, row in summary.items():
        row["solve_ms_p99"] = p99.get(planner, math.nan)
    return {"summary": summary, "records": records}


def print_suite(suite: str, seeds: list[int], res: dict[str, Any],
                checks: list[dict[str, Any]],
                variant_checks: dict[str, list[dict[str, Any]]] | None = None) -> None:
    """The suite's planners, its targets (the MPC's, then each variant's) and the MPC's
    failed episodes."""
    first = f"seeds {seeds[0]}-{seeds[-1]}" if seeds else "saved run"
    print(f"\n== {suite} ({first}) ==")
    print(f"{'planner':10s} {'success':>8s} {'collision':>9s} {'at fault':>8s} "
          f"{'timeout':>8s} {'time [s]':>9s} {'intimate':>9s} {'discomf.':>8s} "
          f"{'jerk':>6s} {'p99 ms':>7s}")
    for p, s in res["summary"].items():
        print(f"{p:10s} {s['success']:8.3f} {s['collision']:9.3f} "
              f"{s['collision_at_fault']:8.3f} {s['timeout']:8.3f} "
              f"{s['time_to_goal_s']:9.2f} {100 * s['intimate_space_frac']:8.1f}% "
              f"{100 * s['discomfort_frac']:7.1f}% {s['jerk_rms']:6.3f} "
              f"{s['solve_ms_p99']:7.1f}")
    for name, rows in [("", checks), *(variant_checks or {}).items()]:
        for c in rows:
            verdict = {True: "ok", False: "MISSED", None: "not checked"}[c["ok"]]
            val = "-" if c["value"] is None else f"{c['value']:.3f}"
            print(f"  {name + ' ' if name else ''}target {c['target']}: {val} {verdict}")
    classes: dict[str, list[str]] = {}
    for f in failures(res["records"]):
        key = f.get("fault") or f["outcome"]
        who = f" {f['other']} {f['t']:.1f} s" if "fault" in f else ""
        classes.setdefault(key, []).append(f"{f['seed']} ({f['scene']}{who})")
    for key, rows in classes.items():
        print(f"  mpc {key} ({len(rows)}): " + "; ".join(rows))


def plot_targets(checks: list[dict[str, Any]], path: Path) -> None:
    """One bar per target: the MPC's value over its bound (<= 1 is met for an upper
    bound, >= 1 for a lower one), coloured by the verdict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [c for c in checks if c["value"] is not None]
    fig, ax = plt.subplots(figsize=(8.0, 0.32 * len(rows) + 1.2))
    names, vals, colors = [], [], []
    for c in rows:
        bound = float(c["target"].split()[-1])
        names.append(f"{c['suite']}: {c['target']}")
        vals.append(c["value"] / bound if bound > 0 else (1.0 + c["value"]))
        colors.append("tab:green" if c["ok"] else "tab:red")
    ax.barh(range(len(rows)), vals, color=colors)
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(range(len(rows)), names, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("MPC value / bound (bound 0: 1 + value); green met, red missed")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first-seed", type=int, default=10000,
                    help="first seed of every suite (judge on seeds nobody tuned on)")
    ap.add_argument("--scale", type=float, default=1.0,
                    help="multiply every suite's episode count (at least 1 each)")
    ap.add_argument("--suites", default=",".join(SEEDS))
    ap.add_argument("--planners", default="mpc,orca,sf,straight")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None, help="write each suite's reports under DIR/")
    ap.add_argument("--from", dest="source", nargs="+", default=None, metavar="DIR",
                    help="check the runs saved under DIR/SUITE (merged over the DIRs: "
                    "e.g. one per planner) instead of running")
    ap.add_argument("--mpc", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                    help="also run the MPC with these parameters as planner NAME, its "
                    "targets checked too (repeatable; hawheel bench --mpc)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    variants: list[MpcVariant] = []
    for text in args.mpc:
        try:
            variants.append(parse_variant(text, taken=[v.name for v in variants]))
        except ValueError as exc:
            ap.error(f"--mpc {text}: {exc}")
    if not 0.0 < args.scale <= 100.0:
        ap.error(f"--scale must be in (0, 100], got {args.scale}")
    suites = [s for s in args.suites.split(",") if s]
    unknown = sorted(set(suites) - set(SEEDS))
    if unknown:
        ap.error(f"unknown suite(s) {', '.join(unknown)}; known: {', '.join(SEEDS)}")
    planners = [p for p in args.planners.split(",") if p]
    t0 = time.perf_counter()
    result: dict[str, Any] = {"first_seed": None if args.source else args.first_seed,
                              "planners": [] if args.source else list(planners),
                              "from": args.source, "suites": {}, "targets": [],
                              "mpc_failures": {}, "variant_targets": {}}
    for suite in suites:
        n = max(1, round(SEEDS[suite] * args.scale))
        seeds = list(range(args.first_seed, args.first_seed + n))
        if args.source:
            res = from_dirs([Path(d) for d in args.source], suite)
            if res is None:
                print(f"\n== {suite}: no {suite}/episodes.jsonl under {' '.join(args.source)} ==")
                continue
            seeds = sorted({r["seed"] for r in res["records"]})
        else:
            out = f"{args.out}/{suite}" if args.out else None
            res = run_suite(suite, seeds, planners, workers=args.workers, out=out,
                            progress=not args.quiet, plots=out is not None,
                            variants=variants)
        checks = [check(t, res["summary"]) for t in TARGETS if t.suite == suite]
        vchecks = {v.name: [check(t, res["summary"], v.name) for t in TARGETS
                            if t.suite == suite] for v in variants}
        for name, rows in vchecks.items():
            result["variant_targets"].setdefault(name, []).extend(rows)
        print_suite(suite, seeds, res, checks, vchecks)
        result["suites"][suite] = {"seeds": [seeds[0], seeds[-1], len(seeds)], **{
            p: {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in s.items()} for p, s in res["summary"].items()}}
        result["targets"] += checks
        result["planners"] += [p for p in res["summary"] if p not in result["planners"]]
        result["mpc_failures"][suite] = failures(res["records"])
        sys.stdout.flush()
    missed = [f"{c['suite']}: {c['target']}" for c in result["targets"] if c["ok"] is False]
    print(f"\ntargets met {sum(c['ok'] is True for c in result['targets'])}, missed "
          f"{len(missed)}, not checked {sum(c['ok'] is None for c in result['targets'])}")
    for m in missed:
        print(f"  MISSED {m}")
    if args.out and result["targets"]:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        plot_targets(result["targets"], Path(args.out) / "targets.png")
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
