"""Benchmark figures (matplotlib, Agg): metric bars per planner, worst-episode trajectories."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core.bench.metrics import TABLE_METRICS

#: Metrics drawn as bars.
BAR_METRICS = ("success", "collision", "timeout", "time_to_goal_s", "min_dist_m",
               "intimate_space_frac", "discomfort_frac", "accel_rms", "jerk_rms")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_metrics(cis: dict[str, dict[str, list[float]]], path: Path, title: str = "") -> None:
    """Bars (mean, 95 % interval) of ``BAR_METRICS`` per planner."""
    plt = _pyplot()
    labels = {k: (lab, unit, scale) for k, lab, unit, scale in TABLE_METRICS}
    planners = list(cis)
    n = len(BAR_METRICS)
    cols = 3
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 2.8 * rows), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, key in zip(axes.flat, BAR_METRICS, strict=False):
        lab, unit, scale = labels[key]
        vals = np.array([cis[p].get(key, [np.nan] * 4)[:3] for p in planners], float) * scale
        mean = vals[:, 0]
        err = np.abs(np.stack([mean - vals[:, 1], vals[:, 2] - mean]))
        ax.bar(planners, np.nan_to_num(mean), yerr=np.nan_to_num(err), capsize=3,
               color=[colors[i % len(colors)] for i in range(len(planners))])
        ax.set_title(f"{lab} ({unit})", fontsize=9)
        ax.tick_params(labelsize=8)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def worst_first(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Episodes ordered worst first: collisions, timeouts, then the smallest clearance."""
    def key(r: dict[str, Any]) -> tuple[float, float, float]:
        md = r.get("min_dist_m")
        md = float(md) if md is not None and math.isfinite(float(md)) else math.inf
        return (-float(r.get("collision", 0.0)), -float(r.get("timeout", 0.0)), md)

    return sorted(rows, key=key)


def plot_worst(rows: list[dict[str, Any]], path: Path, k: int = 3, title: str = "") -> None:
    """Trajectories of the ``k`` worst episodes (chair in black, humans in colour)."""
    plt = _pyplot()
    worst = worst_first(rows)[:k]
    fig, axes = plt.subplots(1, len(worst), figsize=(4.2 * len(worst), 4.2), squeeze=False)
    for ax, r in zip(axes.flat, worst, strict=False):
        tr = r["_traj"]
        for w in tr.get("walls", []):
            p = np.asarray(w, float)
            ax.fill(p[:, 0], p[:, 1], color="0.6")
        ped = np.asarray(tr["ped"], float)
        if ped.size:
            for j in range(ped.shape[1]):
                ax.plot(ped[:, j, 0], ped[:, j, 1], lw=0.8, alpha=0.8)
                good = np.flatnonzero(np.isfinite(ped[:, j, 0]))
                if len(good):
                    ax.plot(*ped[good[-1], j], "o", ms=3, color="0.3")
        pose = np.asarray(tr["pose"], float)
        ax.plot(pose[:, 0], pose[:, 1], "k-", lw=1.8)
        ax.plot(*pose[0], "ks", ms=5)
        ax.plot(*tr["goal"], "k*", ms=9)
        md = r.get("min_dist_m")
        md_s = f"{md:.2f} m" if isinstance(md, float) and math.isfinite(md) else "–"
        ax.set_title(f"seed {r['seed']} {r.get('label', '')}\n{r['outcome']}, min gap {md_s}",
                     fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
