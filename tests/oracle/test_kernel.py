"""The oracle's compiled contact test and step against collision.py / vehicle.py, and the
compiled search against its pure-Python reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core import collision
from hawheel_core.oracle import kernel
from hawheel_core.oracle.future import people_future
from hawheel_core.oracle.search import CONSERVATIVE, SearchSpec, build, run_search
from hawheel_core.params import BODY_RADIUS_M, VehicleParams
from hawheel_core.vehicle import integrate_unicycle
from tests.oracle.handmade import sweep


def _tuples(scene):
    return build(scene, people_future(scene), CONSERVATIVE)


def test_body_gap_equals_collision_distance():
    vp = VehicleParams()
    rng = np.random.default_rng(1)
    for _ in range(300):
        pose = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-4, 4)])
        pts = pose[:2] + rng.uniform(-1.5, 1.5, (5, 2))
        want = collision.point_footprint_distance(pose, vp, pts)
        got = [kernel.body_gap(*pose, *p, vp.length / 2, vp.width / 2, vp.footprint_offset)
               for p in pts]
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_wall_test_equals_collision_decision():
    scene = sweep()
    bodies, chair, _, _ = _tuples(scene)
    vp = scene.world.robot.vehicle
    rng = np.random.default_rng(2)
    hits = 0
    for _ in range(400):
        pose = np.array([rng.uniform(-0.5, 3.0), rng.uniform(-1.6, 1.6), rng.uniform(-4, 4)])
        want = any(collision.footprint_hits_polygon(pose, vp, w) for w in scene.world.map.walls)
        got = kernel.hits_wall(*pose, 0.0, chair, bodies)
        assert got == want, pose
        hits += want
    assert 40 < hits < 360  # both outcomes were exercised


def test_step_ends_where_the_loop_integrates():
    scene = sweep()
    bodies, chair, _, _ = _tuples(scene)
    none = np.zeros(0, np.int64)
    rng = np.random.default_rng(3)
    for _ in range(50):
        pose = np.array([1.0, 0.0, rng.uniform(-3, 3)])
        v, w = rng.uniform(0, 0.7), rng.uniform(-1, 1)
        want = pose.copy()
        for _ in range(scene.world.sim.substeps):
            want = integrate_unicycle(want, v, w, scene.world.mpc.tau / 4)
        ok, *end = kernel.step_free(*pose, v, w, 0, chair, bodies, none, 0)
        np.testing.assert_allclose(end, want, atol=1e-12)


def test_step_decides_people_contacts_as_collision_py():
    """At a stand-still step the kernel's instants are the start pose: a person exactly
    at the body radius (+- 1 mm) from the footprint is (not) a contact."""
    scene = sweep()
    _, chair, _, _ = _tuples(scene)
    vp = scene.world.robot.vehicle
    chair = chair._replace(margin=0.0, sweep=False)
    for d, want in ((BODY_RADIUS_M - 1e-3, False), (BODY_RADIUS_M + 1e-3, True)):
        p = np.array([1.0 + vp.length / 2 + d, 0.0])
        ped = np.ascontiguousarray(np.tile(p, (2, 1, 1)))
        bodies = kernel.Bodies(ped, np.zeros((0, 2)), np.zeros(1, np.int64), np.zeros((1, 1)))
        ok, *_ = kernel.step_free(1.0, 0.0, 0.0, 0.0, 0.0, 0, chair, bodies,
                                  np.zeros(1, np.int64), 1)
        clear = collision.point_footprint_distance(np.array([1.0, 0.0, 0.0]), vp, p[None])[0]
        assert ok == want == (clear >= BODY_RADIUS_M)


#: The kernel's other branches: reverse driving, no speed-turn coupling, a negative
#: margin, contacts only at the loop's instants, finer controls.
AGILE = SearchSpec("agile", 2, 1.5, 9, 0.07, 48, -0.02, 1, False, True, False)


@pytest.mark.parametrize("spec,drop,nodes", [(CONSERVATIVE, 1, 4000), (AGILE, None, 1200)])
def test_compiled_search_equals_python_reference(spec, drop, nodes):
    from dataclasses import replace

    scene = sweep(drop)
    spec = replace(spec, max_nodes=nodes)
    fut = people_future(scene)
    got = run_search(scene, fut, spec)
    want = run_search(scene, fut, spec, python=True)
    assert got[0] == want[0] and got[3] == want[3] and got[4] == want[4]
    np.testing.assert_array_equal(got[1], want[1])
    assert math.isfinite(float(np.sum(got[2])))
