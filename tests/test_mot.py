"""CLEAR-MOT against hand-worked frames."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import api, mot
from hawheel_core.scenario import load_world


def _f(g, gp, gv, h, hp, hv):
    return (np.array(g), np.array(gp, float).reshape(-1, 2), np.array(gv, float).reshape(-1, 2),
            np.array(h), np.array(hp, float).reshape(-1, 2), np.array(hv, float).reshape(-1, 2))


def _frames():
    z = [0.0, 0.0]
    return [
        # o1, o2 matched to a (0.1), b (0.2)
        _f([1, 2], [[0, 0], [2, 0]], [z, z], [10, 11], [[0.1, 0], [2, 0.2]], [[1, 0], z]),
        # a at 0.3, b at 0, c far: one FP
        _f([1, 2], [[0.1, 0], [2.1, 0]], [z, z], [10, 11, 12], [[0.4, 0], [2.1, 0], [5, 5]],
           [z, [0, 1], z]),
        # o2 gone; o1 now matched to b: one identity switch (d 0.05)
        _f([1], [[0.2, 0]], [z], [11], [[0.25, 0]], [z]),
        # b kept (0.2 <= 0.5) though a sits on o1: a is an FP, no switch
        _f([1], [[0.3, 0]], [z], [11, 10], [[0.5, 0], [0.3, 0]], [z, z]),
        # nothing seen: one miss
        _f([1], [[0.4, 0]], [z], [], [], []),
    ]


def test_clear_mot_hand_worked():
    r = mot.clear_mot(_frames())
    assert (r.gt, r.matches, r.misses, r.false_positives, r.id_switches) == (7, 6, 1, 2, 1)
    assert r.mota == pytest.approx(1 - 4 / 7)
    assert r.motp_m == pytest.approx((0.1 + 0.2 + 0.3 + 0.0 + 0.05 + 0.2) / 6)
    assert r.pos_rmse_m == pytest.approx(np.sqrt((0.01 + 0.04 + 0.09 + 0.0025 + 0.04) / 6))
    assert r.vel_rmse_mps == pytest.approx(np.sqrt(2 / 6))


def test_perfect_tracking_and_empty():
    fr = [_f([1, 2], [[0, 0], [1, 1]], [[1, 0], [0, 1]], [5, 6], [[0, 0], [1, 1]],
             [[1, 0], [0, 1]])] * 3
    r = mot.clear_mot(fr)
    assert r.mota == 1.0 and r.motp_m == 0.0 and r.id_switches == 0 and r.vel_rmse_mps == 0.0
    e = mot.clear_mot([])
    assert e.mota is None and e.motp_m is None and e.as_dict()["id_switches"] == 0


def test_swap_of_two_tracks_is_two_switches():
    z = [0.0, 0.0]
    fr = [_f([1, 2], [[0, 0], [1, 0]], [z, z], [5, 6], [[0, 0], [1, 0]], [z, z]),
          _f([1, 2], [[0, 0], [1, 0]], [z, z], [6, 5], [[0, 0], [1, 0]], [z, z])]
    r = mot.clear_mot(fr)
    assert r.id_switches == 2 and r.mota == pytest.approx(1 - 2 / 4)


def test_run_json_has_perception_figures():
    path = Path(__file__).resolve().parents[1] / "scenarios" / "thesis" / "6_1_3.yaml"
    w = load_world(path)
    m0 = api.run_metrics(api.run_closed_loop(w, rng=np.random.default_rng(0)), w)
    assert "perception" not in m0
    w = dataclasses.replace(w, sim=dataclasses.replace(w.sim, perception=True))
    m = api.run_metrics(api.run_closed_loop(w, rng=np.random.default_rng(0)), w)
    p = m["perception"]
    assert set(p) >= {"mota", "motp_m", "id_switches", "pos_rmse_m", "vel_rmse_mps"}
    assert p["gt"] > 0 and p["mota"] > 0.9 and p["id_switches"] == 0
    assert p["vel_rmse_mps"] < 0.2 and p["motp_m"] < 0.05


def test_ground_truth_is_the_people_in_view():
    from hawheel_core.scenario import load_world as lw
    w = lw(Path(__file__).resolve().parents[1] / "scenarios" / "thesis" / "6_1_5b.yaml")
    pose = np.array([1.5, 5.0, 0.0])             # corridor between walls y 3.55-3.75, 6.25-6.45
    people = np.array([[4.0, 5.0], [4.0, 2.5], [4.0, 7.5], [13.0, 5.0], [np.nan, np.nan],
                       [4.0, 3.95]])
    # in the corridor: seen; behind either wall: not; beyond 10 m: not; absent: not;
    # 0.2 m off the wall face: seen
    assert mot.in_view(pose, people, w).tolist() == [True, False, False, False, False, True]
