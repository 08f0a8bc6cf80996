"""The MPC's wall selection on real maps (wall_select): hand examples, compiled kernel
against the numpy reference, and coverage on depot against nearest-first."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hawheel_core import api, wall_index, wall_select
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import rows_kernel as rk

DEPOT = Path(__file__).resolve().parents[1] / "scenarios" / "maps" / "depot.yaml"


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


@pytest.fixture(scope="module")
def depot_pieces() -> np.ndarray:
    return cons.prepare_walls(api.load_world(DEPOT).map.walls).vertices


def test_hidden_behind_and_holding() -> None:
    p = np.zeros(2)
    v = np.stack([_box(1, -1, 1.2, 1),        # a wall in front of P
                  _box(1.5, -0.5, 1.7, 0.5),  # behind it: hidden
                  _box(-0.2, 2, 0.2, 2.4),    # to the side: seen
                  _box(-0.1, -0.1, 0.1, 0.1)])  # holds P: seen
    for f in (wall_select.visible_kernel, wall_select.visible_reference):
        np.testing.assert_array_equal(f(v, p, wall_select.BINS), [True, False, True, True])


def test_gap_both_sides_before_more_of_one() -> None:
    # P in a 1 m gap; the south side is cut into 12 pieces nearer than the north wall,
    # a pillar lies 1.2 m ahead: nearest-first with 8 slots takes south pieces only
    south = [_box(x, -0.55, x + 0.1, -0.35) for x in np.arange(-0.6, 0.6, 0.1)]
    north = [_box(-1.5, 0.65, 1.5, 0.85)]
    pillar = [_box(1.2, -0.1, 1.4, 0.1)]
    v = np.stack(south + north + pillar)
    p = np.zeros(2)
    near = np.arange(len(v))
    nearest = near[rk.select_walls(v, p, 4.0, 8)]
    assert 12 not in nearest and 13 not in nearest
    got = wall_select.prefer_visible(v, near, nearest, p, 4.0, 8)
    assert 12 in got and 13 in got and len(got) == 8
    ref = wall_select.prefer_visible(v, near, nearest, p, 4.0, 8, compiled=False)
    np.testing.assert_array_equal(got, ref)
    # not capped: the MPC's own choice stands
    few = nearest[:5]
    assert wall_select.prefer_visible(v, near, few, p, 4.0, 8) is few


def test_kernel_equals_reference(depot_pieces: np.ndarray) -> None:
    rng = np.random.default_rng(0)
    for p in rng.uniform([0.5, 0.5], [29.7, 14.8], (40, 2)):
        near = wall_index.near(depot_pieces, p, 4.0)
        v = depot_pieces[near]
        np.testing.assert_array_equal(wall_select.visible_kernel(v, p, wall_select.BINS),
                                      wall_select.visible_reference(v, p, wall_select.BINS))


def _uncovered(v: np.ndarray, sel: np.ndarray, must: np.ndarray, p: np.ndarray) -> int:
    """Pieces of ``must`` neither in ``sel`` nor behind a selected piece's facing line."""
    must = np.setdiff1d(must, sel)
    if not len(must):
        return 0
    base, normal = wall_select._facing_lines(v[sel], p)
    front = np.einsum("wk,wk->w", p[None] - base, normal) > 0.0
    ahead = (np.einsum("ik,jvk->ijv", normal, v[must])
             - np.einsum("ik,ik->i", normal, base)[:, None, None]).max(axis=2)
    return int((~((ahead <= wall_select.BEHIND_TOL) & front[:, None]).any(axis=0)).sum())


def test_depot_every_visible_piece_in_range_is_held_off(depot_pieces: np.ndarray) -> None:
    # random free points of depot with more pieces in range than slots: every piece P
    # sees within wall_range is in the QP or behind a kept piece's facing edge (whose
    # row keeps P off it too); nearest-first leaves pieces out at many points
    v = depot_pieces
    rng = np.random.default_rng(7)
    tested = missed_nearest = 0
    for p in rng.uniform([0.5, 0.5], [29.7, 14.8], (400, 2)):
        near = wall_index.near(v, p, 4.0)
        order = near[rk.select_walls(v[near], p, 4.0, len(near))]
        d = cons.wall_distances(cons.PreparedWalls(v[order], v[order].mean(axis=1),
                                                   np.zeros(len(order), int)), p)
        if len(order) <= 16 or d[0] < 0.45:
            continue
        tested += 1
        must = order[wall_select.visible_kernel(v[order], p, wall_select.BINS)]
        got = wall_select.prefer_visible(v, near, order[:16], p, 4.0, 16)
        assert len(got) == 16 and len(np.unique(got)) == 16
        assert _uncovered(v, got, must, p) == 0, f"a visible wall left out at {p}"
        missed_nearest += _uncovered(v, order[:16], must, p) > 0
    assert tested >= 150
    assert missed_nearest >= 0.2 * tested  # what the nearest 16 miss
