"""How well the MPC's people prediction (``mpc.predict``) matches the recorded ETH/UCY walkers.

For every sample of every track of each scene (``t,ped_id,x,y`` at 2.5 Hz) the walker is
predicted 1-4 s ahead at constant velocity, with the velocity the benchmark's detector
reports (the segment's, ``agents.people.replay_at``), the track's observed mean velocity
over the last ``--history`` s (``predict.History``, nothing after the sample), and their
blend (``--blend``); printed: the median and 90th percentile of the position error [m]
per look-ahead, and the growth rate [m/s] that covers 90 % of the errors at the longest
look-ahead (what ``mpc.predict_growth`` stands for). The last line is one JSON object.

    PYTHONPATH=. python benchmarks/predict_error.py [--history 0.8] [--blend 0.5]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from hawheel_core.bench import ethucy
from hawheel_core.mpc import predict as mpredict

AHEAD_S = (1.0, 2.0, 3.0, 4.0)


def scene_errors(scene: str, history: float, blend: float) -> dict[str, dict[float, list]]:
    """Prediction errors [m] per method and look-ahead [s] over the scene's tracks."""
    tr = ethucy.load_scene(scene)
    out: dict[str, dict[float, list]] = {k: {h: [] for h in AHEAD_S}
                                         for k in ("detector", "observed", "blend")}
    for pid in np.unique(tr.ids):
        sel = tr.ids == pid
        t, xy = tr.t[sel], tr.xy[sel]
        hist = mpredict.History(history)
        for i in range(len(t) - 1):
            hist.observe(float(t[i]), xy[i][None])
            if t[i] - t[0] < history - 1e-9:
                continue
            det = (xy[i + 1] - xy[i]) / (t[i + 1] - t[i])
            obs = hist.mean_velocity(1)[0]
            vel = {"detector": det, "observed": obs,
                   "blend": mpredict.blend_velocity(det[None], obs[None], blend)[0]}
            for h in AHEAD_S:
                j = int(np.searchsorted(t, t[i] + h - 1e-6))
                if j >= len(t) or abs(t[j] - t[i] - h) > 0.21:
                    continue
                for k, v in vel.items():
                    out[k][h].append(float(np.hypot(*(xy[i] + (t[j] - t[i]) * v - xy[j]))))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--history", type=float, default=0.8, help="observed span [s]")
    ap.add_argument("--blend", type=float, default=0.5, help="share of the observed velocity")
    a = ap.parse_args(argv)
    res: dict = {"history_s": a.history, "blend": a.blend, "scenes": {}}
    for scene in ethucy.SCENES:
        err = scene_errors(scene, a.history, a.blend)
        row = {}
        for k, per in err.items():
            row[k] = {f"{h:g}s": [round(float(np.median(v)), 3),
                                  round(float(np.quantile(v, 0.9)), 3)] for h, v in per.items()}
        h = AHEAD_S[-1]
        row["growth90_mps"] = round(float(np.quantile(err["detector"][h], 0.9)) / h, 3)
        res["scenes"][scene] = row
        print(f"{scene:17s} " + " | ".join(
            f"{k}: " + " ".join(f"{m:.2f}/{q:.2f}" for m, q in row[k].values())
            for k in err) + f" | growth90 {row['growth90_mps']:.2f} m/s")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
