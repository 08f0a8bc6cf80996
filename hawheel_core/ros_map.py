"""Import of a ROS ``map_server`` map (YAML + PGM) as a binary occupancy layer.

This is a file edge (like ``scenario``): it reads files and YAML; the decoding
itself (:func:`occupancy_from_image`) is pure numpy.

YAML keys (map_server): ``image`` (path, relative to the YAML file), ``resolution``
[m/cell], ``origin`` [x, y, yaw] (world pose of the lower-left pixel's corner; yaw
must be 0), ``negate`` (0/1), ``occupied_thresh``, ``free_thresh``, ``mode``
(``trinary`` default, ``scale`` or ``raw``).

Decoding of a pixel value ``v`` with maximum ``M`` (255 for 8-bit images):
``p = (M - v) / M`` (``p = v / M`` when negate = 1).

* trinary / scale: occupied when ``p > occupied_thresh``, free when
  ``p < free_thresh``; anything in between is *unknown* (trinary) or a graded cost
  (scale), and both are treated as **occupied** here (a collision layer must be
  conservative; pass ``unknown_occupied=False`` to treat them as free).
* raw: ``v`` is the occupancy in percent; ``v > 100 occupied_thresh`` is occupied,
  values above 100 (255 = unknown) follow ``unknown_occupied``.

Image row 0 is the top of the map (maximum y); the layer returned is flipped so
that row 0 (iy = 0) is at the bottom, as in :class:`hawheel_core.maps.LayeredMap`.
Images: PGM binary (P5, 8 or 16 bit) and ASCII (P2), read with numpy.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

MODES = ("trinary", "scale", "raw")


def _tokens(data: bytes, count: int, start: int, where: Path) -> tuple[list[bytes], int]:
    """Read ``count`` whitespace-separated header tokens (skipping # comments)."""
    out: list[bytes] = []
    i, n = start, len(data)
    while len(out) < count:
        while i < n and data[i : i + 1].isspace():
            i += 1
        if i < n and data[i : i + 1] == b"#":
            while i < n and data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        j = i
        while j < n and not data[j : j + 1].isspace() and data[j : j + 1] != b"#":
            j += 1
        if j == i:
            raise ValueError(f"{where}: truncated PGM header")
        out.append(data[i:j])
        i = j
    return out, i


def read_pgm(path: str | Path) -> tuple[np.ndarray, int]:
    """Pixels (h, w) int (row 0 = top) and the maximum value of a P5 or P2 PGM file."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read map image ({exc.strerror or exc})") from None
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise ValueError(f"{p}: not a PGM image (magic {magic!r}; expected P5 or P2)")
    (w_s, h_s, m_s), i = _tokens(data, 3, 2, p)
    try:
        w, h, maxval = int(w_s), int(h_s), int(m_s)
    except ValueError:
        raise ValueError(f"{p}: bad PGM header (width, height, maxval)") from None
    if w <= 0 or h <= 0 or not 0 < maxval < 65536:
        raise ValueError(f"{p}: bad PGM size {w} x {h} or maxval {maxval}")
    if magic == b"P5":
        i += 1  # exactly one whitespace byte after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
        need = w * h * dtype.itemsize
        raw = data[i : i + need]
        if len(raw) < need:
            raise ValueError(f"{p}: truncated PGM data ({len(raw)} of {need} bytes)")
        img = np.frombuffer(raw, dtype=dtype).astype(np.int64).reshape(h, w)
    else:
        try:
            vals = np.array(data[i:].split(), dtype=np.int64)
        except ValueError:
            raise ValueError(f"{p}: non-numeric pixel in ASCII PGM") from None
        if vals.size < w * h:
            raise ValueError(f"{p}: truncated PGM data ({vals.size} of {w * h} pixels)")
        img = vals[: w * h].reshape(h, w)
    if img.size and img.max() > maxval:
        raise ValueError(f"{p}: pixel value {int(img.max())} above maxval {maxval}")
    return img, maxval


def occupancy_from_image(img: np.ndarray, maxval: int, negate: bool, occupied_thresh: float,
                         free_thresh: float, mode: str = "trinary",
                         unknown_occupied: bool = True) -> np.ndarray:
    """Occupancy (h, w) bool of image pixels (h, w) (same row order; see module docstring)."""
    v = np.asarray(img, dtype=float)
    if mode == "raw":
        occ = v > 100.0 * occupied_thresh
        unknown = v > 100.0
        return np.where(unknown, unknown_occupied, occ)
    if mode not in MODES:
        raise ValueError(f"unknown map mode {mode!r}; expected one of {', '.join(MODES)}")
    p = v / maxval if negate else (maxval - v) / maxval
    occ = p > occupied_thresh
    free = p < free_thresh
    return occ | (~occ & ~free & unknown_occupied)


def _number(meta: dict[str, Any], key: str, where: Path, default: float | None = None) -> float:
    if key not in meta:
        if default is None:
            raise ValueError(f"{where}: missing key {key!r}")
        return default
    val = meta[key]
    if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
        raise ValueError(f"{where}: {key} must be a number, got {val!r}")
    return float(val)


def load_ros_map(yaml_path: str | Path,
                 unknown_occupied: bool = True) -> tuple[np.ndarray, np.ndarray, float]:
    """(occupancy (ny, nx) bool [iy, ix] with iy = 0 at the bottom, origin (2,) [m],
    resolution [m]) of a ROS map_server YAML file and its image.
    """
    yp = Path(yaml_path)
    try:
        text = yp.read_text()
    except OSError as exc:
        raise ValueError(f"{yp}: cannot read ROS map file ({exc.strerror or exc})") from None
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"{yp}: not valid YAML ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{yp}: a ROS map YAML must be a mapping of keys")
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise ValueError(f"{yp}: missing or bad key 'image'")
    res = _number(meta, "resolution", yp)
    if res <= 0.0:
        raise ValueError(f"{yp}: resolution must be positive, got {res}")
    origin = meta.get("origin")
    if (not isinstance(origin, list | tuple) or len(origin) not in (2, 3)
            or not all(isinstance(o, int | float) and not isinstance(o, bool)
                       and math.isfinite(o) for o in origin)):
        raise ValueError(f"{yp}: origin must be [x, y, yaw] numbers, got {origin!r}")
    if len(origin) == 3 and abs(float(origin[2])) > 1e-12:
        raise ValueError(f"{yp}: rotated maps (origin yaw {origin[2]}) are not supported")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise ValueError(f"{yp}: negate must be 0 or 1, got {negate!r}")
    occ_t = _number(meta, "occupied_thresh", yp, 0.65)
    free_t = _number(meta, "free_thresh", yp, 0.196)
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise ValueError(f"{yp}: need 0 <= free_thresh <= occupied_thresh <= 1, "
                         f"got {free_t} and {occ_t}")
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise ValueError(f"{yp}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    ip = Path(image).expanduser()
    ip = ip if ip.is_absolute() else yp.parent / ip
    if ip.suffix.lower() not in (".pgm", ".pnm", ""):
        raise ValueError(f"{yp}: image {ip.name} is not a PGM file (only PGM P5/P2 are read)")
    img, maxval = read_pgm(ip)
    occ = occupancy_from_image(img, maxval, bool(negate), occ_t, free_t, mode, unknown_occupied)
    return np.ascontiguousarray(occ[::-1]), np.array(origin[:2], dtype=float), res
