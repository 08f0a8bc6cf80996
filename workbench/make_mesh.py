"""Build the wheelchair mesh (trimesh) from :class:`VehicleParams` and store it as GLB.

Frame of the mesh: origin at the odometric centre C on the floor (midpoint of the
drive-wheel axle), x forward along the heading, y to the left, z up; metres.
Parts: two drive wheels (radius ``wheel_radius``, ``track`` apart, on the axle
through C), four casters (front and rear pairs at the ends of the footprint, a
mid-wheel-drive chair whose footprint is centred ``footprint_offset`` ahead of C),
a frame, seat, back, armrests and a footrest. The footprint box of
``length`` x ``width`` contains every part.

Run ``python -m workbench.make_mesh`` to regenerate ``assets/wheelchair.glb``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

from hawheel_core.fileio import atomic_write
from hawheel_core.params import VehicleParams

#: Upholstery (seat, back, armrests): the chair's signature colour (RGB).
CHAIR_RGB = (240, 120, 20)
FRAME_RGB = (90, 90, 100)
TYRE_RGB = (25, 25, 25)
ASSET_PATH = Path(__file__).resolve().parent.parent / "assets" / "wheelchair.glb"


def _coloured(mesh: trimesh.Trimesh, rgb: tuple[int, int, int]) -> trimesh.Trimesh:
    mesh.visual.vertex_colors = np.tile(np.array([*rgb, 255], np.uint8), (len(mesh.vertices), 1))
    return mesh


def _box(extents: tuple[float, float, float], centre: tuple[float, float, float],
         rgb: tuple[int, int, int]) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(centre)
    return _coloured(m, rgb)


def _wheel(radius: float, width: float, centre: tuple[float, float, float],
           rgb: tuple[int, int, int]) -> trimesh.Trimesh:
    """A wheel whose axis is the y axis."""
    m = trimesh.creation.cylinder(radius=radius, height=width, sections=28)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    m.apply_translation(centre)
    return _coloured(m, rgb)


def build_wheelchair(vp: VehicleParams | None = None,
                     seat_rgb: tuple[int, int, int] = CHAIR_RGB) -> trimesh.Trimesh:
    """The wheelchair mesh for ``vp`` (vertex colours, no texture; ``seat_rgb``: the
    upholstery, e.g. another colour for a baseline chair)."""
    vp = vp or VehicleParams()
    L, W, off, r = vp.length, vp.width, vp.footprint_offset, vp.wheel_radius
    x_front, x_rear = off + L / 2, off - L / 2
    tyre = min(0.06, max(0.02, (W - vp.track) / 2 + 0.03))
    half_track = min(vp.track / 2, W / 2 - tyre / 2)
    inner = max(0.1, 2 * half_track - tyre - 0.04)  # width between the wheels
    parts: list[trimesh.Trimesh] = []
    for s in (-1.0, 1.0):
        parts.append(_wheel(r, tyre, (0.0, s * half_track, r), TYRE_RGB))
        parts.append(_wheel(r * 0.35, tyre + 0.01, (0.0, s * half_track, r), FRAME_RGB))  # hub
    rc = min(0.075, r * 0.5)
    for x in (x_front - rc - 0.02, x_rear + rc + 0.02):
        for s in (-1.0, 1.0):
            y = s * (inner / 2 - 0.03)
            parts.append(_wheel(rc, 0.035, (x, y, rc), TYRE_RGB))
            parts.append(_box((0.03, 0.03, 0.3 - rc), (x, y, rc + (0.3 - rc) / 2), FRAME_RGB))
    # Frame and base between the wheels.
    base_len = (x_front - x_rear) - 4 * rc
    parts.append(_box((base_len, inner, 0.14), (off, 0.0, 0.3), FRAME_RGB))
    # Seat, back, armrests, footrest.
    seat_len = min(0.48, 0.5 * L)
    seat_x = off - 0.05
    seat_top = 0.52
    parts.append(_box((seat_len, inner + 0.04, 0.1), (seat_x, 0.0, seat_top - 0.05), seat_rgb))
    back_x = seat_x - seat_len / 2 + 0.04
    parts.append(_box((0.08, inner + 0.04, 0.5), (back_x, 0.0, seat_top + 0.25), seat_rgb))
    for s in (-1.0, 1.0):
        parts.append(_box((seat_len * 0.8, 0.06, 0.05),
                          (seat_x, s * (inner / 2 + 0.02), seat_top + 0.22), seat_rgb))
        parts.append(_box((0.04, 0.04, 0.22),
                          (seat_x + seat_len * 0.3, s * (inner / 2 + 0.02), seat_top + 0.1),
                          FRAME_RGB))
    foot_x = x_front - 0.12
    parts.append(_box((0.18, inner * 0.8, 0.03), (foot_x, 0.0, 0.12), FRAME_RGB))
    post = seat_top - 0.12
    parts.append(_box((0.03, 0.03, post), (foot_x - 0.08, 0.0, 0.12 + post / 2), FRAME_RGB))
    mesh = trimesh.util.concatenate(parts)
    return mesh


def glb_bytes(vp: VehicleParams | None = None,
              seat_rgb: tuple[int, int, int] = CHAIR_RGB) -> bytes:
    """GLB of :func:`build_wheelchair`."""
    return build_wheelchair(vp, seat_rgb).export(file_type="glb")


def write_asset(path: Path = ASSET_PATH, vp: VehicleParams | None = None) -> Path:
    """Write the GLB atomically (temporary file + rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = glb_bytes(vp)
    atomic_write(path, data)
    return path


def wheelchair_glb(vp: VehicleParams | None = None,
                   seat_rgb: tuple[int, int, int] = CHAIR_RGB) -> bytes:
    """The chair GLB: the stored asset for the default vehicle and colour (rebuilt if
    missing), a fresh build for any other vehicle or colour."""
    vp = vp or VehicleParams()
    if seat_rgb != CHAIR_RGB:
        return glb_bytes(vp, seat_rgb)
    if vp == VehicleParams():
        if not ASSET_PATH.exists():
            try:
                write_asset(ASSET_PATH, vp)
            except OSError:
                return glb_bytes(vp)
        return ASSET_PATH.read_bytes()
    return glb_bytes(vp)


def _hue_deg(r: np.ndarray, g: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(np.sqrt(3.0) * (g - b), 2.0 * r - g - b)) % 360.0


def chair_mask(img: np.ndarray, hue_tol_deg: float = 12.0,
               rgb: tuple[int, int, int] = CHAIR_RGB) -> np.ndarray:
    """Pixels (h, w) of an RGB screenshot (h, w, 3) showing the upholstery colour ``rgb``
    under any shading: hue within ``hue_tol_deg`` of it, saturated and not dark."""
    x = np.asarray(img, dtype=float)[..., :3]
    mx, mn = x.max(axis=-1), x.min(axis=-1)
    sat = (mx - mn) / np.maximum(mx, 1.0)
    hue = _hue_deg(x[..., 0], x[..., 1], x[..., 2])
    ref = _hue_deg(*(np.array(c, float) for c in rgb))
    dh = np.abs((hue - ref + 180.0) % 360.0 - 180.0)
    return (dh < hue_tol_deg) & (sat > 0.6) & (mx > 80)


def chair_pixel_count(img: np.ndarray, hue_tol_deg: float = 12.0,
                      rgb: tuple[int, int, int] = CHAIR_RGB) -> int:
    """How many pixels :func:`chair_mask` finds."""
    return int(np.sum(chair_mask(img, hue_tol_deg, rgb)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Build assets/wheelchair.glb from VehicleParams.")
    ap.add_argument("--out", type=Path, default=ASSET_PATH)
    args = ap.parse_args(argv)
    p = write_asset(args.out)
    m = build_wheelchair()
    print(f"wrote {p} ({p.stat().st_size} bytes, extents {np.round(m.extents, 3).tolist()} m)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
