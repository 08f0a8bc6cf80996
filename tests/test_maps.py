"""Layered map: rasterisation against hand-computed cells, inflation and distance field
against brute force, world <-> cell round trip, ROS map import of PGMs written here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hawheel_core.maps import (
    LayeredMap,
    build_layered_map,
    grid_for_bounds,
    load_ros_map,
    resample_occupancy,
)
from hawheel_core.ros_map import occupancy_from_image, read_pgm
from hawheel_core.world import CrowdCluster, FixedObstacle, MapSpec, RobotSpec, World

FAST = settings(max_examples=30, deadline=None)


def _world(bounds: list[list[float]], **map_kw: object) -> World:
    crowds = map_kw.pop("crowds", ())
    spec = MapSpec(bounds=np.asarray(bounds, float), **map_kw)  # type: ignore[arg-type]
    return World(name="t", seed=0, map=spec, robot=RobotSpec(pose=np.zeros(3)),
                 crowds=crowds)  # type: ignore[arg-type]


def _cells(mask: np.ndarray) -> set[tuple[int, int]]:
    iy, ix = np.nonzero(mask)
    return set(zip(ix.tolist(), iy.tolist(), strict=True))


def _square(x0: float, y0: float, s: float) -> np.ndarray:
    return np.array([[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]])


def test_wall_and_obstacle_rasterise_to_hand_computed_cells() -> None:
    # 1 x 1 m wall at [2, 3]^2 and a diamond obstacle (4 sides, phi0 = 0, R = 0.2)
    # centred on cell (10, 10)'s centre (1.05, 1.05): |i| + |j| <= 2 around it.
    w = _world([[0, 0], [5, 4]], walls=(_square(2, 2, 1),),
               obstacles=(FixedObstacle(position=np.array([1.05, 1.05]), radius=0.2),))
    m = build_layered_map(w)
    assert m.shape == (40, 50)
    np.testing.assert_array_equal(m.origin, [0, 0])
    wall = {(ix, iy) for ix in range(20, 30) for iy in range(20, 30)}
    diamond = {(ix, iy) for ix in range(8, 13) for iy in range(8, 13)
               if abs(ix - 10) + abs(iy - 10) <= 2}
    assert len(diamond) == 13
    assert _cells(m.occupancy) == wall | diamond
    assert not m.probability.any()


def test_offset_bounds_and_partial_cells() -> None:
    # Bounds not a multiple of the resolution: the last partial cell is kept.
    origin, shape = grid_for_bounds(np.array([[-1.0, 0.5], [1.25, 1.0]]), 0.5)
    np.testing.assert_array_equal(origin, [-1.0, 0.5])
    assert shape == (1, 5)
    w = _world([[-1, -1], [1, 1]], resolution=0.25, walls=(_square(-0.5, 0.0, 0.5),))
    m = build_layered_map(w)
    assert m.shape == (8, 8)
    # x in [-0.5, 0] -> cells 2, 3; y in [0, 0.5] -> cells 4, 5
    assert _cells(m.occupancy) == {(2, 4), (3, 4), (2, 5), (3, 5)}
    with pytest.raises(ValueError, match="bounds"):
        grid_for_bounds(np.array([[0, 0], [0, 1]]), 0.1)


def test_crowd_probability_layer_combines_overlaps() -> None:
    a = CrowdCluster(polygon=_square(0.0, 0.0, 1.0), probability=0.5)
    b = CrowdCluster(polygon=_square(0.5, 0.0, 1.0), probability=0.4)
    m = build_layered_map(_world([[0, 0], [2, 2]], crowds=(a, b)))
    p = m.probability
    assert p.dtype == np.float64
    # cell centres x = 0.05 + 0.1 i: a covers i = 0..9, b covers i = 5..14; y rows 0..9
    np.testing.assert_allclose(p[:10, :5], 0.5)
    np.testing.assert_allclose(p[:10, 5:10], 1 - 0.5 * 0.6)
    np.testing.assert_allclose(p[:10, 10:15], 0.4)
    assert not p[10:].any() and not p[:, 15:].any()
    assert not m.occupancy.any()


def test_lookups_outside_are_occupied_and_round_trip_known() -> None:
    m = build_layered_map(_world([[1, 2], [3, 3]], walls=(_square(1.0, 2.0, 0.1),)))
    pts = np.array([[1.05, 2.05], [1.15, 2.05], [0.99, 2.5], [3.0, 2.5], [2.0, 3.01]])
    np.testing.assert_array_equal(m.occupied(pts), [True, False, True, True, True])
    np.testing.assert_array_equal(m.is_free(pts), [False, True, False, False, False])
    np.testing.assert_array_equal(m.in_bounds(pts), [True, True, False, False, False])
    np.testing.assert_array_equal(m.world_to_cell(np.array([1.3, 2.3])), [3, 3])  # snapped
    np.testing.assert_allclose(m.cell_to_world(np.array([[0, 0], [19, 9]])),
                               [[1.05, 2.05], [2.95, 2.95]])
    np.testing.assert_allclose(m.extent, [[1, 2], [3, 3]])
    assert m.probability_at(np.array([[1.5, 2.5], [9.0, 9.0]])).tolist() == [0.0, 0.0]


@FAST
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), ox=st.floats(-10, 10),
       oy=st.floats(-10, 10), res=st.sampled_from([0.05, 0.1, 0.25, 1.0]))
def test_world_cell_round_trip(x: float, y: float, ox: float, oy: float, res: float) -> None:
    m = LayeredMap(np.array([ox, oy]), res, np.zeros((3, 4), bool), np.zeros((3, 4)))
    xy = np.array([x, y])
    c = m.world_to_cell(xy)
    centre = m.cell_to_world(c)
    assert np.all(np.abs(centre - xy) <= res / 2 + 1e-9)
    np.testing.assert_array_equal(m.world_to_cell(centre), c)
    np.testing.assert_array_equal(m.world_to_cell(m.cell_to_world(np.array([[-3, 7]]))),
                                  [[-3, 7]])


def test_layered_map_validates_and_is_read_only() -> None:
    m = LayeredMap(np.zeros(2), 0.1, np.zeros((2, 3), bool), np.zeros((2, 3)))
    with pytest.raises(ValueError):
        m.occupancy[0, 0] = True
    with pytest.raises(ValueError, match="shape"):
        LayeredMap(np.zeros(2), 0.1, np.zeros((2, 3), bool), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        LayeredMap(np.zeros(2), 0.1, np.zeros((1, 1), bool), np.full((1, 1), 1.5))
    with pytest.raises(ValueError, match="resolution"):
        LayeredMap(np.zeros(2), 0.0, np.zeros((1, 1), bool), np.zeros((1, 1)))


def _brute_inflate(occ: np.ndarray, res: float, r: float, boundary: bool) -> np.ndarray:
    ny, nx = occ.shape
    iy, ix = np.mgrid[0:ny, 0:nx]
    cx, cy = (ix + 0.5) * res, (iy + 0.5) * res
    out = occ.copy()
    for oy, ox in zip(*np.nonzero(occ), strict=True):
        dx = np.maximum(np.abs(cx - (ox + 0.5) * res) - res / 2, 0)
        dy = np.maximum(np.abs(cy - (oy + 0.5) * res) - res / 2, 0)
        out |= np.hypot(dx, dy) <= r + 1e-12
    if boundary:  # distance from the centre to the outside of the grid
        edge = np.minimum.reduce([cx, cy, nx * res - cx, ny * res - cy])
        out |= edge <= r + 1e-12
    return out


@FAST
@given(seed=st.integers(0, 2**32 - 1), r=st.floats(0.0, 0.6), boundary=st.booleans())
def test_inflate_matches_brute_force(seed: int, r: float, boundary: bool) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((14, 17)) < 0.04
    prob = rng.random((14, 17))
    m = LayeredMap(np.array([3.0, -1.0]), 0.1, occ, prob)
    inf = m.inflate(r, boundary=boundary)
    np.testing.assert_array_equal(inf.occupancy, _brute_inflate(occ, 0.1, r, boundary))
    np.testing.assert_array_equal(inf.probability, prob)
    assert np.all(inf.occupancy >= occ)


def test_inflate_known_ring_and_bad_radius() -> None:
    occ = np.zeros((11, 11), bool)
    occ[5, 5] = True
    m = LayeredMap(np.zeros(2), 0.1, occ, np.zeros((11, 11)))
    # r = 0.1: centre-to-square distances 0.05 (edge neighbours), 0.0707 (diagonal)
    assert _cells(m.inflate(0.1, boundary=False).occupancy) == \
        {(ix, iy) for ix in range(4, 7) for iy in range(4, 7)}
    # r = 0.06: the diagonal neighbours drop out
    assert len(_cells(m.inflate(0.06, boundary=False).occupancy)) == 5
    with pytest.raises(ValueError, match="radius"):
        m.inflate(-0.1)


def test_distance_field_matches_brute_force() -> None:
    rng = np.random.default_rng(3)
    occ = rng.random((9, 12)) < 0.08
    m = LayeredMap(np.zeros(2), 0.2, occ, np.zeros(occ.shape))
    iy, ix = np.mgrid[0:9, 0:12]
    oy, ox = np.nonzero(occ)
    d = np.min(np.hypot(ix[..., None] - ox, iy[..., None] - oy), axis=-1) * 0.2
    np.testing.assert_allclose(m.distance_field(boundary=False), d)
    # with the outside as occupied: also the distance to the ring of cells around the grid
    ring = np.minimum.reduce([ix + 1, iy + 1, 12 - ix, 9 - iy]) * 0.2
    np.testing.assert_allclose(m.distance_field(), np.minimum(d, ring))


# --- ROS map_server import -----------------------------------------------------------
# A 4 x 3 image (row 0 = top). Values: 0 black (occupied), 254 white (free), 205 unknown.
IMG = np.array([[0, 254, 254, 205],
                [254, 0, 254, 254],
                [254, 254, 254, 0]])


def _write_pgm(path: Path, img: np.ndarray, ascii_: bool, maxval: int = 255) -> None:
    h, w = img.shape
    if ascii_:
        rows = "\n".join(" ".join(str(v) for v in r) for r in img)
        path.write_text(f"P2\n# written by a test\n{w} {h}\n{maxval}\n{rows}\n")
    else:
        dtype = ">u2" if maxval > 255 else "u1"
        path.write_bytes(f"P5\n# comment\n{w} {h}\n{maxval}\n".encode()
                         + img.astype(dtype).tobytes())


def _write_yaml(path: Path, image: str, negate: int = 0, origin: str = "[-1.5, 2.0, 0.0]",
                extra: str = "") -> None:
    path.write_text(f"image: {image}\nresolution: 0.05\norigin: {origin}\nnegate: {negate}\n"
                    f"occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}")


@pytest.mark.parametrize("ascii_", [False, True])
@pytest.mark.parametrize("negate", [0, 1])
def test_ros_import_cell_by_cell(tmp_path: Path, ascii_: bool, negate: int) -> None:
    img = IMG if negate == 0 else 255 - IMG  # same map, inverted encoding
    _write_pgm(tmp_path / "m.pgm", img, ascii_)
    _write_yaml(tmp_path / "m.yaml", "m.pgm", negate)
    occ, origin, res = load_ros_map(tmp_path / "m.yaml")
    np.testing.assert_array_equal(origin, [-1.5, 2.0])
    assert res == 0.05
    assert occ.shape == (3, 4) and occ.dtype == bool
    # Flipped: iy = 0 is the image's bottom row. Unknown (205, p = 0.196..) -> occupied.
    expected = np.array([[False, False, False, True],    # bottom row (image row 2)
                         [False, True, False, False],    # image row 1
                         [True, False, False, True]])    # top row, 205 unknown -> occupied
    np.testing.assert_array_equal(occ, expected)


def test_ros_thresholds_and_modes() -> None:
    vals = np.array([[0, 89, 90, 160, 205, 206, 255]])
    # p = (255 - v) / 255: 1, 0.651, 0.647, 0.373, 0.19608 (map_saver's unknown), 0.192, 0
    occ = occupancy_from_image(vals, 255, False, 0.65, 0.196, "trinary")
    np.testing.assert_array_equal(occ, [[1, 1, 1, 1, 1, 0, 0]])
    occ = occupancy_from_image(vals, 255, False, 0.65, 0.196, "trinary", unknown_occupied=False)
    np.testing.assert_array_equal(occ, [[1, 1, 0, 0, 0, 0, 0]])
    # negate = 1: p = v / 255, so the encoding flips
    occ = occupancy_from_image(255 - vals, 255, True, 0.65, 0.196, "scale")
    np.testing.assert_array_equal(occ, [[1, 1, 1, 1, 1, 0, 0]])
    raw = occupancy_from_image(np.array([[0, 65, 66, 100, 255]]), 255, False, 0.65, 0.2, "raw")
    np.testing.assert_array_equal(raw, [[0, 0, 1, 1, 1]])
    with pytest.raises(ValueError, match="mode"):
        occupancy_from_image(vals, 255, False, 0.65, 0.196, "bogus")


def test_ros_16_bit_pgm(tmp_path: Path) -> None:
    img = np.array([[0, 65535], [40000, 65535]])
    _write_pgm(tmp_path / "m.pgm", img, ascii_=False, maxval=65535)
    pix, maxval = read_pgm(tmp_path / "m.pgm")
    assert maxval == 65535
    np.testing.assert_array_equal(pix, img)
    _write_yaml(tmp_path / "m.yaml", "m.pgm")
    occ, _, _ = load_ros_map(tmp_path / "m.yaml")
    # 40000 -> p = 0.39: unknown -> occupied
    np.testing.assert_array_equal(occ, [[True, False], [True, False]])


@pytest.mark.parametrize(("yaml_text", "message"), [
    ("image: m.pgm\norigin: [0, 0, 0]\n", "resolution"),
    ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0.5]\n", "rotated"),
    ("image: m.pgm\nresolution: 0.1\norigin: zero\n", "origin"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 2\n", "negate"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.9\n", "free_thresh"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", "mode"),
    ("image: missing.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "missing.pgm"),
    ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n", "PGM"),
    ("resolution: 0.1\norigin: [0, 0, 0]\n", "image"),
    ("image: [unclosed\n", "YAML"),
    ("- a list\n", "mapping"),
])
def test_ros_bad_yaml_names_the_file(tmp_path: Path, yaml_text: str, message: str) -> None:
    _write_pgm(tmp_path / "m.pgm", IMG, ascii_=False)
    y = tmp_path / "bad.yaml"
    y.write_text(yaml_text)
    with pytest.raises(ValueError, match=message) as info:
        load_ros_map(y)
    assert "bad.yaml" in str(info.value) or "missing.pgm" in str(info.value)


@pytest.mark.parametrize(("data", "message"), [
    (b"P6\n2 2\n255\n" + bytes(12), "not a PGM"),
    (b"P5\n2 2\n255\n" + bytes(3), "truncated"),
    (b"P2\n2 2\n255\n1 2 3\n", "truncated"),
    (b"P2\n2 2\n255\n1 2 3 x\n", "non-numeric"),
    (b"P5\n2 2", "header"),
    (b"P2\n1 1\n10\n11\n", "maxval"),
])
def test_bad_pgm_names_the_file(tmp_path: Path, data: bytes, message: str) -> None:
    (tmp_path / "m.pgm").write_bytes(data)
    _write_yaml(tmp_path / "m.yaml", "m.pgm")
    with pytest.raises(ValueError, match=message) as info:
        load_ros_map(tmp_path / "m.yaml")
    assert "m.pgm" in str(info.value)
    with pytest.raises(ValueError, match="cannot read"):
        load_ros_map(tmp_path / "nope.yaml")


def test_ros_layer_or_ed_into_the_map(tmp_path: Path) -> None:
    _write_pgm(tmp_path / "m.pgm", IMG, ascii_=True)
    _write_yaml(tmp_path / "m.yaml", "m.pgm", origin="[0.1, 0.0, 0]")
    occ, origin, res = load_ros_map(tmp_path / "m.yaml")
    # Same resolution, grid shifted by two cells in x: a one-to-one copy.
    w = _world([[0, 0], [0.4, 0.2]], resolution=0.05, ros_occupancy=occ, ros_origin=origin,
               ros_resolution=res)
    m = build_layered_map(w)
    assert m.shape == (4, 8)
    expected = np.zeros((4, 8), bool)
    expected[:3, 2:6] = occ
    np.testing.assert_array_equal(m.occupancy, expected)
    # A coarser map grid (0.1, origin 0): each occupied 0.05 cell marks the one cell it lies in.
    m2 = build_layered_map(_world([[0, 0], [0.4, 0.2]], resolution=0.1, ros_occupancy=occ,
                                  ros_origin=origin, ros_resolution=res))
    sy, sx = np.nonzero(occ)
    assert _cells(m2.occupancy) == {(int(x) // 2 + 1, int(y) // 2)
                                    for x, y in zip(sx, sy, strict=True)}
    with pytest.raises(ValueError, match="ros_origin"):
        build_layered_map(_world([[0, 0], [1, 1]], ros_occupancy=occ))


def test_resample_coarse_source_covers_every_overlapped_cell() -> None:
    src = np.zeros((2, 2), bool)
    src[1, 0] = True  # source cell [0, 0.2] x [0.2, 0.4] (origin 0, res 0.2)
    out = resample_occupancy(src, np.zeros(2), 0.2, np.array([0.05, 0.0]), 0.1, (5, 5))
    # map cells x spans [0.05 + 0.1 i, 0.15 + 0.1 i]: i = 0, 1 overlap (0, 0.2) and i = -1
    # would too (outside); y spans [0.1 j, ...]: j = 2, 3.
    assert _cells(out) == {(0, 2), (1, 2), (0, 3), (1, 3)}
