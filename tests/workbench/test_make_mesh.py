"""The wheelchair mesh fits the vehicle's footprint and carries its parts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from hawheel_core.params import VehicleParams
from workbench import make_mesh


@pytest.mark.parametrize("vp", [VehicleParams(),
                                VehicleParams(length=1.3, width=0.8, track=0.7,
                                              wheel_radius=0.2, footprint_offset=0.1)])
def test_mesh_inside_footprint_and_on_floor(vp: VehicleParams) -> None:
    m = make_mesh.build_wheelchair(vp)
    lo, hi = m.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9)  # stands on the floor
    assert lo[0] >= vp.footprint_offset - vp.length / 2 - 1e-9
    assert hi[0] <= vp.footprint_offset + vp.length / 2 + 1e-9
    assert -lo[1] <= vp.width / 2 + 1e-9 and hi[1] <= vp.width / 2 + 1e-9
    assert hi[0] - lo[0] > 0.85 * vp.length and hi[1] - lo[1] > 0.85 * vp.width
    # the drive wheels touch the floor under the axle through C (x = 0)
    low = m.vertices[m.vertices[:, 2] < 1e-6]
    assert np.any(np.abs(low[:, 0]) < 1e-6)
    # the signature colour is on the mesh
    assert np.any(np.all(m.visual.vertex_colors[:, :3] == make_mesh.CHAIR_RGB, axis=1))


def test_drive_wheel_radius_is_the_vehicle_wheel_radius() -> None:
    vp = VehicleParams()
    m = make_mesh.build_wheelchair(vp)
    near_axle = m.vertices[(np.abs(m.vertices[:, 0]) < 1e-6)
                           & (np.abs(np.abs(m.vertices[:, 1]) - vp.track / 2) < 0.05)]
    assert near_axle[:, 2].max() == pytest.approx(2 * vp.wheel_radius, abs=1e-6)


def test_stored_asset_matches_a_fresh_build() -> None:
    assert make_mesh.ASSET_PATH.exists()
    stored = trimesh.load(make_mesh.ASSET_PATH, force="mesh")
    fresh = make_mesh.build_wheelchair()
    assert np.allclose(stored.bounds, fresh.bounds, atol=1e-5)
    assert make_mesh.wheelchair_glb()[:4] == b"glTF"


def test_other_vehicle_gets_its_own_mesh(tmp_path) -> None:
    vp = dataclasses.replace(VehicleParams(), length=1.4)
    out = make_mesh.write_asset(tmp_path / "c.glb", vp)
    m = trimesh.load(out, force="mesh")
    assert m.extents[0] > 1.3
    assert make_mesh.wheelchair_glb(vp) != make_mesh.wheelchair_glb()


def test_chair_pixel_count_finds_shaded_chair_colour_only() -> None:
    img = np.full((10, 10, 3), 235, np.uint8)
    img[0, :4] = make_mesh.CHAIR_RGB
    img[1, :3] = (np.array(make_mesh.CHAIR_RGB) * 0.55).astype(np.uint8)  # in shadow
    img[2, :5] = (230, 40, 40)  # red: another hue
    img[3, :5] = (150, 140, 128)  # the walls' grey
    assert make_mesh.chair_pixel_count(img) == 7
