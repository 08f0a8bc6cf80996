"""Import of a ROS ``map_server`` map (YAML + PGM) as a binary occupancy layer.

A file edge (like ``scenario``); the decoding (:func:`occupancy_from_image`) is pure
numpy. YAML keys as map_server's (``image``, ``resolution``, ``origin`` with yaw 0,
``negate``, ``occupied_thresh``, ``free_thresh``, ``mode``: trinary, scale or raw);
pixel value v of maximum M reads as ``p = (M - v) / M`` (``v / M`` when negated).
Unknown and graded cells count as occupied (a collision layer must be conservative;
``unknown_occupied=False`` frees them). Image row 0 is the top of the map; the layer is
flipped so that row 0 is at the bottom (:class:`hawheel_core.maps.LayeredMap`). PGM P5
(8/16 bit) and P2. Both files must be regular files of bounded size (``MAX_YAML_BYTES``,
``MAX_CELLS``, ``MAX_ASCII_CELLS``), checked before the image is read; every error is a
ValueError naming the file and the key, never quoting the content.

Decoding rules in full: ``docs/internals.md`` (ROS map import).
"""

from __future__ import annotations

import math
import os
import re
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core.fileio import FileError, read_regular_file

MODES = ("trinary", "scale", "raw")
#: Largest map YAML file read [bytes].
MAX_YAML_BYTES = 1 << 16
#: Largest image read [pixels] (4096 x 4096: a 205 x 205 m floor at 5 cm).
MAX_CELLS = 1 << 24
#: Largest ASCII (P2) image read [pixels] (its text is parsed token by token).
MAX_ASCII_CELLS = 1 << 21
#: Bytes read for a PGM header (magic, width, height, maxval and comments).
_HEADER_BYTES = 4096


def read_regular(path: Path, cap: int, what: str) -> bytes:
    """At most ``cap`` bytes of a regular file (``fileio.read_regular_file``); ValueError
    naming ``what`` and the file when it is missing, not a regular file (FIFO, device,
    directory) or larger."""
    try:
        return read_regular_file(path, cap)
    except FileError as exc:
        raise ValueError(f"{path}: cannot read {what}: {exc.reason}") from None


