"""Polygon and segment utilities against closed forms, brute force and hand-computed cells."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path

from hawheel_core.geometry import (
    closest_point_polygon,
    distance_point_polygon,
    distance_point_segment,
    point_in_polygon,
    polygon_area,
    polygon_edges,
    polygon_is_ccw,
    polygon_self_intersects,
    rasterise_polygon,
    segments_intersect,
)

FAST = settings(max_examples=30, deadline=None)
SQUARE = np.array([[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0]])
L_SHAPE = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], dtype=float)


def _star(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random simple star-shaped polygon (sorted angles, random radii)."""
    # one vertex per angular sector of 2 pi / n: every gap < pi, so star-shaped about 0
    ang = 2 * np.pi * (np.arange(n) + rng.uniform(0.05, 0.95, n)) / n
    r = rng.uniform(0.5, 3.0, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1) + rng.uniform(-2, 2, 2)


def test_edges_and_area() -> None:
    e = polygon_edges(SQUARE)
    assert e.shape == (4, 2, 2)
    np.testing.assert_allclose(e[3], [[2, 3], [2, 2]])
    assert polygon_area(SQUARE) == pytest.approx(1.0)
    assert polygon_area(SQUARE[::-1]) == pytest.approx(-1.0)
    assert polygon_area(L_SHAPE) == pytest.approx(6.0)
    assert polygon_is_ccw(L_SHAPE) and not polygon_is_ccw(L_SHAPE[::-1])
    closed = np.vstack([SQUARE, SQUARE[:1]])
    assert polygon_area(closed) == pytest.approx(1.0)
    assert polygon_edges(closed).shape == (4, 2, 2)


def test_polygon_shape_is_checked() -> None:
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        polygon_area(np.zeros((3, 3)))


