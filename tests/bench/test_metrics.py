"""Benchmark metrics on hand-made traces against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core.bench.metrics import bootstrap_ci, clearances, fault_shares, trace_metrics
from hawheel_core.trace import Contact, ContactKind, Fault

L, W = 1.05, 0.66  # footprint: front 0.525 m ahead of C, sides 0.33 m


def _straight(n: int = 11):
    t = 0.2 * np.arange(n)
    pose = np.stack([0.1 * np.arange(n), np.zeros(n), np.zeros(n)], axis=1)  # 0.5 m/s along x
    return t, pose, np.full(n, 0.5), np.zeros(n)


def test_clearance_hand_values() -> None:
    pose = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2]])
    ped = np.array([[[2.0, 0.0], [0.0, 1.0]], [[2.0, 0.0], [0.0, 1.0]]])
    g = clearances(pose, ped, L, W)
    # ahead: 2 - 0.525 - 0.25; beside: 1 - 0.33 - 0.25; rotated by 90 deg the roles swap
    np.testing.assert_allclose(g, [[1.225, 0.42], [2 - 0.33 - 0.25, 1 - 0.525 - 0.25]])
    corner = clearances(np.zeros((1, 3)), np.array([[[0.525 + 0.3, 0.33 + 0.4]]]), L, W)
    assert corner[0, 0] == pytest.approx(0.5 - 0.25)


def test_straight_approach_hand_values() -> None:
    t, pose, v, w = _straight()
    # one pedestrian standing 2 m ahead of the start, one never present
    ped = np.stack([np.tile([2.0, 0.0], (11, 1)), np.full((11, 2), np.nan)], axis=1)
    m = trace_metrics(t, pose, v, w, ped, outcome="success", end_t=2.0, length=L, width=W)
    assert (m["success"], m["collision"], m["timeout"]) == (1.0, 0.0, 0.0)
    assert m["time_to_goal_s"] == 2.0
    assert m["path_length_m"] == pytest.approx(1.0)
    # gap_k = 2 - 0.1 k - 0.525 - 0.25 = 1.225 - 0.1 k
    assert m["min_dist_m"] == pytest.approx(0.225)
    assert m["personal_space_frac"] == pytest.approx(10 / 11)  # k = 1..10 below 1.2
    assert m["intimate_space_frac"] == pytest.approx(3 / 11)  # k = 8, 9, 10 below 0.45
    assert m["discomfort_frac"] == 0.0
    # from rest to 0.5 m/s in the first step: A_0 = 2.5, J_1 = -12.5, all else 0
    assert m["accel_peak"] == pytest.approx(2.5)
    assert m["accel_rms"] == pytest.approx(2.5 / math.sqrt(11))
    assert m["jerk_peak"] == pytest.approx(12.5)
    assert m["jerk_rms"] == pytest.approx(12.5 / math.sqrt(10))
    assert m["speed_violation_frac"] == 0.0
    assert math.isnan(m["solve_ms_p99"])


def test_turn_counts_as_acceleration_and_speed_violation() -> None:
    t = np.array([0.0, 0.2])
    pose = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, np.pi / 2]])
    m = trace_metrics(t, pose, np.array([0.5, 0.5]), np.array([0.0, 1.0]), np.zeros((2, 0, 2)),
                      outcome="timeout", end_t=0.4, length=L, width=W, start_speed=0.5,
                      v_max=0.5, eps=0.2)
    # V turns from (0.5, 0) to (0, 0.5) in 0.2 s: |A| = 0.5 sqrt 2 / 0.2
    assert m["accel_peak"] == pytest.approx(0.5 * math.sqrt(2) / 0.2)
    assert m["speed_violation_frac"] == 0.5  # P speed sqrt(0.25 + 0.04) > 0.5 on step 1
    assert math.isnan(m["time_to_goal_s"]) and m["timeout"] == 1.0
    assert math.isnan(m["collision_speed"])
    assert math.isnan(m["min_dist_m"]) and m["intimate_space_frac"] == 0.0


def test_contact_state_row_holds_no_new_command() -> None:
    # 0.5 m/s, braking to 0.3 m/s at step 4, then the loop's contact state 0.05 s later
    # (sim.py: the touching sub-step's pose with the step's command, turned a little)
    t, pose, v, w = _straight(5)
    v[4] = 0.3
    full = trace_metrics(t, pose, v, w, np.zeros((5, 0, 2)), outcome="collision", end_t=0.85,
                         length=L, width=W, start_speed=0.5)
    t6 = np.r_[t, 0.85]
    pose6 = np.vstack([pose, [0.415, 0.0, 0.05]])
    cut = trace_metrics(t6, pose6, np.r_[v, 0.3], np.r_[w, 1.0], np.zeros((6, 0, 2)),
                        outcome="collision", end_t=0.85, length=L, width=W, start_speed=0.5)
    # A_4 = -0.2 / 0.2 = -1, J_4 = -5, J_5 = +5: the contact row (dt 0.05) would add
    # |J_5| of ~1 / 0.05 = 20 m/s^3
    assert full["jerk_peak"] == pytest.approx(5.0)
    for key in ("accel_peak", "accel_rms", "jerk_peak", "jerk_rms"):
        assert cut[key] == pytest.approx(full[key]), key
    assert cut["collision_speed"] == pytest.approx(0.3)


def test_mpc_step_times_and_infeasible_steps() -> None:
    t, pose, v, w = _straight(5)
    ms = np.array([1.0, 2.0, 3.0, 4.0, 100.0])
    m = trace_metrics(t, pose, v, w, np.zeros((5, 0, 2)), outcome="collision", end_t=0.8,
                      length=L, width=W, solve_ms=ms, status=np.array([0, 2, 3, 1, 0]),
                      status_names=("ok", "slack", "violation", "failed"))
    assert m["collision"] == 1.0
    assert m["collision_speed"] == 0.5
    assert m["solve_ms_median"] == 3.0
    assert m["solve_ms_p99"] == pytest.approx(np.percentile(ms, 99))
    assert m["infeasible_steps"] == 2.0


def test_bootstrap_interval() -> None:
    mean, lo, hi, n = bootstrap_ci(np.full(10, 0.3))
    assert (mean, lo, hi, n) == (pytest.approx(0.3), pytest.approx(0.3), pytest.approx(0.3), 10)
    x = np.r_[np.ones(300), np.zeros(700), np.nan]
    mean, lo, hi, n = bootstrap_ci(x)
    assert n == 1000 and mean == pytest.approx(0.3)
    half = 1.96 * math.sqrt(0.3 * 0.7 / 1000)  # the normal approximation
    assert lo == pytest.approx(0.3 - half, abs=0.006)
    assert hi == pytest.approx(0.3 + half, abs=0.006)
    assert all(math.isnan(v) for v in bootstrap_ci(np.array([np.nan]))[:3])


def test_fault_shares_label_an_episode_by_its_worst_contact() -> None:
    def cs(*faults: Fault) -> tuple[Contact, ...]:
        return tuple(Contact(t=1.0, kind=ContactKind.PEDESTRIAN, index=0, name="a", fault=f,
                             chair_speed=0.3, other_speed=0.0) for f in faults)

    keys = ("collision_at_fault", "collision_unseen", "collision_struck",
            "collision_at_fault_any")
    cases = {(): (0, 0, 0, 0), (Fault.STRUCK,): (0, 0, 1, 0),
             (Fault.UNSEEN, Fault.STRUCK): (0, 1, 0, 1),
             (Fault.STRUCK, Fault.AT_FAULT, Fault.UNSEEN): (1, 0, 0, 1)}
    for faults, want in cases.items():
        got = fault_shares(cs(*faults))
        assert tuple(got[k] for k in keys) == want, faults
