"""``mpc.decide``: the passing candidates of a step share ``mpc.step_iter_budget`` QP
iterations (the first up to ``max_iter``, later ones what is left, the rest skipped
once it is spent), and the fallbacks come in the order they win."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.mpc import activeset
from hawheel_core.mpc import controller as ctl
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command
from tests.mpc.test_qpsolve import _univ


def _steps(monkeypatch: pytest.MonkeyPatch, budget: int, frames: list) -> list[list[int]]:
    """Iterations of every QP solve, per step, of the 50-person loop among ``frames``."""
    solves: list[list[int]] = []
    orig = activeset.ActiveSetWorkspace.solve

    def solve(self, *args):
        r = orig(self, *args)
        if solves:  # not the warm-up solves of the setup
            solves[-1].append(r.iters)
        return r

    monkeypatch.setattr(activeset.ActiveSetWorkspace, "solve", solve)
    # the thesis's price of the soft gap, the loop's saturation of the turn rate
    # (``turn_row`` off) and a new threat's whole gap at once (``threat_gap_ramp`` 0):
    # the premise (over 20 % saved) was measured there (17 % with the row, 16 % with
    # the ramp)
    p = MpcParams(time_limit=10.0, step_iter_budget=budget, personal_gap_weight=1e4,
                  turn_row=False, threat_gap_ramp=0.0)
    vp = VehicleParams()
    c = np.array([7.5, 7.0]) + 3.0 * np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float)
    ws = ctl.make_controller(p, vp, np.column_stack([np.tile(c, (3, 1)), np.full(12, np.nan)]))
    pose = np.array([c[-1, 0], c[-1, 1], 0.0])
    for ped, vel in frames:
        solves.append([])
        out = ctl.controller_step(ws, pose, 0.0, ctl.Obstacles(ped_pos=ped, ped_vel=vel))
        if ws.decision is not None:
            assert ws.decision.n_qp == len(solves[-1])
        v, w = saturate_command(out.v, out.w, vp)
        ctl.notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
    monkeypatch.undo()
    return solves


@pytest.fixture(scope="module")
def frames() -> list:
    return _univ(120, MpcParams().tau)


def test_the_candidates_of_a_step_share_the_budget(monkeypatch: pytest.MonkeyPatch,
                                                   frames: list) -> None:
    free = _steps(monkeypatch, 0, frames)
    budget = 250
    over = [s for s in free if sum(s) > budget]
    assert len(over) >= 5  # without a budget, steps the budget would cut
    assert max(len(s) for s in free) >= 3  # fallbacks solved
    capped = _steps(monkeypatch, budget, frames)
    for s in capped:  # the first as it needs, then the rest of the budget at most
        assert sum(s) <= max(s[0], budget) if s else True
        if len(s) > 1:
            assert s[0] < budget  # nothing after a first that spent it
    assert sum(map(sum, capped)) < 0.8 * sum(map(sum, free))


def test_a_budget_of_one_iteration_solves_only_the_first(monkeypatch: pytest.MonkeyPatch,
                                                          frames: list) -> None:
    steps = _steps(monkeypatch, 1, frames[:60])
    assert all(len(s) <= 1 or s[0] == 0 for s in steps)
    assert any(len(s) == 1 and s[0] > 0 for s in steps)
