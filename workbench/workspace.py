"""The one folder the workbench reads and writes: scenario files by name, never by path.

A name is a relative POSIX path of plain parts (letters, digits, ``_ - .``, no part
starting with a dot) ending in ``.yaml`` / ``.yml`` (added when missing). Absolute
paths, ``..``, backslashes and NUL are refused; every existing component from the
root down is ``lstat``-ed, so no symlink (inside or escaping) is followed, and only
regular files are read or replaced. Files shipped with hawheel (``bundled``) are
never overwritten unless the caller confirms (see :class:`workbench.files.FilesPanel`).
"""

from __future__ import annotations

import os
import re
import stat
import subprocess
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from workbench import facade

SUFFIXES = (".yaml", ".yml")
MAX_NAME_CHARS = 200
#: Most files listed in the workspace (the rest are not offered).
MAX_LISTED = 2000
_PART = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


class WorkspaceError(ValueError):
    """A name the workspace refuses (the message says why)."""


@dataclass(frozen=True)
class Entry:
    """A resolved name: ``path`` is inside the workspace, no component a symlink."""

    name: str
    path: Path
    exists: bool
    bundled: bool


def _bundled_names(root: Path) -> frozenset[str]:
    """Names of the files hawheel ships in ``root`` (only for the repo's scenarios
    folder): git's tracked files there, else every file present at start."""
    if root != facade.SCENARIO_DIR.resolve():
        return frozenset()
    try:
        out = subprocess.run(["git", "-C", str(root), "ls-files", "-z", "--", "."],
                             capture_output=True, timeout=10, check=True).stdout
        names = {n for n in out.decode("utf-8", "replace").split("\0") if n}
        if names:
            return frozenset(n for n in names if n.endswith(SUFFIXES))
    except (OSError, subprocess.SubprocessError):
        pass
    return frozenset(_walk(root))


def _walk(root: Path) -> list[str]:
    """Regular scenario files under ``root``, not entering symlinked folders."""
    found: list[str] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        dirnames[:] = sorted(d for d in dirnames if _PART.match(d))
        for f in sorted(filenames):
            if not (_PART.match(f) and f.endswith(SUFFIXES)):
                continue
            p = Path(dirpath) / f
            try:
                if stat.S_ISREG(os.lstat(p).st_mode):
                    found.append(PurePosixPath(p.relative_to(root)).as_posix())
            except OSError:
                continue
            if len(found) >= MAX_LISTED:
                return found
    return found


class Workspace:
    """Scenario files under ``root``, addressed by name."""

    def __init__(self, root: str | os.PathLike) -> None:
        r = Path(root).expanduser()
        if not r.is_dir():
            raise WorkspaceError(f"workspace {r} is not a folder")
        self.root = r.resolve()
        self.bundled = _bundled_names(self.root)

    def names(self) -> list[str]:
        """Every scenario file in the workspace (sorted names)."""
        return sorted(_walk(self.root))

    def check_name(self, name: object) -> str:
        """The normalised name, or :class:`WorkspaceError` saying what is wrong."""
        if not isinstance(name, str):
            raise WorkspaceError("a scenario name must be text")
        s = name.strip()
        if not s:
            raise WorkspaceError("empty name")
        if len(s) > MAX_NAME_CHARS:
            raise WorkspaceError(f"name longer than {MAX_NAME_CHARS} characters")
        if "\0" in s or "\\" in s:
            raise WorkspaceError("a name cannot hold NUL or backslashes")
        if s.startswith(("/", "~")) or re.match(r"^[A-Za-z]:", s):
            raise WorkspaceError(f"{s!r}: absolute paths are refused; give a name inside "
                                 f"the workspace")
        parts = s.split("/")
        if any(p == ".." for p in parts):
            raise WorkspaceError(f"{s!r}: '..' is refused; names stay inside the workspace")
        parts = [p for p in parts if p not in ("", ".")]
        bad = [p for p in parts if not _PART.match(p)]
        if not parts or bad:
            raise WorkspaceError(f"{s!r}: use letters, digits, '_', '-' and '.' "
                                 f"(not starting with '.')")
        if not parts[-1].endswith(SUFFIXES):
            parts[-1] += ".yaml"
        return "/".join(parts)

    def entry(self, name: object) -> Entry:
        """Resolve ``name`` without following any symlink; refuse anything but a
        regular file (or a missing file in an existing folder)."""
        norm = self.check_name(name)
        p = self.root
        parts = norm.split("/")
        for i, part in enumerate(parts):
            p = p / part
            try:
                st = os.lstat(p)
            except FileNotFoundError:
                if i < len(parts) - 1:
                    raise WorkspaceError(f"{norm!r}: no folder {'/'.join(parts[:i + 1])!r} "
                                         f"in the workspace") from None
                return Entry(norm, p, False, norm in self.bundled)
            except OSError as exc:
                raise WorkspaceError(f"{norm!r}: {exc.strerror}") from None
            if stat.S_ISLNK(st.st_mode):
                raise WorkspaceError(f"{norm!r}: symbolic links are not followed")
            last = i == len(parts) - 1
            if not last and not stat.S_ISDIR(st.st_mode):
                raise WorkspaceError(f"{norm!r}: {'/'.join(parts[:i + 1])!r} is not a folder")
            if last and not stat.S_ISREG(st.st_mode):
                raise WorkspaceError(f"{norm!r}: not a regular file")
        return Entry(norm, p, True, norm in self.bundled)

    def existing(self, name: object) -> Entry:
        e = self.entry(name)
        if not e.exists:
            raise WorkspaceError(f"{e.name!r}: no such scenario in the workspace")
        return e

    def name_of(self, path: str | os.PathLike | None) -> str | None:
        """The workspace name of ``path`` if it is a scenario file inside, else None."""
        if path is None:
            return None
        try:
            rel = Path(path).resolve().relative_to(self.root)
            e = self.entry(PurePosixPath(rel).as_posix())
        except (ValueError, WorkspaceError):
            return None
        return e.name if e.exists else None

    def free_name(self, stem: str) -> str:
        """``stem.yaml`` or ``stem-2.yaml`` ...: a name no file has yet."""
        base = re.sub(r"[^A-Za-z0-9_.\-]", "_", stem).lstrip("._-") or "my_scene"
        for k in range(1, 1000):
            name = f"{base}.yaml" if k == 1 else f"{base}-{k}.yaml"
            try:
                if not self.entry(name).exists:
                    return name
            except WorkspaceError:
                continue
        raise WorkspaceError("no free name")
