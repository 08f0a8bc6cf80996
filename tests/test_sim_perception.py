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
