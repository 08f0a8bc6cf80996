"""A ROS map's traced walls render as one extruded mesh over the map image."""

from __future__ import annotations

import numpy as np

from workbench.render import traced_wall_mesh


def test_square_of_two_triangles() -> None:
    tris = [np.array([[0, 0], [1, 0], [1, 1]], float), np.array([[0, 0], [1, 1], [0, 1]], float)]
    v, f = traced_wall_mesh(tris, 2.0)
    assert v.dtype == np.float32 and f.dtype == np.uint32
    assert len(f) == 2 + 2 * 4  # two top caps, two faces on each of the 4 outline edges
    assert int(f.max()) < len(v)
    assert np.allclose(v[:6, 2], 2.0)  # caps on top
    # the side faces stand on the outline only: none on the shared diagonal
    side = v[f[2:]].reshape(-1, 3)
    on_outline = (np.isclose(side[:, 0], 0) | np.isclose(side[:, 0], 1)
                  | np.isclose(side[:, 1], 0) | np.isclose(side[:, 1], 1))
    assert on_outline.all()
    # every side face is vertical: its normal has no z component
    a, b, c = v[f[2:, 0]], v[f[2:, 1]], v[f[2:, 2]]
    n = np.cross(b - a, c - a)
    assert np.allclose(n[:, 2], 0) and np.all(np.linalg.norm(n, axis=1) > 0)
    assert traced_wall_mesh([], 1.0)[0].shape == (0, 3)


def test_convex_pieces_of_any_size() -> None:
    # a pentagon and a quad sharing an edge (merged pieces): fans of 3 + 2 caps whose area
    # is the pieces', sides on the 7 outline edges only
    pent = np.array([[0, 0], [2, 0], [3, 1], [2, 2], [0, 2]], float)
    quad = np.array([[0, 2], [2, 2], [2, 3], [0, 3]], float)
    v, f = traced_wall_mesh([pent, quad], 1.5)
    caps = f[np.all(np.isclose(v[f][:, :, 2], 1.5), axis=1)
             & (np.abs(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])[:, 2]) > 0)]
    assert len(caps) == 3 + 2
    t = v[caps]
    area = 0.5 * np.abs(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])[:, 2]).sum()
    assert area == np.float32(5.0 + 2.0)
    assert len(f) == len(caps) + 2 * 7
