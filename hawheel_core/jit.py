"""numba for the core's kernels, with an on-disk cache that cannot go stale.

Every compiled kernel is declared with this module's :func:`njit` (``numba.njit`` with
``cache=True``). numba keys a cached function by its own file's time stamp, so a kernel
calling another module's kernel would keep a stale callee after an edit; the cache
therefore lives in ``<root>/<digest>``, the digest over the sources of every
``hawheel_core`` module that uses numba and numba's version (``root`` =
``$NUMBA_CACHE_DIR``, else ``$HAWHEEL_CACHE/numba``, default ``~/.cache/hawheel/numba``);
only the newest :data:`KEEP` directories stay. Import this module before a kernel is
decorated (the kernel modules import :func:`njit` from here).

Details: ``docs/internals.md`` (numba cache).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

import numba
from numba.core import config as _config

_PACKAGE = Path(__file__).resolve().parent
_USES_NUMBA = re.compile(r"^(from numba\b|import numba\b|from hawheel_core\.jit import)", re.M)
KEEP = 4
"""How many digest directories (this one included) stay in the cache root."""


def kernel_sources(package: Path = _PACKAGE) -> list[Path]:
    """The source files under ``package`` (``hawheel_core``) that use numba, sorted."""
    return [path for path in sorted(package.rglob("*.py"))
            if _USES_NUMBA.search(path.read_text(encoding="utf-8"))]


def source_digest(package: Path = _PACKAGE) -> str:
    """16 hex digits over numba's version and every kernel source (path and bytes)."""
    h = hashlib.sha256(numba.__version__.encode())
    for path in kernel_sources(package):
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """Where the per-digest cache directories live."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env)
    base = Path(os.environ.get("HAWHEEL_CACHE", Path.home() / ".cache" / "hawheel"))
    return base / "numba"


def prepare_cache_dir(root: Path, digest: str) -> Path | None:
    """Make ``root / digest`` (pruning old digests beyond KEEP); None if unwritable."""
    path = root / digest
    if path.is_dir():
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
        # caches of older sources: keep the newest few (other checkouts may share root)
        others = sorted((d for d in root.iterdir()
                         if d.is_dir() and d.name != digest and len(d.name) == 16),
                        key=lambda d: d.stat().st_mtime, reverse=True)
        for old in others[KEEP - 1:]:
            shutil.rmtree(old, ignore_errors=True)
    except OSError:
        return None
    return path


CACHE_DIR: Path | None = prepare_cache_dir(cache_root(), source_digest())
"""This process's numba cache directory (None: unwritable, numba keeps its default)."""
if CACHE_DIR is not None:
    _config.CACHE_DIR = str(CACHE_DIR)


#: Options of a helper kernel that only other kernels call: no Python / C entry points
#: (less to compile), numpy's error model (no division checks).
INNER = {"cache": True, "error_model": "numpy", "no_cpython_wrapper": True,
         "no_cfunc_wrapper": True}
#: Signature strings of C-contiguous float64 vectors / matrices and int64 vectors.
F1, F2, I1 = "f8[::1]", "f8[:, ::1]", "i8[::1]"


def njit(*args, **kwargs):
    """``numba.njit`` with ``cache=True`` (in :data:`CACHE_DIR`)."""
    kwargs.setdefault("cache", True)
    return numba.njit(*args, **kwargs)


def entry_point(kernel):
    """The compiled entry of a kernel with one explicit signature: calling it skips
    numba's argument typing (a named tuple of arrays is typed in Python, field by field:
    several µs a call). The caller must pass exactly the signature's types and layouts
    (the arrays it allocates itself)."""
    (sig,) = kernel.signatures
    return kernel.overloads[sig].entry_point
