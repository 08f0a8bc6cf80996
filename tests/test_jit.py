"""hawheel_core.jit: the numba cache directory follows every kernel source."""

from __future__ import annotations

import os
import time
from pathlib import Path

from numba.core import config

from hawheel_core import jit
from hawheel_core.mpc import askernel
from hawheel_core.rrt import treekernel


def _package(tmp: Path) -> Path:
    pkg = tmp / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "callee.py").write_text("from hawheel_core.jit import njit\n\n"
                                   "@njit\ndef f(x):\n    return x + 1\n")
    (pkg / "sub" / "caller.py").write_text("import numba\nfrom pkg.callee import f\n")
    (pkg / "plain.py").write_text('"""loads from numba\'s cache"""\nimport numpy\n')
    return pkg


def test_sources_are_the_modules_that_use_numba(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    assert [p.name for p in jit.kernel_sources(pkg)] == ["callee.py", "caller.py"]
    names = {p.name for p in jit.kernel_sources()}
    assert {"askernel.py", "qrupdate.py", "rows_kernel.py", "edgekernel.py",
            "treekernel.py"} <= names


def test_digest_changes_with_a_callee_not_with_other_modules(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    d0 = jit.source_digest(pkg)
    (pkg / "plain.py").write_text("import numpy  # edited\n")
    assert jit.source_digest(pkg) == d0
    # the stale-callee case: only the callee's module changes
    (pkg / "callee.py").write_text("from hawheel_core.jit import njit\n\n"
                                   "@njit\ndef f(x):\n    return x + 2\n")
    d1 = jit.source_digest(pkg)
    assert d1 != d0 and len(d1) == 16


def test_kernels_cache_in_the_digest_directory() -> None:
    assert jit.CACHE_DIR is not None
    assert jit.CACHE_DIR.name == jit.source_digest()
    assert str(jit.CACHE_DIR) == config.CACHE_DIR
    for kernel in (askernel.seed, treekernel.run_chunk):
        assert Path(kernel._cache._cache_path).is_relative_to(jit.CACHE_DIR)


def test_old_digests_are_pruned_to_keep(tmp_path: Path) -> None:
    root = tmp_path / "numba"
    for k in range(6):
        d = root / f"{k:016x}"
        d.mkdir(parents=True)
        os.utime(d, (time.time() - 100 + k, time.time() - 100 + k))
    (root / "notes").mkdir()  # not a digest directory: left alone
    path = jit.prepare_cache_dir(root, "f" * 16)
    assert path == root / ("f" * 16) and path.is_dir()
    left = sorted(d.name for d in root.iterdir())
    # the newest KEEP - 1 old ones stay, with the new one
    assert left == sorted([f"{k:016x}" for k in range(6 - (jit.KEEP - 1), 6)]
                          + ["f" * 16, "notes"])
    assert jit.prepare_cache_dir(root, "f" * 16) == path  # existing: nothing pruned
    assert len(list(root.iterdir())) == len(left)


def test_unwritable_root_gives_none(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert jit.prepare_cache_dir(blocker / "numba", "a" * 16) is None
