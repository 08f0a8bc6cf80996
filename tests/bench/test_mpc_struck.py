"""``benchmarks/mpc_struck.py``: the stage that set a step's command, and a contact's
class, on hand-made step records."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from hawheel_core.mpc import controller as ctl

ROOT = Path(__file__).resolve().parents[2]


def _mod():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    path = ROOT / "benchmarks" / "mpc_struck.py"
    spec = importlib.util.spec_from_file_location("mpc_struck", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def _step(**kw):
    u = np.array([0.3, 0.0])
    r = {"qp_u0": u, "safe_u0": u.copy(), "status": ctl.STATUS_OK, "v_max": 0.7}
    r.update(kw)
    return r


def test_the_last_stage_that_changed_the_command_labels_the_step():
    m = _mod()
    assert m.label(_step()) == "qp"
    assert m.label(_step(cap=0.5)) == "qp_capped"
    assert m.label(_step(wait=True, cap=0.5)) == "wait"
    assert m.label(_step(status=ctl.STATUS_VIOLATION, evade_on=True)) == "evade_qp"
    assert m.label(_step(status=ctl.STATUS_VIOLATION, evade_on=True,
                         safe_u0=np.array([0.0, 0.2]))) == "evade"
    # the stop beats the evasion's sample, the guards beat both, idle beats all
    assert m.label(_step(evade_on=True, stop=True, safe_u0=np.zeros(2))) == "evade_stop"
    assert m.label(_step(evade_on=True, stop=True, brake=True)) == "brake_guard"
    assert m.label(_step(brake=True, sweep=1)) == "sweep_guard"
    assert m.label(_step(sweep=1, fault=True)) == "fault_guard"
    assert m.label(_step(fault=True, idle=True)) == "idle"


def test_a_contact_is_classed_by_the_stage_of_its_slow_steps():
    m = _mod()
    rec = {"present_s": None, "at_rest": True, "stage_at": "evade_stop",
           "slow_stages": {"evade": 3, "evade_stop": 2}}
    assert m.classify(rec) == "rest_evade"
    assert m.classify({**rec, "at_rest": False}) == "slow_evade"
    assert m.classify({**rec, "slow_stages": {}}) == "moving_evade_stop"
    assert m.classify({**rec, "present_s": 0.4}) == "appeared"


def test_only_the_turn_of_slow_steps_counts_as_spinning():
    m = _mod()
    heading = np.radians([170.0, 180.0, -170.0, -150.0, -150.0])  # across the wrap
    speed = np.array([0.0, 0.05, 0.1, 0.5, 0.0])
    # 10 + 10 deg while slow, the 20 deg at 0.5 m/s not counted
    assert abs(m.spin_deg(heading, speed) - 20.0) < 1e-9
    assert m.spin_deg(heading[:1], speed[:1]) == 0.0