@FAST
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 12))
def test_point_in_polygon_matches_matplotlib(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    poly = _star(rng, n)
    pts = rng.uniform(-6, 6, (300, 2))
    # keep points clear of the boundary, where conventions differ
    pts = pts[distance_point_polygon(pts, poly) > 1e-6]
    ref = Path(poly).contains_points(pts)
    np.testing.assert_array_equal(point_in_polygon(pts, poly), ref)
    np.testing.assert_array_equal(point_in_polygon(pts, poly[::-1]), ref)


def test_point_in_polygon_boundary_counts_inside() -> None:
    pts = np.array([[2.0, 2.0], [2.5, 2.0], [3.0, 2.7], [2.0, 2.5], [2.5, 2.5], [3.0001, 2.5],
                    [1.0, 2.0], [2.5, 3.0 + 1e-12]])
    np.testing.assert_array_equal(point_in_polygon(pts, SQUARE),
                                  [True, True, True, True, True, False, False, True])
    # concave notch of the L: (2, 2) is outside, (0.5, 2) inside
    np.testing.assert_array_equal(point_in_polygon([[2, 2], [0.5, 2], [1, 2]], L_SHAPE),
                                  [False, True, True])
    assert point_in_polygon(np.zeros((0, 2)), SQUARE).shape == (0,)


def test_segments_intersect_cases() -> None:
    cases = [
        (([0, 0], [2, 2], [0, 2], [2, 0]), True),     # proper crossing
        (([0, 0], [1, 1], [1, 1], [2, 0]), True),     # shared end point
        (([0, 0], [2, 0], [1, 0], [1, 1]), True),     # T touch
        (([0, 0], [2, 0], [1, 0], [3, 0]), True),     # collinear overlap
        (([0, 0], [1, 0], [2, 0], [3, 0]), False),    # collinear disjoint
        (([0, 0], [1, 0], [0, 1], [1, 1]), False),    # parallel
        (([0, 0], [1, 1], [2, 2.1], [3, 0]), False),  # apart
        (([1, 0], [1, 0], [0, 0], [2, 0]), True),     # point on segment
        (([1, 0.1], [1, 0.1], [0, 0], [2, 0]), False),  # point off segment
    ]
    a0, a1, b0, b1 = (np.array([c[0][k] for c in cases], dtype=float) for k in range(4))
    expected = np.array([c[1] for c in cases])
    np.testing.assert_array_equal(segments_intersect(a0, a1, b0, b1), expected)
    # symmetric in the two segments and in the end point order
    np.testing.assert_array_equal(segments_intersect(b1, b0, a0, a1), expected)


@FAST
@given(seed=st.integers(0, 2**32 - 1))
def test_segments_intersect_matches_parametric_solution(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a0, a1, b0, b1 = (rng.uniform(-1, 1, (200, 2)) for _ in range(4))
    da, db, r = a1 - a0, b1 - b0, b0 - a0
    den = da[:, 0] * db[:, 1] - da[:, 1] * db[:, 0]
    s = (r[:, 0] * db[:, 1] - r[:, 1] * db[:, 0]) / den
    t = (r[:, 0] * da[:, 1] - r[:, 1] * da[:, 0]) / den
    ref = (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    clear = (np.minimum(np.abs(s), np.abs(s - 1)) > 1e-6) & \
        (np.minimum(np.abs(t), np.abs(t - 1)) > 1e-6)
    got = segments_intersect(a0, a1, b0, b1)
    np.testing.assert_array_equal(got[clear], ref[clear])
    # broadcasting: one segment against many
    np.testing.assert_array_equal(segments_intersect(a0[0], a1[0], b0, b1)[clear[:1].repeat(200)
                                  & clear], segments_intersect(
        np.tile(a0[0], (200, 1)), np.tile(a1[0], (200, 1)), b0, b1)[clear[:1].repeat(200) & clear])


def test_self_intersection() -> None:
    assert not polygon_self_intersects(SQUARE)
    assert not polygon_self_intersects(L_SHAPE)
    assert not polygon_self_intersects(np.vstack([SQUARE, SQUARE[:1]]))  # closed ring
    assert not polygon_self_intersects([[0, 0], [1, 0], [0, 1]])
    assert polygon_self_intersects([[0, 0], [1, 1], [1, 0], [0, 1]])  # bow tie
    ang = 4 * np.pi * np.arange(5) / 5
    assert polygon_self_intersects(np.stack([np.cos(ang), np.sin(ang)], axis=1))  # pentagram
    assert polygon_self_intersects([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]])  # vertex on edge
    assert polygon_self_intersects([[0, 0], [1, 0], [1, 0], [1, 1], [0, 1]])  # repeated vertex
    assert polygon_self_intersects([[0, 0], [2, 0], [1, 0], [1, 1]])  # collinear spike
    assert polygon_self_intersects([[0, 0], [1, 1]])  # too few vertices
    # two loops touching at a vertex
    assert polygon_self_intersects([[0, 0], [1, 0], [1, 1], [2, 1], [2, 2], [1, 2], [1, 1],
                                    [0, 1]])


@FAST
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 10))
def test_star_polygons_are_simple(seed: int, n: int) -> None:
    assert not polygon_self_intersects(_star(np.random.default_rng(seed), n))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_distance_point_segment_matches_dense_sampling(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
    pts = rng.uniform(-4, 4, (50, 2))
    t = np.linspace(0, 1, 4001)
    samples = a + t[:, None] * (b - a)
    ref = np.min(np.linalg.norm(pts[:, None] - samples[None], axis=2), axis=1)
    got = distance_point_segment(pts, a, b)
    assert np.all(got <= ref + 1e-12)
    np.testing.assert_allclose(got, ref, atol=np.linalg.norm(b - a) / 4000 + 1e-12)


def test_distance_point_segment_degenerate_and_known() -> None:
    assert distance_point_segment(np.array([3.0, 4.0]), np.zeros(2), np.zeros(2)) == 5.0
    d = distance_point_segment(np.array([[0.5, 1.0], [-1.0, 0.0], [2.0, 1.0]]),
                               np.array([0.0, 0.0]), np.array([1.0, 0.0]))
    np.testing.assert_allclose(d, [1.0, 1.0, np.sqrt(2.0)])


def test_distance_point_polygon() -> None:
    pts = np.array([[2.5, 2.5], [0.0, 2.5], [4.0, 4.0], [2.5, 2.1]])
    np.testing.assert_allclose(distance_point_polygon(pts, SQUARE), [0.5, 2.0, np.sqrt(2), 0.1])
    np.testing.assert_allclose(distance_point_polygon(pts, SQUARE, signed=True),
                               [-0.5, 2.0, np.sqrt(2), -0.1])
    c, d = closest_point_polygon(pts, SQUARE)
    np.testing.assert_allclose(c, [[2.5, 2.0], [2.0, 2.5], [3.0, 3.0], [2.5, 2.0]], atol=1e-12)
    np.testing.assert_allclose(d, np.linalg.norm(pts - c, axis=1))


def _cells(mask: np.ndarray) -> set[tuple[int, int]]:
    iy, ix = np.nonzero(mask)
    return set(zip(ix.tolist(), iy.tolist(), strict=True))


def test_rasterise_aligned_square_exact_cells() -> None:
    # 1 x 1 m square [2, 3]^2 on a 0.1 m grid from the origin: cells 20..29 in x and y.
    m = rasterise_polygon(SQUARE, np.zeros(2), 0.1, (50, 40))
    assert m.shape == (50, 40)
    assert _cells(m) == {(ix, iy) for ix in range(20, 30) for iy in range(20, 30)}
    # Offset origin: the same square with origin (0.05, -0.3) covers x cells whose spans
    # [0.05 + 0.1 i, 0.15 + 0.1 i] meet the open square: i = 19..29 (19 and 29 only
    # partially), and y cells [-0.3 + 0.1 j, ...]: j = 23..32 (aligned).
    m2 = rasterise_polygon(SQUARE, np.array([0.05, -0.3]), 0.1, (60, 60))
    assert _cells(m2) == {(ix, iy) for ix in range(19, 30) for iy in range(23, 33)}


def test_rasterise_non_representable_coordinates_snap() -> None:
    # 0.3 / 0.1 = 2.9999999999999996 in floating point: must not leak into cell 2.
    sq = np.array([[0.3, 0.3], [1.3, 0.3], [1.3, 1.3], [0.3, 1.3]])
    assert _cells(rasterise_polygon(sq, np.zeros(2), 0.1, (20, 20))) == \
        {(ix, iy) for ix in range(3, 13) for iy in range(3, 13)}


def test_rasterise_thin_wall_is_never_lost() -> None:
    # 2 cm thick wall inside cell column 10 (x in [1.0, 1.1]): no centre is inside.
    thin = np.array([[1.02, 0.0], [1.04, 0.0], [1.04, 2.0], [1.02, 2.0]])
    assert _cells(rasterise_polygon(thin, np.zeros(2), 0.1, (30, 30))) == \
        {(10, iy) for iy in range(20)}
    # A diagonal sliver from (0.05, 0.05) to (0.95, 0.95): the diagonal cells at least.
    sliver = np.array([[0.05, 0.05], [0.95, 0.95], [0.95, 0.951]])
    cells = _cells(rasterise_polygon(sliver, np.zeros(2), 0.1, (10, 10)))
    assert {(i, i) for i in range(10)} <= cells


def test_rasterise_clips_to_grid_and_rejects_bad_resolution() -> None:
    big = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 0.15], [-5.0, 0.15]])
    m = rasterise_polygon(big, np.zeros(2), 0.1, (10, 10))
    assert _cells(m) == {(ix, iy) for ix in range(10) for iy in range(2)}
    assert not rasterise_polygon(SQUARE + 100, np.zeros(2), 0.1, (10, 10)).any()
    with pytest.raises(ValueError, match="resolution"):
        rasterise_polygon(SQUARE, np.zeros(2), 0.0, (10, 10))


