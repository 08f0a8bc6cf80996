"""``benchmarks/plan_overlap.py``: a plan's whole-chair clearance to walkers, against hand
computations, and the thesis's head-on corridor 6.1.5b checked with it."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hawheel_core.mpc import controller as ctl
from hawheel_core.params import VehicleParams

ROOT = Path(__file__).resolve().parents[2]
TAU, EPS, N = 0.2, 0.2, 20


def _mod():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location("plan_overlap",
                                                  ROOT / "benchmarks" / "plan_overlap.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, -2.5])
def test_a_walker_closing_on_a_chair_at_rest_loses_0_2_m_a_step(heading):
    # The chair rests at the origin facing `heading`; a walker 3 m ahead walks at it at
    # 1 m/s. Footprint 1.05 x 0.66 m about C: the front face 0.525 m ahead, so the
    # clearance at step k is 3 - 0.2 k - 0.525 - 0.25 (body radius) = 2.225 - 0.2 k,
    # -0.25 while its centre is inside, then 0.2 k - 3 - 0.525 - 0.25 past the rear.
    m = _mod()
    e = np.array([math.cos(heading), math.sin(heading)])
    p_pos = np.repeat((EPS * e)[None], N + 1, axis=0)  # P, eps ahead of C
    clr = m.plan_clearances(np.array([0.0, 0.0, heading]), np.zeros((N, 2)), p_pos,
                            (3.0 * e)[None], (-1.0 * e)[None], EPS, TAU, VehicleParams())
    k = np.arange(N + 1)
    np.testing.assert_allclose(clr[:13], 2.225 - 0.2 * k[:13], atol=1e-12)
    np.testing.assert_allclose(clr[13:18], -0.25, atol=1e-12)  # its centre inside
    np.testing.assert_allclose(clr[18:], 0.2 * k[18:] - 3.775, atol=1e-12)  # out the rear
    assert m.first_overlap(clr, N) == 12  # 2.225 - 2.4 < -0.005; step 11 is 0.025 clear
    assert m.first_overlap(clr, 11) is None


def test_the_plan_is_driven_with_its_own_headings():
    # P moves sideways at 0.2 m/s (w = 1 rad/s at eps 0.2): after one step the chair has
    # turned 0.2 rad about the new C = P - eps e; a walker standing at the corner's new
    # place is touched then and not before.
    m = _mod()
    vp = VehicleParams()
    u = np.tile([0.0, 0.2], (N, 1))
    p_pos = np.array([EPS, 0.0]) + TAU * np.arange(N + 1)[:, None] * np.array([0.0, 0.2])
    th1 = 0.2
    c1 = p_pos[1] - EPS * np.array([math.cos(th1), math.sin(th1)])
    corner = c1 + np.array([[math.cos(th1), -math.sin(th1)],
                            [math.sin(th1), math.cos(th1)]]) @ np.array([0.525, 0.33])
    walker = corner + 0.25 * np.array([math.cos(0.7), math.sin(0.7)])  # touching it
    clr = m.plan_clearances(np.zeros(3), u, p_pos, walker[None], np.zeros((1, 2)), EPS,
                            TAU, vp)
    assert clr[0] > 0.01
    assert abs(clr[1]) < 1e-9


def test_summary_counts_accepted_overlaps_before_the_contact():
    m = _mod()
    rec = [{"status": ctl.STATUS_OK, "overlap_k": None, "min_clr": 1.0}] * 10
    rec += [{"status": ctl.STATUS_VIOLATION, "overlap_k": 2, "min_clr": -0.1},
            {"status": ctl.STATUS_SLACK, "overlap_k": 3, "min_clr": -0.05}]
    s = m.summarise(rec, TAU, contact_t=2.6)
    assert s["overlaps"] == {"slack": 1, "violation": 1}
    assert s["accepted_overlaps"] == 1 and s["first_accepted_t"] == 2.2
    assert s["accepted_before_contact"]
    assert not m.summarise(rec, TAU, contact_t=5.0)["accepted_before_contact"]  # 2.8 s before
    assert not m.summarise(rec[:11], TAU, contact_t=2.6)["accepted_before_contact"]


def test_6_1_5b_every_accepted_plan_keeps_the_whole_chair_clear_for_a_second():
    """The thesis's head-on corridor at the defaults: no plan the controller executes
    unchanged puts the footprint into the walker within the next second."""
    m = _mod()
    r = m.run_scenario(ROOT / "scenarios" / "thesis" / "6_1_5b.yaml", {}, m.NEAR_STEPS)
    assert r["outcome"] == "success" and r["contact_t"] is None
    assert r["steps"] > 40
    assert r["accepted_overlaps"] == 0, r
