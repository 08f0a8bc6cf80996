"""Closed loop on perceived people (``sim.perception``): the thesis 6.1 scenarios."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import api
from hawheel_core.scenario import load_world

THESIS = Path(__file__).resolve().parents[1] / "scenarios" / "thesis"
SCENARIOS = sorted(THESIS.glob("6_1_*.yaml"))


def test_the_thesis_scenarios_are_there():
    assert len(SCENARIOS) >= 8


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_thesis_6_1_passes_with_perception(path):
    w = load_world(path)
    w = dataclasses.replace(w, sim=dataclasses.replace(w.sim, perception=True))
    tr = api.run_closed_loop(w, rng=np.random.default_rng(w.seed))
    m = api.run_metrics(tr, w)
    assert m["success"], tr.events
    assert m["collisions"] == 0
    # the MPC really saw tracks, one per person (none where there is nobody)
    assert tr.track_ids.shape[0] == len(tr.t)
    assert (tr.track_ids >= 0).sum(axis=1).max() == len(w.pedestrians)


WALL_SCENE = """
version: 1
name: "person 0.3 m from a wall"
seed: 0
map:
  bounds: [[0, 0], [10, 8]]
  resolution: 0.1
  walls:
    - [[0, 3.55], [10, 3.55], [10, 3.75], [0, 3.75]]
pedestrians:
  - {id: p1, position: [5, 4.05], velocity: [0, 0]}
robot:
  pose: [1.5, 5.2, 0]
goals:
  - [8.5, 5.2]
sim: {duration: 25, perception: true}
"""


def test_person_by_a_wall_is_a_track_in_the_closed_loop(tmp_path):
    path = tmp_path / "wall.yaml"
    path.write_text(WALL_SCENE)
    w = load_world(path)
    tr = api.run_closed_loop(w, rng=np.random.default_rng(0))
    m = api.run_metrics(tr, w)
    assert m["success"] and m["collisions"] == 0
    n = (tr.track_ids >= 0).sum(axis=1)
    assert np.all(n == 1)                          # one track, every step, never lost
    assert len({int(i) for i in tr.track_ids[tr.track_ids >= 0]}) == 1
    err = np.linalg.norm(tr.track_pos[:, 0] - tr.ped_pos[:, 0], axis=1)
    assert err.max() < 0.05
    assert m["perception"]["mota"] == 1.0
