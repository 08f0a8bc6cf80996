"""The benchmark's oracle bound per suite (issue 22): the achievable limit and each
planner's gap to it.

From the episode records of one suite: the oracle's verdicts (solved / certified
infeasible / unknown), its success rate (solved and replayed to the goal by the loop: a
witness, the achievable limit) and upper bound (all but the certified infeasible seeds:
no chair with our footprint and limits does better, a proof), each planner's success on
the same seeds, relative to the oracle's, the seeds the oracle solves that the planner
does not (for the MPC: the list its work should look at first), any seed a planner
solved that is certified infeasible (``beaten``: must stay empty, else the proof is
wrong) and those it solved that the oracle left unknown, any arrival before the certified lower
bound (``faster_than_bound``: must stay empty too); the mean time from the
certified lower bound on arrival to the oracle's arrival (how close its witness is to
the physical optimum).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def oracle_summary(records: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The bound's figures (module docstring); None without oracle records."""
    orc = {r["seed"]: r for r in records if r["planner"] == "oracle"}
    if not orc:
        return None
    n = len(orc)
    status = {s: r.get("oracle_status", r.get("outcome")) for s, r in orc.items()}
    solved = sorted(s for s, r in orc.items() if r.get("outcome") == "success")
    infeasible = sorted(s for s, v in status.items() if v == "infeasible")
    unknown = sorted(s for s, v in status.items() if v in ("unknown", "undecided"))
    secs = np.array([r.get("oracle_s", math.nan) for r in orc.values()], dtype=float)
    cpu = np.array([r.get("oracle_cpu_s", math.nan) for r in orc.values()], dtype=float)
    arrival = {s: orc[s].get("time_to_goal_s", math.nan) for s in solved}
    bound = {s: r.get("oracle_certified_lower_bound_s") for s, r in orc.items()}
    over_lb = [arrival[s] - bound[s] for s in solved if bound[s] is not None]
    out: dict[str, Any] = {
        "seeds": n, "success": len(solved) / n, "upper_bound": (n - len(infeasible)) / n,
        "solved": len(solved), "infeasible": infeasible, "unknown": unknown,
        "solved_not_replayed": sorted(s for s, v in status.items()
                                      if v == "solved" and s not in solved),
        "not_proven_fastest": sorted(s for s in solved if not orc[s].get("oracle_optimal", True)),
        "time_per_seed_s": {"median": _q(secs, 50), "mean": float(np.nanmean(secs)),
                            "p90": _q(secs, 90), "max": float(np.nanmax(secs))},
        "cpu_per_seed_s": {"median": _q(cpu, 50), "mean": _mean(cpu), "max": _q(cpu, 100)},
        "arrival_s_mean": float(np.nanmean(list(arrival.values()))) if solved else math.nan,
        "arrival_over_certified_s_mean": _mean(np.array(over_lb, dtype=float)),
        "planners": {},
    }
    for planner in dict.fromkeys(r["planner"] for r in records):
        if planner == "oracle":
            continue
        rows = {r["seed"]: r for r in records if r["planner"] == planner and r["seed"] in orc}
        if not rows:
            continue
        won = sorted(s for s, r in rows.items() if r.get("outcome") == "success")
        rate = len(won) / len(rows)
        both = [s for s in won if s in arrival]
        late = [rows[s].get("time_to_goal_s", math.nan) - arrival[s] for s in both]
        out["planners"][planner] = {
            "seeds": len(rows), "success": rate,
            "relative": rate / out["success"] if out["success"] > 0 else math.nan,
            "gap": out["success"] - rate,
            "oracle_only": sorted(s for s in solved if s in rows and s not in won),
            "beaten": sorted(s for s in won if s in infeasible),
            "beyond_solved": sorted(s for s in won if s in unknown),
            "faster_than_bound": sorted(
                s for s in won if bound.get(s) is not None
                and rows[s].get("time_to_goal_s", math.inf) < bound[s] - 1e-9),
            "slower_than_oracle_s": float(np.nanmean(late)) if late else math.nan,
        }
    return out


def _mean(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if len(x) else math.nan


def _q(x: np.ndarray, q: float) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if len(x) else math.nan


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.1f} %"


def _sec(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:.2f}"


def _seeds(s: list[int], cap: int = 40) -> str:
    if not s:
        return "none"
    more = f" ... (+{len(s) - cap})" if len(s) > cap else ""
    return ", ".join(str(x) for x in s[:cap]) + more


def oracle_markdown(summary: dict[str, Any], suite: str) -> str:
    """The bound as a markdown section of ``table.md``."""
    t, c = summary["time_per_seed_s"], summary["cpu_per_seed_s"]
    lines = [f"#### oracle bound, suite {suite}", "",
             f"oracle: success {_pct(summary['success'])} (achievable limit, "
             f"{summary['solved']}/{summary['seeds']} seeds solved and replayed), upper "
             f"bound {_pct(summary['upper_bound'])} ({len(summary['infeasible'])} certified "
             f"infeasible, {len(summary['unknown'])} unknown); arrival "
             f"{_sec(summary.get('arrival_over_certified_s_mean', math.nan))} s over the "
             "certified lower bound on average; search wall time per seed median "
             f"{t['median']:.2f} s, mean {t['mean']:.2f} s, max {t['max']:.1f} s (CPU: "
             f"median {c['median']:.2f} s, mean {c['mean']:.2f} s).", "",
             "| planner | success | relative to oracle | gap | oracle solves, planner not | "
             "solved where certified infeasible | solved where unknown | "
             "mean time over oracle's (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for p, d in summary["planners"].items():
        late = d["slower_than_oracle_s"]
        lines.append(f"| {p} | {_pct(d['success'])} | {_pct(d['relative'])} | "
                     f"{_pct(d['gap'])} | {len(d['oracle_only'])} | {len(d['beaten'])} | "
                     f"{len(d['beyond_solved'])} | "
                     f"{'–' if not math.isfinite(late) else f'{late:+.2f}'} |")
    lines.append("")
    if "mpc" in summary["planners"]:
        lines.append("Seeds the oracle solves and the MPC does not: "
                     + _seeds(summary["planners"]["mpc"]["oracle_only"]) + ".")
    lines.append("Certified infeasible seeds: " + _seeds(summary["infeasible"])
                 + "; unknown (no witness, no proof): " + _seeds(summary["unknown"]) + ".")
    beaten = {p: d["beaten"] + d.get("faster_than_bound", [])
              for p, d in summary["planners"].items()
              if d["beaten"] or d.get("faster_than_bound")}
    if beaten:
        lines.append("**Certificate violated** (a planner solved a seed certified "
                     f"infeasible, or arrived before the certified lower bound): {beaten}.")
    return "\n".join(lines) + "\n"