@FAST
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 9), res=st.sampled_from([0.1, 0.25]))
def test_rasterise_matches_centre_rule_plus_boundary_cells(seed: int, n: int, res: float) -> None:
    rng = np.random.default_rng(seed)
    poly = _star(rng, n)
    origin = np.array([-6.0, -6.0]) + rng.uniform(0, res, 2)
    shape = (int(12 / res), int(12 / res))
    m = rasterise_polygon(poly, origin, res, shape)
    iy, ix = np.mgrid[0:shape[0], 0:shape[1]]
    centres = origin + res * (np.stack([ix.ravel(), iy.ravel()], axis=1) + 0.5)
    centre_in = point_in_polygon(centres, poly).reshape(shape)
    # every cell with its centre inside is marked
    assert not np.any(centre_in & ~m)
    # every cell the boundary passes through (dense samples on the edges) is marked
    t = np.linspace(0, 1, 400)[:, None]
    samples = np.concatenate([e0 + t * (e1 - e0) for e0, e1 in polygon_edges(poly)])
    g = (samples - origin) / res
    interior = np.all(np.abs(g - np.round(g)) > 1e-6, axis=1)
    cx, cy = np.floor(g[interior]).astype(int).T
    assert m[cy, cx].all()
    # and nothing else: extra cells must be within one cell diagonal of the boundary
    extra = m & ~centre_in
    d = distance_point_polygon(centres[extra.ravel()], poly)
    assert np.all(d <= res * np.sqrt(2) / 2 + 1e-9)


@FAST
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 9))
def test_rasterise_is_conservative_for_points_inside(seed: int, n: int) -> None:
    # Every point of the polygon lies in a marked cell (no part of a wall is lost).
    rng = np.random.default_rng(seed)
    poly = _star(rng, n) * rng.uniform(0.05, 1.0)  # also walls much thinner than a cell
    origin, res = np.array([-6.0, -6.0]), 0.1
    m = rasterise_polygon(poly, origin, res, (120, 120))
    pts = rng.uniform(poly.min(axis=0), poly.max(axis=0), (2000, 2))
    pts = pts[point_in_polygon(pts, poly)]
    e = polygon_edges(poly)
    t = rng.random((200, 1))
    pts = np.concatenate([pts, (e[:, 0][:, None] + t[None] * (e[:, 1] - e[:, 0])[:, None])
                          .reshape(-1, 2)])
    c = np.floor((pts - origin) / res).astype(int)
    assert m[c[:, 1], c[:, 0]].all()


@FAST
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 9))
def test_points_on_edges_are_inside(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    poly = _star(rng, n)
    e = polygon_edges(poly)
    t = rng.random(50)[:, None]
    k = rng.integers(0, n, 50)
    pts = e[k, 0] + t * (e[k, 1] - e[k, 0])
    assert point_in_polygon(pts, poly).all()
    assert point_in_polygon(poly, poly).all()  # vertices too
