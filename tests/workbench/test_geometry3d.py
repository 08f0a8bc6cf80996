"""Scene geometry against closed forms (areas, volumes, rotations)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from workbench import geometry3d as g3
from workbench.editing import floor_point

SQUARE = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float)
L_SHAPE = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], float)  # area 5


def _tri_area(poly: np.ndarray, tris: np.ndarray) -> np.ndarray:
    a, b, c = poly[tris[:, 0]], poly[tris[:, 1]], poly[tris[:, 2]]
    u, v = b - a, c - a
    return 0.5 * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])


@pytest.mark.parametrize("poly, area", [(SQUARE, 2.0), (L_SHAPE, 5.0), (L_SHAPE[::-1], 5.0)])
def test_triangulation_covers_polygon_with_ccw_triangles(poly: np.ndarray, area: float) -> None:
    tris = g3.triangulate(poly)
    assert tris.shape == (len(poly) - 2, 3)
    areas = _tri_area(poly, tris)
    assert np.all(areas > 0)  # every triangle counter-clockwise
    assert areas.sum() == pytest.approx(area)


def test_triangulation_of_l_shape_stays_inside() -> None:
    tris = g3.triangulate(L_SHAPE)
    centroids = L_SHAPE[tris].mean(axis=1)
    # the notch [1, 3] x [1, 3] is outside the polygon
    assert not np.any((centroids[:, 0] > 1) & (centroids[:, 1] > 1))


def test_extruded_walls_are_closed_prisms_of_area_times_height() -> None:
    v, f = g3.extrude_polygons([SQUARE, L_SHAPE + 5, L_SHAPE[::-1] - 5], 0.8)
    assert v.dtype == np.float32 and f.dtype == np.uint32
    assert len(v) == 2 * (4 + 6 + 6)
    m = trimesh.Trimesh(v, f, process=True)
    assert m.is_watertight
    assert m.volume == pytest.approx((2 + 5 + 5) * 0.8, rel=1e-5)  # outward normals: positive


def test_outline_and_polyline_segments() -> None:
    s = g3.polygon_outline_segments([SQUARE], z=0.1)
    assert s.shape == (4, 2, 3)
    assert np.allclose(s[:, 1, :2], np.roll(SQUARE, -1, axis=0))
    assert np.all(s[..., 2] == np.float32(0.1))
    p = g3.polyline_segments(SQUARE, 0.0)
    assert p.shape == (3, 2, 3) and np.allclose(p[:, 0, :2], SQUARE[:-1])


@pytest.mark.parametrize("psi", [0.0, 0.7, -2.5, np.pi])
def test_yaw_quaternion_rotates_x_axis_to_heading(psi: float) -> None:
    w, x, y, z = g3.yaw_wxyz(psi)
    R = trimesh.transformations.quaternion_matrix([w, x, y, z])[:3, :3]
    assert np.allclose(R @ [1, 0, 0], [np.cos(psi), np.sin(psi), 0], atol=1e-12)


def test_probability_image_grey_levels_and_orientation() -> None:
    p = np.zeros((3, 4))
    p[0, 1] = 1.0  # iy = 0: the lowest row of the map = image row 0 (as viser shows it)
    occ = np.zeros((3, 4), bool)
    occ[2, 3] = True
    img = g3.probability_image(p, occ)
    assert img.shape == (3, 4, 3) and img.dtype == np.uint8
    assert img[0, 1, 0] == 60 and img[0, 0, 0] == 235 and img[2, 3, 0] == 70


def test_floor_point_meets_plane_and_rejects_rays_away() -> None:
    assert floor_point((1, 2, 10), (0.1, -0.2, -1)) == pytest.approx((2.0, 0.0))
    assert floor_point((1, 2, 10), (0, 0, 1)) is None
    assert floor_point((1, 2, 10), (1, 0, 0)) is None


def test_pedestrian_figure_faces_plus_x_and_stands_on_floor() -> None:
    v, f = g3.pedestrian_figure()
    assert v[:, 2].min() == pytest.approx(0.0)
    assert v[:, 0].max() > abs(v[:, 0].min())  # the nose points along +x
    assert f.max() < len(v)
