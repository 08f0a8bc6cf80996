"""Scene calls the renderer makes for a world, a plan and a trace (recording scene),
and one round on a real ViserServer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hawheel_core.pedestrian import virtual_boxes
from tests.workbench.fakes import FakeMap, RecordingScene, fake_plan, fake_trace, fake_world
from workbench.render import HIDDEN, RAY_STRIDE, SceneRenderer


@pytest.fixture()
def rendered() -> tuple[RecordingScene, SceneRenderer]:
    scene = RecordingScene()
    r = SceneRenderer(scene, scene.atomic)
    r.show_world(fake_world(), FakeMap())
    return scene, r


def test_world_makes_one_node_per_kind(rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    scene, _ = rendered
    kinds = {name: kind for kind, name in scene.calls}
    assert {"/floor", "/walls", "/obstacles", "/crowds/outline", "/chair", "/peds/figures",
            "/peds/boxes", "/goals/g0", "/goals/g1", "/goals/region"} <= set(scene.live)
    assert [n for k, n in scene.calls if n == "/walls"] == ["/walls"]  # all walls: one mesh
    assert kinds["/walls"] == "add_mesh_simple" and kinds["/chair"] == "add_glb"
    assert kinds["/peds/figures"] == "add_batched_meshes_simple"
    walls = scene.live["/walls"]
    assert len(walls.args[0]) == 2 * (4 + 4 + 6)  # floor and top ring of each polygon
    floor = scene.live["/floor"]
    img, w, h = floor.args
    assert img.shape == (100, 100, 3) and (w, h) == pytest.approx((10.0, 10.0))
    assert img[80, 60, 0] < img[50, 20, 0]  # the crowd cell is darker than free floor


def test_pedestrians_and_boxes_at_start(rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    scene, _ = rendered
    world = fake_world()
    figs = scene.live["/peds/figures"]
    assert np.allclose(figs.batched_positions[:, :2], [p.position for p in world.pedestrians])
    boxes = scene.live["/peds/boxes"].points
    R, n = world.mpc.ped_radius, world.mpc.ped_sides
    assert boxes.shape == (3 * n, 2, 3)
    # every moving pedestrian has one vertex along its velocity (thesis 3.2.2)
    for j, p in enumerate(world.pedestrians):
        first = boxes[j * n, 0, :2]
        d = first - p.position
        assert np.linalg.norm(d) == pytest.approx(R, rel=1e-5)
        v = p.velocity / np.linalg.norm(p.velocity)
        assert np.allclose(d / R, v, atol=1e-5)


def test_plan_tree_is_one_segments_node(rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    scene, r = rendered
    plan = fake_plan(n_tree=20_000)
    before = len(scene.calls)
    r.show_plan(plan)
    tree = scene.live["/plan/tree"]
    assert tree.kind == "add_line_segments" and tree.points.shape == (20_000, 2, 3)
    assert np.allclose(tree.points[..., :2], plan.tree_segments, atol=1e-5)
    path = scene.live["/plan/path"].points
    assert np.allclose(path[:, 0, :2], plan.samples[:-1, 1:3], atol=1e-5)
    assert scene.live["/plan/waypoints"].kwargs["precision"] == "float32"
    r.show_plan(fake_plan(n_tree=10, seed=1))  # in place: no new nodes
    assert len(scene.calls) == before + 3
    assert scene.live["/plan/tree"].points.shape == (10, 2, 3)


def test_trace_frames_interpolate_and_update_in_place(
        rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    scene, r = rendered
    tr = fake_trace(K=60, J=3, beams=30)
    r.set_trace(tr)
    n_calls = len(scene.calls)
    k = r.show_time(2.1)  # between steps 10 (t = 2.0) and 11 (t = 2.2)
    assert k == 10
    chair = scene.live["/chair"]
    expect = tr.pose[10, :2] + 0.5 * (tr.pose[11, :2] - tr.pose[10, :2])
    assert np.allclose(chair.position[:2], expect)
    assert np.allclose(chair.wxyz, [np.cos(0.1), 0, 0, np.sin(0.1)])
    figs = scene.live["/peds/figures"].batched_positions
    assert np.allclose(figs[:, :2], 0.5 * (tr.ped_pos[10] + tr.ped_pos[11]), atol=1e-5)
    # pedestrian 0 stands still: its box faces the robot (one vertex on the robot line)
    boxes = scene.live["/peds/boxes"].points
    n = 4
    d = tr.ped_pos[10, 0] - tr.pose[10, :2]
    phi = np.arctan2(d[1], d[0])
    ref = virtual_boxes(figs[:1, :2], fake_world().mpc.ped_radius, n, np.array([phi]))[0]
    assert np.allclose(boxes[:n, 0, :2], ref, atol=1e-5)
    hits = scene.live["/lidar/hits"]
    assert hits.kwargs["precision"] == "float32"
    assert np.allclose(hits.points[:, :2], tr.lidar_hits[10].reshape(-1, 2), atol=1e-5)
    assert len(scene.live["/lidar/rays"].points) == 2 * len(range(0, 30, RAY_STRIDE))
    hz = scene.live["/mpc/horizon"].points
    assert np.allclose(hz[:, 0, :2], tr.predicted[10, :-1], atol=1e-5)
    r.show_time(5.0)
    assert len(scene.calls) == n_calls  # frames only assign properties


def test_absent_replayed_pedestrian_is_hidden(
        rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    scene, r = rendered
    tr = fake_trace(K=10, J=2)
    pos = tr.ped_pos.copy()
    pos[:, 1] = np.nan
    object.__setattr__(tr, "ped_pos", pos)
    r.set_trace(tr)
    r.show_time(0.5)
    figs = scene.live["/peds/figures"].batched_positions
    assert np.allclose(figs[1], HIDDEN) and np.all(np.isfinite(figs))
    assert np.allclose(scene.live["/peds/boxes"].points[4:], HIDDEN)


def test_real_server_accepts_every_node() -> None:
    import viser

    from workbench.render import setup_scene

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        setup_scene(server.scene)
        r = SceneRenderer(server.scene, server.atomic)
        r.show_world(fake_world(), FakeMap())
        r.show_plan(fake_plan())
        r.set_trace(fake_trace())
        r.show_time(1.0)
        r.show_draft([(1, 1), (2, 1), (2, 2)], closed=True)
        assert r.nodes["/plan/tree"].points.shape == (500, 2, 3)
        assert r.nodes["/lidar/hits"].points.dtype == np.float32
    finally:
        server.stop()


def test_cursor_from_many_tabs_at_once_on_a_real_server() -> None:
    """Eight threads show the cursor at once on a fresh renderer: each node is made
    once and every update lands (viser removes the first of two nodes with one name,
    so an unlocked check-then-create fails here in every trial)."""
    import sys
    import threading

    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter allows
    try:
        for _ in range(5):
            r = SceneRenderer(server.scene, server.atomic, parts="moving")
            barrier, errors = threading.Barrier(8), []

            def tab(i: int, r: SceneRenderer = r, barrier: threading.Barrier = barrier,
                    errors: list = errors) -> None:
                barrier.wait()
                try:
                    for j in range(3):
                        r.show_cursor((1.0 + i, 2.0 + j))
                except Exception as exc:  # a removed handle, as before the lock
                    errors.append(exc)

            threads = [threading.Thread(target=tab, args=(i,)) for i in range(8)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            assert errors == []
            assert r.nodes["/cursor/cross"].points.shape == (2, 2, 3)
    finally:
        sys.setswitchinterval(old)
        server.stop()


def test_hidden_layer_stays_hidden_across_updates(
        rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    scene, r = rendered
    r.show_plan(fake_plan())
    r.set_layer("/plan/tree", False)
    assert not scene.live["/plan/tree"].visible
    r.show_plan(fake_plan(seed=3))
    assert not scene.live["/plan/tree"].visible and scene.live["/plan/path"].visible
    r.set_layer("/plan/tree", True)
    assert scene.live["/plan/tree"].visible
    r.set_trace(fake_trace())
    r.set_layer("/lidar", False)
    r.show_time(3.0)
    assert not scene.live["/lidar/hits"].visible and not scene.live["/lidar/rays"].visible


def test_beams_without_a_return_draw_no_ray_and_no_hit() -> None:
    """Issue 18 item 6: a NaN end point was hidden per component, so z stayed and the
    beam was drawn to (0, 0) through the walls."""
    tr = fake_trace(K=5, beams=16)
    hits = tr.lidar_hits.copy()
    hits[:, :, 1::2] = np.nan  # every other beam has no return ...
    hits[:, :, 8] = np.nan  # ... and beam 8, which is drawn as a ray (RAY_STRIDE 8)
    tr = dataclasses.replace(tr, lidar_hits=hits)
    scene = RecordingScene()
    r = SceneRenderer(scene)
    r.show_world(fake_world())
    r.set_trace(tr)
    r.show_time(0.4)
    rays = np.asarray(scene.live["/lidar/rays"].points)
    pts = np.asarray(scene.live["/lidar/hits"].points)
    near_origin = (np.hypot(rays[..., 0], rays[..., 1]) < 0.5) & (rays[..., 2] > -1.0)
    assert not near_origin.any()  # no visible segment end at (0, 0)
    hidden = np.all(np.isclose(pts, HIDDEN), axis=1)
    assert hidden.sum() == 2 * 9 and not (np.hypot(pts[~hidden, 0], pts[~hidden, 1]) < 0.5).any()
    shown = ~np.all(np.isclose(rays.reshape(-1, 3), HIDDEN), axis=1).reshape(-1, 2)
    assert (shown.all(1) | ~shown.any(1)).all()  # a ray has both ends or none
    assert shown.all(1).sum() == 2  # beam 0 of each unit; beam 8 has no ray


def test_velocity_arrows_point_one_second_ahead() -> None:
    from workbench.render import velocity_arrows

    xy = np.array([[1.0, 2.0], [5.0, 5.0], [0.0, 0.0]])
    vel = np.array([[0.5, 0.0], [0.0, 0.0], [0.3, 0.4]])
    ok = np.array([True, True, False])
    a = velocity_arrows(xy, vel, ok).reshape(3, 3, 2, 3)
    assert np.allclose(a[0, 0, :, :2], [[1.0, 2.0], [1.5, 2.0]])  # shaft to x + v * 1 s
    assert np.allclose(a[0, 1:, 0, :2], [1.5, 2.0])  # the head strokes start at the tip
    assert (a[0, 1:, 1, 0] < 1.5).all()  # ... and go back, one to each side
    assert (a[0, 1, 1, 1] - 2.0) * (a[0, 2, 1, 1] - 2.0) < 0
    assert np.allclose(a[1], HIDDEN) and np.allclose(a[2], HIDDEN)  # standing / absent


def test_grid_scale_bar_and_legend(rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    from workbench.render import LEGEND, legend_markdown, scale_bar_length

    scene, _ = rendered
    lines = np.asarray(scene.live["/grid/lines"].points)
    assert len(lines) == 2 * 11  # x and y = 0, 1, ..., 10 m across the 10 x 10 m map
    assert np.allclose(sorted(set(lines[:11, 0, 0])), np.arange(11.0))
    assert len(scene.live["/grid/sections"].points) == 2 * 3  # 0, 5, 10 m
    bar = scene.live["/grid/scale"].points
    assert np.isclose(bar[0, 1, 0] - bar[0, 0, 0], 2.0)  # 10 m map: a 2 m bar
    assert scene.live["/grid/scale_label"].args[0] == "2 m"
    assert [scale_bar_length(w) for w in (10, 20, 37, 100, 3)] == [2, 2, 5, 20, 0.5]
    md = legend_markdown()
    assert all(name in md for name, _ in LEGEND) and md.count("rgb(") == len(LEGEND)


def test_baseline_chair_follows_its_own_trace(
        rendered: tuple[RecordingScene, SceneRenderer]) -> None:
    """Compare: the baseline chair is placed from the baseline's trace (interpolated
    between its steps), not the MPC's; both driven paths are drawn; None removes it."""
    scene, r = rendered
    mpc = fake_trace(K=40)
    t = np.asarray(mpc.t)
    pose = np.column_stack([1.0 + 0.1 * np.arange(40), np.full(40, 7.0), np.zeros(40)])
    base = dataclasses.replace(mpc, pose=pose, chair="orca")
    r.set_trace(mpc)
    r.set_baseline(base, mpc)
    t_mid = 0.5 * (t[10] + t[11])
    r.show_time(float(t_mid))
    chair = scene.live["/compare/chair"]
    assert np.allclose(chair.position[:2], 0.5 * (pose[10, :2] + pose[11, :2]), atol=1e-9)
    mpc_k = r.step_at(float(t_mid))[0]
    assert not np.allclose(scene.live["/chair"].position[:2], chair.position[:2])
    assert np.allclose(scene.live["/chair"].position[:2], mpc.pose[mpc_k, :2], atol=0.5)
    path = np.asarray(scene.live["/compare/paths/baseline"].points)
    assert np.allclose(path[:, 0, :2], pose[:-1, :2])  # the baseline's driven path
    assert np.allclose(np.asarray(scene.live["/compare/paths/mpc"].points)[:, 0, :2],
                       mpc.pose[:-1, :2])
    r.set_layer("/compare", False)
    assert not chair.visible and not scene.live["/compare/paths/baseline"].visible
    r.set_layer("/compare", True)
    r.set_baseline(None)
    assert "/compare/chair" not in scene.live and "/compare/chair" not in r.nodes
    assert not scene.live["/compare/paths/baseline"].visible


def test_metrics_table_has_one_column_per_chair() -> None:
    from workbench.playback import metrics_markdown

    md = metrics_markdown({"min_pedestrian_distance_m": 0.8, "success": True},
                          compare=("MPC", "ORCA", {"min_pedestrian_distance_m": 0.3,
                                                   "success": False, "steps": 90}))
    lines = md.splitlines()
    assert lines[0] == "| metric | MPC | ORCA |" and lines[1] == "|---|---|---|"
    assert "| Min. pedestrian distance [m] | 0.8 | 0.3 |" in lines
    assert "| Success (reached, no contact) | True | False |" in lines
    assert "| Controller steps | - | 90 |" in lines  # a figure only the baseline has
