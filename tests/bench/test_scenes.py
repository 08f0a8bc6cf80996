"""Scene generators: deterministic per seed, and the geometry each one promises."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.bench import ethucy
from hawheel_core.bench.scenes import SUITES, make_scene
from hawheel_core.params import BODY_RADIUS_M, VehicleParams


def _arrays(scene) -> list[np.ndarray]:
    w = scene.world
    out = [w.robot.pose, scene.goal, scene.human_goals, scene.human_v_pref]
    for p in w.pedestrians:
        out.append(p.position)
        if p.track is not None:
            out += [p.track.t, p.track.xy]
    return out


@pytest.mark.parametrize("suite", list(SUITES))
def test_generators_are_deterministic_per_seed(suite: str) -> None:
    a, b, c = make_scene(suite, 7), make_scene(suite, 7), make_scene(suite, 8)
    assert a.label == b.label
    for x, y in zip(_arrays(a), _arrays(b), strict=True):
        np.testing.assert_array_equal(x, y)
    xa, xc = _arrays(a), _arrays(c)
    assert len(xa) != len(xc) or any(
        x.shape != y.shape or not np.array_equal(x, y) for x, y in zip(xa, xc, strict=True))


def test_circle_crossing_follows_crowdnav() -> None:
    r_chair = VehicleParams().circumradius
    for seed in range(20):
        s = make_scene("circle", seed)
        starts = np.array([p.position for p in s.world.pedestrians])
        assert starts.shape == (5, 2)
        np.testing.assert_allclose(s.human_goals, -starts)  # antipodes
        dev = np.abs(np.linalg.norm(starts, axis=1) - 4.0)
        assert dev.max() <= 0.5 * np.sqrt(2) + 1e-9  # +-0.5 m noise per axis
        pts = np.vstack([starts, s.human_goals])
        d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        same = np.abs(np.arange(10)[:, None] - np.arange(10)[None]) % 5 == 0
        assert d[~same].min() >= 2 * BODY_RADIUS_M + 0.2 - 1e-9
        for c in ([0.0, -4.0], [0.0, 4.0]):
            assert np.linalg.norm(pts - c, axis=1).min() >= r_chair + BODY_RADIUS_M + 0.2 - 1e-9
        np.testing.assert_allclose(s.world.robot.pose, [0.0, -4.0, np.pi / 2])
        assert s.see_robot
    assert not make_scene("circle_blind", 0).see_robot


def test_square_crossing_humans_change_side() -> None:
    for seed in range(20):
        s = make_scene("square", seed)
        starts = np.array([p.position for p in s.world.pedestrians])
        assert np.all(np.sign(starts[:, 0]) == -np.sign(s.human_goals[:, 0]))
        assert np.all(np.abs(starts) <= 5.0) and np.all(np.abs(s.human_goals) <= 5.0)


def test_corridor_and_doorway() -> None:
    for seed in range(10):
        c = make_scene("corridor", 2 * seed)
        assert c.label.startswith("corridor")
        starts = np.array([p.position for p in c.world.pedestrians])
        assert np.all(np.abs(starts[:, 1]) < 1.75 - BODY_RADIUS_M)
        # four come the other way
        assert np.sum(c.human_goals[:, 0] < starts[:, 0]) == 4
        d = make_scene("corridor", 2 * seed + 1)
        assert d.label.startswith("doorway")
        starts = np.array([p.position for p in d.world.pedestrians])
        # each start-goal line crosses the wall x = 5 inside the 1.5 m door
        a = (5.0 - starts[:, 0]) / (d.human_goals[:, 0] - starts[:, 0])
        y = starts[:, 1] + a * (d.human_goals[:, 1] - starts[:, 1])
        assert np.all((a > 0) & (a < 1)) and np.all(np.abs(y) < 0.75 - BODY_RADIUS_M)


def test_densest_window_brute_force() -> None:
    # tracks: A over [0, 10], B over [4, 8], C over [20, 30]; window 4 s
    t = np.r_[np.arange(0, 10.01, 0.4), np.arange(4, 8.01, 0.4), np.arange(20, 30.01, 0.4)]
    ids = np.r_[np.zeros(26), np.ones(11), np.full(26, 2)].astype(int)
    xy = np.stack([t, np.zeros_like(t)], axis=1)  # everyone walks along +x at 1 m/s
    w = ethucy.densest_window(ethucy.Tracks(t=t, ids=ids, xy=xy), "toy", length=4.0)
    assert 3.9 <= w.t0 <= 4.1  # A and B together over [4, 8]
    assert w.mean_count == pytest.approx(2.0)
    np.testing.assert_allclose(np.abs(w.flow), [1.0, 0.0], atol=1e-9)


def test_ethucy_crossing_geometry() -> None:
    seen = set()
    for seed in range(24):
        s = make_scene("ethucy", seed)
        name, direction = s.label.split()
        seen.add((name, direction))
        start = s.world.robot.pose[:2]
        assert np.linalg.norm(s.goal - start) == pytest.approx(6.0)
        win = ethucy.scene_window(name)
        axis = (s.goal - start) / 6.0
        cos = abs(float(axis @ win.flow))
        assert cos == pytest.approx(1.0 if direction.startswith("along") else 0.0, abs=1e-9)
        assert all(p.behaviour == "replay" for p in s.world.pedestrians)
        assert not s.see_robot
    assert len(seen) == 24  # every scene in every direction once


def test_unknown_suite_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown suite"):
        make_scene("triangle", 0)


def test_shared_loader_and_private_reader_agree(tmp_path) -> None:
    a = ethucy.load_scene("zara1")
    b = ethucy.read_csv(ethucy.data_dir() / "zara1.csv")
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.ids, b.ids)
    np.testing.assert_allclose(a.xy, b.xy)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,ped_id,x,y\n0.0,1,2.0,3.0\n0.4,1,oops,3.0\n")
    with pytest.raises(ValueError, match="bad.csv:3"):
        ethucy.read_csv(bad)


def _track_at(track, t: float) -> np.ndarray | None:
    if track.t[0] > t or track.t[-1] < t:
        return None
    return np.array([np.interp(t, track.t, track.xy[:, 0]), np.interp(t, track.t, track.xy[:, 1])])


def test_no_ethucy_seed_starts_with_a_person_at_the_chair() -> None:
    """All 96 seeds: every person present in the first second keeps 0.1 m from the
    standing chair's footprint (``_free_start``; the univ_students001 along- seeds 9, 33,
    57 and 81 started inside someone before the crossing could shift along its axis)."""
    from hawheel_core.collision import point_footprint_distance

    shifted = []
    for seed in range(96):
        s = make_scene("ethucy", seed)
        pose, vp = s.world.robot.pose, s.world.robot.vehicle
        for t in (0.0, 0.4, 1.0):
            pts = [p for p in (_track_at(q.track, t) for q in s.world.pedestrians) if p is not None]
            if pts:
                gap = point_footprint_distance(pose, vp, np.array(pts)) - BODY_RADIUS_M
                assert gap.min() >= 0.1, (seed, s.label, t, gap.min())
        assert np.linalg.norm(s.goal - pose[:2]) == pytest.approx(6.0)
        # the frame's origin is the window's centre: unshifted, the goal is 3 m past it
        if abs(np.linalg.norm(s.goal) - 3.0) > 1e-6:
            shifted.append(seed)
    assert shifted == [9, 33, 57, 81]  # only where no start time of the window was free
