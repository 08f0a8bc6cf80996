"""`hawheel bench SUITE`: the navigation benchmark (``hawheel_core.bench``)."""

from __future__ import annotations

import argparse
import os
import sys

SUITE_HELP = ("circle (CrowdNav circle crossing, humans see the chair), circle_blind (they "
              "ignore it), square, corridor (corridor and doorway counter-flows), doorway, "
              "ethucy (replayed ETH/UCY pedestrians)")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a navigation benchmark suite against baselines",
                       description="Run a benchmark suite for the MPC and the baselines and "
                                   "write episodes.jsonl, summary.json, table.md and plots.")
    p.add_argument("suite", help=SUITE_HELP)
    p.add_argument("--seeds", type=int, default=100, help="episodes per planner (default 100)")
    p.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--planners", default="mpc,orca,sf,straight",
                   help="comma-separated planners among mpc, orca, sf, straight, search_mpc, "
                        "search_mpc_strict (opt-in: receding search, the MPC when nothing "
                        "is clear), search_mpc_smooth (the same, turn rate and "
                        "acceleration changing one quantum a step), search_guided "
                        "(opt-in: the search's motion guides the MPC), oracle "
                        "(the clairvoyant bound; blind suites only)")
    p.add_argument("--mpc", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                   help="also run the MPC with these parameters as planner NAME on the same "
                        "seeds (repeatable; NAME@search_mpc_smooth:... for a search chair's "
                        "MPC), e.g. --mpc slow:v_max=0.5,ped_growth=0.15")
    p.add_argument("--humans", choices=("orca", "sf"), default=None,
                   help="human model for the synthetic suites (default: the suite's)")
    p.add_argument("--blind", action="store_true",
                   help="reactive humans ignore the chair (any synthetic suite)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--scheduler", default=None,
                   help="dask.distributed scheduler address (e.g. tcp://host:8786)")
    p.add_argument("--out", default=None, help="output directory (default bench_results/SUITE)")
    p.add_argument("--time-limit", type=float, default=None,
                   help="episode time cap [s] (default: the suite's)")
    p.add_argument("--realtime", action="store_true",
                   help="keep the MPC's QP wall-time cap (results then depend on the load)")
    p.add_argument("--save-scenes", metavar="DIR", default=None,
                   help="also write every episode as a scenario file in DIR "
                        "(SUITE_SEED_PLANNER.yaml, for hawheel run or the workbench)")
    p.add_argument("--perception", action="store_true",
                   help="the chair drives on lidar-perceived people and walls (both TiM561 "
                        "units simulated, tracker); records add MOTA, ID switches, RMSE")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hawheel_core.bench.runner import BENCH_PLANNERS as PLANNERS
    from hawheel_core.bench.runner import run_suite
    from hawheel_core.bench.scenes import SUITES

    problems = []
    if args.suite not in SUITES:
        problems.append(f"suite: unknown {args.suite!r}; expected one of {', '.join(SUITES)}")
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    bad = [p for p in planners if p not in PLANNERS]
    if bad or not (planners or args.mpc):
        problems.append(f"--planners: unknown {', '.join(bad) or '(none)'}; "
                        f"expected some of {', '.join(PLANNERS)}")
    variants = _variants(args.mpc, problems)
    if "oracle" in planners and args.suite in SUITES and not args.blind:
        from hawheel_core.bench.runner import oracle_refusal

        why = oracle_refusal(args.suite)
        if why:
            problems.append(f"--planners: {why}")
    if args.seeds < 1:
        problems.append("--seeds: must be at least 1")
    if args.time_limit is not None and not args.time_limit > 0:
        problems.append("--time-limit: must be positive")
    if args.workers < 1:
        problems.append("--workers: must be at least 1")
    if problems:
        for msg in problems:
            print(f"hawheel bench: {msg}", file=sys.stderr)
        return 1
    out = args.out or os.path.join("bench_results", args.suite)
    from hawheel_core.cli.common import bad_out_dir

    if bad_out_dir("bench", out):
        return 1
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    try:
        result = run_suite(args.suite, seeds, planners, workers=args.workers,
                           scheduler=args.scheduler, out=out, humans=args.humans,
                           progress=not args.quiet, plots=not args.no_plots,
                           time_limit=args.time_limit, realtime=args.realtime,
                           blind=args.blind, save_scenes=args.save_scenes,
                           perception=args.perception, variants=variants)
    except OSError as exc:
        print(f"hawheel bench: {exc}", file=sys.stderr)
        return 1
    print(result["table"])
    errors = [r for r in result["records"] if r["outcome"] == "error"]
    for r in errors[:5]:
        print(f"error: {r['planner']} seed {r['seed']}: {r.get('message')}", file=sys.stderr)
    print(f"wrote {out}/episodes.jsonl, summary.json, summary_ci.json, table.md"
          + ("" if args.no_plots else ", metrics.png, worst_*.png"))
    return 0 if not errors else 3


def _variants(texts: list[str], problems: list[str]) -> list:
    """The ``--mpc`` variants (``bench.variants.parse_variant``); each bad one adds its
    reason to ``problems``."""
    from hawheel_core.bench.variants import parse_variant

    out: list = []
    for text in texts:
        try:
            out.append(parse_variant(text, taken=[v.name for v in out]))
        except ValueError as exc:
            problems.append(f"--mpc {text}: {exc}")
    return out