def _read_head(p: Path, n: int) -> bytes:
    """The first ``n`` bytes of the regular file ``p`` (opened non-blocking: a FIFO or a
    device is refused, never waited on)."""
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise ValueError(f"{p}: cannot read map image: {exc.strerror or exc}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(f"{p}: cannot read map image: not a regular file")
        return os.read(fd, n)
    except OSError as exc:
        raise ValueError(f"{p}: cannot read map image: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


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


def _header(data: bytes, p: Path) -> tuple[bytes, int, int, int, int]:
    """Magic, width, height, maxval and the offset after maxval of a PGM header."""
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise ValueError(f"{p}: image is not a PGM file (expected magic P5 or P2)")
    (w_s, h_s, m_s), i = _tokens(data, 3, 2, p)
    try:
        w, h, maxval = int(w_s), int(h_s), int(m_s)
    except ValueError:
        raise ValueError(f"{p}: bad PGM header (width, height, maxval)") from None
    if w <= 0 or h <= 0 or not 0 < maxval < 65536:
        raise ValueError(f"{p}: bad PGM size {w} x {h} or maxval {maxval}")
    cap = MAX_CELLS if magic == b"P5" else MAX_ASCII_CELLS
    if w * h > cap:
        raise ValueError(f"{p}: image of {w} x {h} pixels is too large (at most {cap} pixels"
                         f"{'' if magic == b'P5' else ' in an ASCII PGM'})")
    return magic, w, h, maxval, i


def read_pgm(path: str | Path) -> tuple[np.ndarray, int]:
    """Pixels (h, w) int (row 0 = top) and the maximum value of a P5 or P2 PGM file."""
    p = Path(path)
    head = _read_head(p, _HEADER_BYTES)
    magic, w, h, maxval, _ = _header(head, p)
    per = (2 if maxval > 255 else 1) if magic == b"P5" else 6
    data = read_regular(p, _HEADER_BYTES + per * w * h + 1024, "map image")
    _, _, _, _, i = _header(data, p)
    if magic == b"P5":
        i += 1  # exactly one whitespace byte after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
        need = w * h * dtype.itemsize
        raw = data[i : i + need]
        if len(raw) < need:
            raise ValueError(f"{p}: truncated PGM data ({len(raw)} of {need} bytes)")
        img = np.frombuffer(raw, dtype=dtype).reshape(h, w)
    else:
        try:
            vals = np.array(data[i:].split(), dtype=np.int64)
        except ValueError:
            raise ValueError(f"{p}: non-numeric pixel in ASCII PGM") from None
        if vals.size < w * h:
            raise ValueError(f"{p}: truncated PGM data ({vals.size} of {w * h} pixels)")
        img = vals[: w * h].reshape(h, w)
    if img.size and int(img.max()) > maxval:
        raise ValueError(f"{p}: a pixel value is above maxval {maxval}")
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
        raise ValueError(f"{where}: {key} must be a finite number")
    return float(val)


def _meta(yp: Path) -> dict[str, Any]:
    """The map YAML's keys, read with the scenarios' bounded loader (depth, node count,
    duplicate keys); errors name the file and line, never the content."""
    from hawheel_core.scenario.yamlio import YamlSyntaxError, parse_yaml  # the file edge

    data = read_regular(yp, MAX_YAML_BYTES, "ROS map file")
    try:
        parsed = parse_yaml(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"{yp}: not a text (UTF-8) YAML file") from None
    except YamlSyntaxError as exc:
        at = f" at line {exc.line}" if exc.line is not None else ""
        raise ValueError(f"{yp}: not valid YAML{at}") from None
    if parsed.duplicates:
        (loc, line), = parsed.duplicates[:1]
        raise ValueError(f"{yp}: key {'.'.join(map(str, loc))} given twice (line {line})")
    meta = parsed.data
    if not isinstance(meta, dict):
        raise ValueError(f"{yp}: a ROS map YAML must be a mapping of keys")
    return meta


def load_ros_map(yaml_path: str | Path,
                 unknown_occupied: bool = True) -> tuple[np.ndarray, np.ndarray, float]:
    """(occupancy (ny, nx) bool [iy, ix] with iy = 0 at the bottom, origin (2,) [m],
    resolution [m]) of a ROS map_server YAML file and its image.
    """
    yp = Path(yaml_path)
    meta = _meta(yp)
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise ValueError(f"{yp}: missing key 'image' (the map image's path)"
                         if image is None else f"{yp}: image must be a file path")
    res = _number(meta, "resolution", yp)
    if res <= 0.0:
        raise ValueError(f"{yp}: resolution must be positive [m/cell]")
    origin = meta.get("origin")
    if (not isinstance(origin, list | tuple) or len(origin) not in (2, 3)
            or not all(isinstance(o, int | float) and not isinstance(o, bool)
                       and math.isfinite(o) for o in origin)):
        raise ValueError(f"{yp}: origin must be [x, y, yaw] (finite numbers)")
    if len(origin) == 3 and abs(float(origin[2])) > 1e-12:
        raise ValueError(f"{yp}: rotated maps (origin yaw != 0) are not supported")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise ValueError(f"{yp}: negate must be 0 or 1")
    occ_t = _number(meta, "occupied_thresh", yp, 0.65)
    free_t = _number(meta, "free_thresh", yp, 0.196)
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise ValueError(f"{yp}: need 0 <= free_thresh <= occupied_thresh <= 1")
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise ValueError(f"{yp}: mode must be one of {', '.join(MODES)}")
    ip = Path(image).expanduser()
    ip = ip if ip.is_absolute() else yp.parent / ip
    if ip.suffix.lower() not in (".pgm", ".pnm", ""):
        raise ValueError(f"{yp}: image {ip.name} is not a PGM file (only PGM P5/P2 are read)")
    img, maxval = read_pgm(ip)
    occ = occupancy_from_image(img, maxval, bool(negate), occ_t, free_t, mode, unknown_occupied)
    return np.ascontiguousarray(occ[::-1]), np.array(origin[:2], dtype=float), res


def _safe_stem(name: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.\-]", "_", Path(str(name)).stem).lstrip(".") or "map"
    return stem[:64]


def store_map_files(dest_dir: str | Path, yaml_name: str, yaml_bytes: bytes,
                    image_bytes: bytes) -> tuple[Path, np.ndarray]:
    """Write an uploaded ROS map (YAML + its image) into ``dest_dir`` as
    ``<stem>.yaml`` and ``<stem>.pgm`` (the YAML's ``image`` pointing at the latter) and
    check that it imports; (YAML path, extent [[x0, y0], [x1, y1]] (2, 2) [m]).

    ValueError (naming the upload and the key) leaves nothing behind: files are only
    written, atomically, once both have been checked from memory."""
    from hawheel_core.fileio import atomic_write

    if len(yaml_bytes) > MAX_YAML_BYTES:
        raise ValueError(f"{yaml_name}: ROS map file is too large "
                         f"(at most {MAX_YAML_BYTES} bytes)")
    where = Path(str(yaml_name)).name or "<upload>"
    from hawheel_core.scenario.yamlio import YamlSyntaxError, dump_yaml, parse_yaml  # file edge

    try:
        meta = parse_yaml(bytes(yaml_bytes).decode("utf-8")).data
    except (UnicodeDecodeError, YamlSyntaxError):
        raise ValueError(f"{where}: not a valid YAML text file") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("image"), str):
        raise ValueError(f"{where}: missing key 'image' (the map image's path)")
    stem = _safe_stem(where)
    dest = Path(dest_dir)
    with tempfile.TemporaryDirectory() as tmp:  # check the pair before writing anything
        t = Path(tmp)
        (t / f"{stem}.pgm").write_bytes(bytes(image_bytes))
        meta["image"] = f"{stem}.pgm"
        text = dump_yaml(meta)
        (t / f"{stem}.yaml").write_text(text)
        try:
            occ, origin, res = load_ros_map(t / f"{stem}.yaml")
        except ValueError as exc:
            raise ValueError(str(exc).replace(str(t) + os.sep, "")) from None
    dest.mkdir(parents=True, exist_ok=True)
    atomic_write(dest / f"{stem}.pgm", bytes(image_bytes))
    atomic_write(dest / f"{stem}.yaml", text)
    size = res * np.array([occ.shape[1], occ.shape[0]], float)
    return dest / f"{stem}.yaml", np.stack([origin, origin + size])
