"""Crowd probability (thesis 3.4) and proxemic zones against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hawheel_core.crowd import (
    ZONES,
    cluster_probability,
    combine_probabilities,
    instant_probabilities,
    person_area,
    proxemic_zone,
    proxemic_zone_index,
)

FAST = settings(max_examples=50, deadline=None)
A_H = np.pi * 0.225**2
count_lists = st.lists(st.integers(0, 500), min_size=1, max_size=20)
areas = st.floats(0.05, 500.0)


def test_known_values() -> None:
    assert person_area() == pytest.approx(A_H)
    # 10 people in 10 m^2 then 20 people: mean of 10 A_h / 10 and 20 A_h / 10.
    assert cluster_probability([10, 20], 10.0) == pytest.approx(1.5 * A_H)
    # Saturation: 100 people cannot occupy more than 1 m^2.
    assert cluster_probability([100], 1.0) == 1.0
    # Mean of a saturated and an empty instant.
    assert cluster_probability([100, 0], 1.0) == pytest.approx(0.5)
    # Larger intimate distance -> larger cylinder.
    assert cluster_probability([4], 10.0, intimate=1.0) == pytest.approx(4 * np.pi * 0.25 / 10)


@FAST
@given(counts=count_lists, area=areas)
def test_probability_in_unit_interval_and_equals_mean(counts: list[int], area: float) -> None:
    p = cluster_probability(counts, area)
    assert 0.0 <= p <= 1.0
    expected = np.mean([min(n * A_H, area) / area for n in counts])
    assert p == pytest.approx(expected, rel=1e-12)


@FAST
@given(area=areas, extra=st.integers(0, 100))
def test_saturates_at_one_when_full(area: float, extra: int) -> None:
    n_full = int(np.ceil(area / A_H)) + extra
    assert cluster_probability([n_full] * 3, area) == 1.0
    ps = instant_probabilities([n_full, n_full - extra], area)
    assert ps[0] == 1.0


@FAST
@given(counts=count_lists, area=areas, k=st.integers(0, 19), bump=st.integers(1, 50))
def test_monotone_in_counts(counts: list[int], area: float, k: int, bump: int) -> None:
    more = list(counts)
    more[k % len(more)] += bump
    assert cluster_probability(more, area) >= cluster_probability(counts, area)
    # strictly larger when the bumped instant was not saturated yet
    if counts[k % len(counts)] * A_H < area:
        assert cluster_probability(more, area) > cluster_probability(counts, area)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="area"):
        cluster_probability([1], 0.0)
    with pytest.raises(ValueError, match="non-negative"):
        cluster_probability([1, -1], 1.0)
    with pytest.raises(ValueError, match="non-empty"):
        cluster_probability([], 1.0)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        combine_probabilities([0.5, 1.5])


@FAST
@given(ps=st.lists(st.floats(0.0, 1.0), min_size=0, max_size=8))
def test_combine_probabilities(ps: list[float]) -> None:
    c = combine_probabilities(np.array(ps, dtype=float), axis=0)
    assert 0.0 <= c <= 1.0
    assert c == pytest.approx(1.0 - np.prod([1.0 - p for p in ps]), abs=1e-12)
    if ps:
        assert c >= max(ps) - 1e-12  # a union is at least its largest member


def test_combine_known_and_along_axis() -> None:
    assert combine_probabilities([0.5, 0.5]) == pytest.approx(0.75)
    assert combine_probabilities([]) == 0.0
    layers = np.array([[[0.5, 0.0]], [[0.5, 1.0]]])  # (2 clusters, 1, 2 cells)
    np.testing.assert_allclose(combine_probabilities(layers, axis=0), [[0.75, 1.0]])
    assert combine_probabilities(np.full((2, 2), 0.5), axis=None) == pytest.approx(1 - 0.5**4)


def test_proxemic_zones() -> None:
    cases = {0.0: "intimate", 0.449: "intimate", 0.45: "personal", 1.19: "personal",
             1.2: "social", 3.59: "social", 3.6: "public", 50.0: "public"}
    for d, zone in cases.items():
        assert proxemic_zone(d) == zone
    np.testing.assert_array_equal(proxemic_zone_index(np.array([0.1, 0.5, 2.0, 4.0])),
                                  [0, 1, 2, 3])
    assert ZONES[proxemic_zone_index(1.0)] == "personal"
    with pytest.raises(ValueError):
        proxemic_zone(-1.0)
