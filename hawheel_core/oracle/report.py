"""The benchmark's oracle bound per suite (issue 22): the achievable limit and each
planner's gap to it.

From the episode records of one suite: the oracle's verdicts (solved / infeasible /
undecided), its success rate (solved and replayed to the goal by the loop: the
achievable limit) and upper bound (all but the infeasible seeds: no chair with the
relaxed limits does better), each planner's success on the same seeds, relative to the
oracle's, the seeds the oracle solves that the planner does not (for the MPC: the list
its work should look at first), and any seed a planner solved that the oracle called
infeasible (``beaten``: must stay empty, else the bound is wrong).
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
    undecided = sorted(s for s, v in status.items() if v == "undecided")
    secs = np.array([r.get("oracle_s", math.nan) for r in orc.values()], dtype=float)
    cpu = np.array([r.get("oracle_cpu_s", math.nan) for r in orc.values()], dtype=float)
    arrival = {s: orc[s].get("time_to_goal_s", math.nan) for s in solved}
    out: dict[str, Any] = {
        "seeds": n, "success": len(solved) / n, "upper_bound": (n - len(infeasible)) / n,
        "solved": len(solved), "infeasible": infeasible, "undecided": undecided,
        "solved_not_replayed": sorted(s for s, v in status.items()
                                      if v == "solved" and s not in solved),
        "not_proven_fastest": sorted(s for s in solved if not orc[s].get("oracle_optimal", True)),
        "time_per_seed_s": {"median": _q(secs, 50), "mean": float(np.nanmean(secs)),
                            "p90": _q(secs, 90), "max": float(np.nanmax(secs))},
        "cpu_per_seed_s": {"median": _q(cpu, 50), "mean": _mean(cpu), "max": _q(cpu, 100)},
        "arrival_s_mean": float(np.nanmean(list(arrival.values()))) if solved else math.nan,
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
            "beyond_solved": sorted(s for s in won if s in undecided),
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
             f"bound {_pct(summary['upper_bound'])} ({len(summary['infeasible'])} infeasible, "
             f"{len(summary['undecided'])} undecided); search wall time per seed median "
             f"{t['median']:.2f} s, mean {t['mean']:.2f} s, max {t['max']:.1f} s (CPU: "
             f"median {c['median']:.2f} s, mean {c['mean']:.2f} s).", "",
             "| planner | success | relative to oracle | gap | oracle solves, planner not | "
             "solved where oracle says infeasible | mean time over oracle's (s) |",
             "|---|---|---|---|---|---|---|"]
    for p, d in summary["planners"].items():
        late = d["slower_than_oracle_s"]
        lines.append(f"| {p} | {_pct(d['success'])} | {_pct(d['relative'])} | "
                     f"{_pct(d['gap'])} | {len(d['oracle_only'])} | {len(d['beaten'])} | "
                     f"{'–' if not math.isfinite(late) else f'{late:+.2f}'} |")
    lines.append("")
    if "mpc" in summary["planners"]:
        lines.append("Seeds the oracle solves and the MPC does not: "
                     + _seeds(summary["planners"]["mpc"]["oracle_only"]) + ".")
    lines.append("Infeasible seeds: " + _seeds(summary["infeasible"]) + "; undecided: "
                 + _seeds(summary["undecided"]) + ".")
    beaten = {p: d["beaten"] for p, d in summary["planners"].items() if d["beaten"]}
    if beaten:
        lines.append("**Bound violated** (a planner solved a seed the oracle called "
                     f"infeasible): {beaten}.")
    return "\n".join(lines) + "\n"
