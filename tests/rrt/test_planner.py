"""``rrt.planner.plan``'s progress on the bundled default scenario: every preparation
step and every chunk of the bound searches reports (``Ticker``), the search follows,
and reporting changes nothing in the plan."""

from __future__ import annotations

import numpy as np

from hawheel_core import api
from hawheel_core.rrt import boundkernel
from hawheel_core.rrt.planner import PREPARE_SHARE
from workbench import facade


def test_default_plan_reports_each_preparation_step_and_chunk(monkeypatch) -> None:
    world = facade.to_world(facade.load(facade.DEFAULT_SCENARIO))
    quiet = api.plan(world, rng=np.random.default_rng(3))
    events: list[object] = []
    loop = boundkernel._crowd_loop
    monkeypatch.setattr(boundkernel, "_crowd_loop",
                        lambda *a: (events.append("chunk"), loop(*a))[1])
    told = api.plan(world, rng=np.random.default_rng(3), progress=events.append)
    for a, b in ((quiet.path, told.path), (quiet.tree_segments, told.tree_segments),
                 (quiet.waypoints, told.waypoints)):
        np.testing.assert_array_equal(a, b)
    assert quiet.cost == told.cost and quiet.found
    fracs = [e for e in events if e != "chunk"]
    assert fracs == sorted(fracs) and fracs[-1] == 1.0
    prep = [f for f in fracs if f < PREPARE_SHARE]
    # free states, edge model, index, bound tables, kernels, both bound searches
    assert len(prep) >= 40, len(prep)
    # the crowd-aware bound searches ran in several chunks, a report after each one
    assert events.count("chunk") >= 10
    assert all(isinstance(events[i + 1], float) for i, e in enumerate(events) if e == "chunk")
    # the preparation is reported before the search, not after
    assert events.index(prep[-1]) < events.index(next(f for f in fracs if f >= PREPARE_SHARE))
