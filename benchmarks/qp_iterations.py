"""Active-set iterations per QP on recorded QPs (load-free: iterations, not time).

``--record FILE``: runs ``mpc_step.py``'s 50-person ``univ`` loop (``--steps``, no QP
wall cap) and stores every active-set QP (factor, rows, bounds, warm start, the
answer and its iterations) in an npz. ``--replay FILE``: solves the stored QPs again
through the current kernels (``mpc.askernel``) and prints iterations mean / median /
p99 / max and the largest difference in x from the stored answers, so two solver
versions compare on the same QPs. Last line: one JSON object.

    python benchmarks/qp_iterations.py --record /tmp/univ_qps.npz [--steps 300]
    python benchmarks/qp_iterations.py --replay /tmp/univ_qps.npz
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hawheel_core.mpc import askernel as kern  # noqa: E402
from hawheel_core.mpc.activeset import ActiveSetWorkspace, mv_buffers  # noqa: E402
from hawheel_core.params import MpcParams  # noqa: E402


def record(path: str, steps: int) -> dict:
    """Run the 50-person loop with every solve recorded; the recorded iterations."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import mpc_step  # noqa: PLC0415 - the benchmark's loop

    from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S  # noqa: PLC0415

    out: dict = {}
    setups: dict = {}
    n_qp = 0
    orig = ActiveSetWorkspace.solve

    def solve(ws: ActiveSetWorkspace, max_iter: int | None = None):
        nonlocal n_qp
        key = id(ws._fac.Linv)
        if key not in setups:
            s = setups[key] = len(setups)
            out.update({f"S{s}_Linv": ws.Linv.copy(), f"S{s}_x0": ws.x0_map.copy(),
                        f"S{s}_ip": ws._indptr.copy(), f"S{s}_ix": ws._indices.copy(),
                        f"S{s}_prev": ws._prev.copy()})
        res = orig(ws, max_iter)
        cap = ws.max_iter if max_iter is None else max(0, min(ws.max_iter, max_iter))
        pre = f"q{n_qp}_"
        out.update({pre + "s": np.array(setups[key]), pre + "data": ws._data.copy(),
                    pre + "q": ws.q.copy(), pre + "l": ws.l.copy(), pre + "u": ws.u.copy(),
                    pre + "wy": ws._wy.copy(), pre + "uw": np.array(ws._use_warm),
                    pre + "cap": np.array(cap), pre + "tol": np.array(ws.tol),
                    pre + "x": res.x.copy(), pre + "status": np.array(res.status),
                    pre + "iters": np.array(res.iters)})
        n_qp += 1
        return res

    ActiveSetWorkspace.solve = solve  # type: ignore[method-assign]
    try:
        mpc_step.run_univ(steps, replace(MpcParams(), time_limit=DETERMINISTIC_QP_TIME_S))
    finally:
        ActiveSetWorkspace.solve = orig  # type: ignore[method-assign]
    out["n"] = np.array(n_qp)
    np.savez_compressed(path, **out)
    return {"qps": n_qp, "iters": np.array([int(out[f"q{i}_iters"]) for i in range(n_qp)])}


def replay(path: str) -> dict:
    """Solve the stored QPs with the current kernels: iterations and x differences."""
    d = np.load(path)
    iters, dx = [], 0.0
    for i in range(int(d["n"])):
        s = int(d[f"q{i}_s"])
        linv = d[f"S{s}_Linv"]
        n = linv.shape[0]
        prev = (d[f"S{s}_prev"].astype(np.int64) if f"S{s}_prev" in d
                else np.full(n, -1, dtype=np.int64))  # recorded before the chains
        T = np.eye(n)
        for c in range(n):
            if prev[c] >= 0:
                T[c] += T[prev[c]]
        fac = kern.factor(np.ascontiguousarray(linv), np.ascontiguousarray(linv.T),
                          np.ascontiguousarray(d[f"S{s}_x0"]), np.ascontiguousarray(T @ linv.T))
        l = np.array(d[f"q{i}_l"], dtype=float)  # noqa: E741 - the QP's name
        m = len(l)
        ip, ix = d[f"S{s}_ip"].astype(np.int64), d[f"S{s}_ix"].astype(np.int64)
        rows = kern.Rows(ip, ix, np.array(d[f"q{i}_data"], dtype=float),
                         np.array(d[f"q{i}_q"], dtype=float), l,
                         np.array(d[f"q{i}_u"], dtype=float), prev, *mv_buffers(ip))
        kern.product_form_entry(rows)
        work = kern.Work(np.zeros((n, n)), np.zeros((n, n)), np.zeros(n + 1),
                         np.zeros(n + 1, dtype=np.int64), np.zeros(n + 1), np.zeros(n),
                         np.zeros((3, m)), np.zeros((5, n)), np.zeros(8, dtype=np.int64),
                         np.zeros(8), np.zeros(2 * n + 1), np.zeros(m, dtype=np.int64))
        tol = float(d[f"q{i}_tol"])
        kern.seed_entry(rows, fac, np.array(d[f"q{i}_wy"], dtype=float),
                        bool(d[f"q{i}_uw"]), tol, work)
        st = kern.iterate_entry(rows, fac, tol, int(d[f"q{i}_cap"]), 2**62, work)
        iters.append(int(work.istate[kern.I_ITERS]))
        if st == kern.K_SOLVED and str(d[f"q{i}_status"]) == "solved":
            dx = max(dx, float(np.max(np.abs(work.x - d[f"q{i}_x"]))))
    return {"qps": len(iters), "iters": np.array(iters), "max_dx": dx}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--record", metavar="FILE")
    g.add_argument("--replay", metavar="FILE")
    ap.add_argument("--steps", type=int, default=300)
    a = ap.parse_args(argv)
    r = record(a.record, a.steps) if a.record else replay(a.replay)
    it = r.pop("iters")
    r.update(iters_mean=round(float(it.mean()), 2), iters_median=float(np.median(it)),
             iters_p99=round(float(np.percentile(it, 99)), 1), iters_max=int(it.max()),
             iters_sum=int(it.sum()))
    print(f"{r['qps']} QPs: iterations mean {r['iters_mean']} median {r['iters_median']:.0f} "
          f"p99 {r['iters_p99']:.0f} max {r['iters_max']}", file=sys.stderr)
    print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
