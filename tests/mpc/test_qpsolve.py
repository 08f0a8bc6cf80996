"""``mpc.qpsolve``: a passing candidate warm-started from another candidate of the same
step (``fresh``, ``decide._Candidates.fresh``) gets the same answer as from its own
last solution, in no more iterations over a crowded loop."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core import datasets
from hawheel_core.mpc import activeset, decide
from hawheel_core.mpc import controller as ctl
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command


def _univ(steps: int, tau: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Positions and velocities of the recorded ``univ`` walkers in its densest window
    (as ``benchmarks/mpc_step.py``'s 50-person case)."""
    sc = datasets.load_scene("univ")
    t0 = datasets.densest_window(sc, steps * tau)
    tracks = datasets.tracks_in_window(sc, t0, steps * tau + 2 * tau)
    frames = []
    for k in range(steps):
        t = k * tau
        live = [tr for tr in tracks if tr.t[0] <= t and t + tau <= tr.t[-1]]
        p0 = np.array([[np.interp(t, tr.t, tr.xy[:, a]) for a in (0, 1)] for tr in live])
        p1 = np.array([[np.interp(t + tau, tr.t, tr.xy[:, a]) for a in (0, 1)] for tr in live])
        frames.append((p0.reshape(-1, 2), ((p1 - p0) / tau).reshape(-1, 2)))
    return frames


def _loop(monkeypatch: pytest.MonkeyPatch, fresh: bool, frames: list
          ) -> tuple[np.ndarray, int, int]:
    """Commands (steps, 2), QP iterations and candidate steps of a loop among ``frames``."""
    if not fresh:
        monkeypatch.setattr(decide._Candidates, "fresh", lambda self, fallback: None)
    iters = [0]
    orig = activeset.ActiveSetWorkspace.solve

    def solve(self, *args):
        r = orig(self, *args)
        iters[0] += r.iters
        return r

    monkeypatch.setattr(activeset.ActiveSetWorkspace, "solve", solve)
    p, vp = MpcParams(time_limit=10.0, step_iter_budget=0), VehicleParams()
    c = np.array([7.5, 7.0]) + 3.0 * np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float)
    ws = ctl.make_controller(p, vp, np.column_stack([np.tile(c, (3, 1)), np.full(12, np.nan)]))
    pose = np.array([c[-1, 0], c[-1, 1], 0.0])
    us, decided = [], 0
    for ped, vel in frames:
        out = ctl.controller_step(ws, pose, 0.0, ctl.Obstacles(ped_pos=ped, ped_vel=vel))
        decided += ws.decision is not None and ws.decision.n_qp > 2
        us.append(out.u)
        v, w = saturate_command(out.v, out.w, vp)
        ctl.notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
    monkeypatch.undo()
    return np.array(us), iters[0], decided


def test_fresh_warm_start_same_commands_fewer_iterations(monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    frames = _univ(120, MpcParams().tau)
    u_own, it_own, fallbacks = _loop(monkeypatch, False, frames)
    u_fresh, it_fresh, _ = _loop(monkeypatch, True, frames)
    assert fallbacks >= 10  # steps with fallback candidates (no side kept clear)
    np.testing.assert_allclose(u_fresh, u_own, rtol=0.0, atol=1e-6)
    assert it_fresh < 0.9 * it_own
