"""Segmentation of a planned trajectory into MPC waypoints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core.segment import segment


def line(length: float, n: int = 200) -> np.ndarray:
    t = np.linspace(0, length, n)
    return np.stack([t, t, np.zeros(n), np.zeros(n), np.ones(n)], axis=1)


def test_a_point_every_spacing_then_the_end() -> None:
    wp = segment(line(4.6), 1.0)
    np.testing.assert_allclose(wp[:, 0], [1, 2, 3, 4, 4.6], atol=1e-9)
    assert np.isnan(wp[:, 2]).all()


def test_short_last_step_is_merged_and_final_heading_kept() -> None:
    wp = segment(line(4.2), 1.0, final_heading=0.5)
    np.testing.assert_allclose(wp[:, 0], [1, 2, 3, 4.2], atol=1e-9)
    assert np.isnan(wp[:-1, 2]).all() and wp[-1, 2] == 0.5


def test_spacing_is_measured_along_the_path() -> None:
    th = np.linspace(0, math.pi, 400)
    arc = np.stack([th, np.cos(th) * 2, np.sin(th) * 2, th, np.ones_like(th)], axis=1)
    wp = segment(arc, 0.5)
    ang = np.arctan2(wp[:, 1], wp[:, 0])
    # equal arc steps of 0.5 m on a 2 m circle: 0.25 rad apart
    np.testing.assert_allclose(np.diff(ang[:-1]), 0.25, atol=1e-3)
    np.testing.assert_allclose(wp[-1, :2], [-2, 0], atol=1e-9)


def test_bad_spacing_and_empty_input() -> None:
    with pytest.raises(ValueError):
        segment(line(2.0), 0.0)
    assert segment(np.zeros((0, 5))).shape == (0, 3)
