"""The oracle's people future equals what the closed loop's episodes log."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.bench.episode import run_episode
from hawheel_core.bench.scenes import make_scene
from hawheel_core.oracle.future import people_future


@pytest.mark.parametrize("suite,seed", [("circle_blind", 3), ("ethucy", 4)])
def test_future_equals_the_logged_people(suite, seed):
    scene = make_scene(suite, seed)
    fut = people_future(scene)
    ep = run_episode(scene, "straight")  # the people ignore whatever the chair does
    tr = ep.trace
    k = len(tr.t) - (0 if ep.outcome == "success" else 1)  # the contact row is mid-step
    np.testing.assert_allclose(tr.ped_pos[:k], fut.pos[:k], atol=1e-12)


def test_people_who_see_the_chair_are_refused():
    with pytest.raises(ValueError, match="ignore the chair"):
        people_future(make_scene("circle", 0))
