"""Safe reading and atomic writing of user-named files (issue 21).

* :func:`read_regular_file` reads a regular file only (a FIFO, a device such as
  ``/dev/zero``, a directory or a socket is refused without blocking), at most
  ``max_bytes``, and never puts the file's content in an error.
* :func:`atomic_write` / :func:`atomic_writer` (a ``with`` block giving a file object,
  for streamed writes) replace a file in one rename: the target is always the old or
  the new content. They keep its mode (and owner where allowed), write through a
  symlink (or refuse it with ``follow_symlinks=False``), replace only a regular file and
  remove stale temporary files of their own naming (``.NAME.PID.RANDOM.hawheel-tmp``).
* :func:`check_writable` does the same checks before any work starts (the CLI's
  ``--out``), by creating and removing a temporary file where the write will go.

Every failure is a :class:`FileError` (an ``OSError``) whose message names the file
and, when given, what it is (``what``, e.g. ``"map.ros_map.yaml"`` or ``"--out"``).
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
import time
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

#: Suffix of this module's temporary files (stale ones are removed by the next write).
TMP_SUFFIX = ".hawheel-tmp"
#: A temporary file of a live process older than this is stale too (pid reuse) [s].
STALE_AGE_S = 24 * 3600.0


class FileError(OSError):
    """A file that cannot be read or written safely; ``str()`` names it, never its content."""

    def __init__(self, path: str | os.PathLike, reason: str, what: str = "",
                 err: int = errno.EINVAL) -> None:
        super().__init__(err, reason, str(path))
        self.path = str(path)
        self.reason = reason
        self.what = what

    def __str__(self) -> str:
        head = f"{self.what}: " if self.what else ""
        return f"{head}{self.path}: {self.reason}"


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a special file"


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def read_regular_file(path: str | os.PathLike, max_bytes: int, what: str = "",
                      follow_symlinks: bool = True) -> bytes:
    """The bytes of the regular file ``path`` (at most ``max_bytes``); FileError otherwise.

    Opened non-blocking, so a FIFO is refused instead of waiting for a writer.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    if not follow_symlinks:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise FileError(path, "file not found", what, errno.ENOENT) from None
    except IsADirectoryError:
        raise FileError(path, "is a directory, not a file", what, errno.EISDIR) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow_symlinks:
            raise FileError(path, "is a symbolic link (refused)", what, errno.ELOOP) from None
        raise FileError(path, f"cannot open: {_reason(exc)}", what, exc.errno or 0) from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise FileError(path, "is a directory, not a file", what, errno.EISDIR)
        if not stat.S_ISREG(st.st_mode):
            raise FileError(path, f"not a regular file ({_kind(st.st_mode)})", what)
        if st.st_size > max_bytes:
            raise FileError(path, f"file larger than {max_bytes} bytes ({st.st_size})", what,
                            errno.EFBIG)
        chunks, left = [], max_bytes + 1
        while left > 0:
            b = os.read(fd, min(left, 1 << 20))
            if not b:
                break
            chunks.append(b)
            left -= len(b)
        data = b"".join(chunks)
        if len(data) > max_bytes:  # grew while we read
            raise FileError(path, f"file larger than {max_bytes} bytes", what, errno.EFBIG)
        return data
    except FileError:
        raise
    except OSError as exc:
        raise FileError(path, f"cannot read: {_reason(exc)}", what, exc.errno or 0) from None
    finally:
        os.close(fd)


def _target(path: str | os.PathLike, what: str, follow_symlinks: bool) -> Path:
    """The file a write to ``path`` replaces (through a symlink), after the safety checks."""
    p = Path(path)
    if p.name in ("", ".", ".."):
        raise FileError(path, "is a directory, not a file", what, errno.EISDIR)
    if p.is_symlink():
        if not follow_symlinks:
            raise FileError(path, "is a symbolic link (refused)", what, errno.ELOOP)
        p = Path(os.path.realpath(p))
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise FileError(path, f"cannot write: {_reason(exc)}", what, exc.errno or 0) from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise FileError(path, "is a directory, not a file", what, errno.EISDIR)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise FileError(path, f"not a regular file ({_kind(st.st_mode)}); only a regular "
                        "file is replaced", what)
    parent = p.parent
    if not parent.is_dir():
        raise FileError(path, f"folder {parent} does not exist", what, errno.ENOENT)
    return p


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _tmp_name(target: Path) -> Path:
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}{TMP_SUFFIX}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, not ours
        return True
    return True


def clean_stale_temps(target: str | os.PathLike) -> int:
    """Remove this module's temporary files for ``target`` whose writer is gone; the count."""
    target = Path(target)
    prefix = f".{target.name}."
    removed = 0
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return 0
    now = time.time()
    for e in entries:
        name = e.name
        if not (name.startswith(prefix) and name.endswith(TMP_SUFFIX)):
            continue
        parts = name[len(prefix):-len(TMP_SUFFIX)].split(".")
        if len(parts) != 2 or not parts[0].isdigit():
            continue
        try:
            st = e.stat(follow_symlinks=False)
            if not stat.S_ISREG(st.st_mode):
                continue
            pid = int(parts[0])
            if pid != os.getpid() and _alive(pid) and now - st.st_mtime < STALE_AGE_S:
                continue
            if pid == os.getpid() and now - st.st_mtime < STALE_AGE_S:
                continue  # another thread of ours may be writing it
            os.unlink(e.path)
            removed += 1
        except OSError:
            continue
    return removed


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def check_writable(path: str | os.PathLike, what: str = "",
                   follow_symlinks: bool = True) -> Path:
    """Raise FileError unless :func:`atomic_write` to ``path`` can work; the target path.

    Creates and removes one temporary file next to the target, so a read-only
    folder, ``/proc/...`` or a missing folder is found before any work starts.
    """
    target = _target(path, what, follow_symlinks)
    tmp = _tmp_name(target)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0),
                     0o600)
    except OSError as exc:
        raise FileError(path, f"cannot write here: {_reason(exc)}", what,
                        exc.errno or 0) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    return target


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike, what: str = "", follow_symlinks: bool = True,
                  mode: int | None = None, durable: bool = True) -> Iterator[BinaryIO]:
    """A binary file whose content replaces ``path`` in one rename when the block ends.

    The safety rules of :func:`atomic_write` (which writes through this) hold: mode and
    owner kept, symlinks written through or refused, only a regular file replaced. On an
    error or interrupt in the block the target is untouched and the temporary file
    removed; an ``OSError`` becomes a :class:`FileError` naming ``path``. Streamed
    writers (``numpy.lib.format.write_array``, ``zipfile``) write into the file object.
    ``durable=False`` skips the fsyncs (for caches that are rebuilt when damaged).
    """
    target = _target(path, what, follow_symlinks)
    clean_stale_temps(target)
    owner = None
    try:
        st = os.stat(target)
        new_mode, owner = stat.S_IMODE(st.st_mode), (st.st_uid, st.st_gid)
    except FileNotFoundError:
        new_mode = _default_mode() if mode is None else mode
    except OSError as exc:
        raise FileError(path, f"cannot write: {_reason(exc)}", what, exc.errno or 0) from None
    tmp = _tmp_name(target)
    done = False
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0),
                     0o600)
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fchmod(fd, new_mode)
            if owner is not None and (os.geteuid() == 0 or owner[0] == os.geteuid()):
                with contextlib.suppress(OSError):
                    os.fchown(fd, *owner)
                    os.fchmod(fd, new_mode)  # chown may clear set-id bits
            if durable:
                os.fsync(fd)
        os.replace(tmp, target)
        done = True
    except FileError:
        raise
    except OSError as exc:
        raise FileError(path, f"cannot write: {_reason(exc)}", what, exc.errno or 0) from None
    finally:
        if not done:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    if durable:
        _fsync_dir(target.parent)


def atomic_write(path: str | os.PathLike, data: bytes | str, what: str = "",
                 follow_symlinks: bool = True, mode: int | None = None,
                 durable: bool = True) -> Path:
    """Replace ``path`` with ``data`` atomically (temp file, fsync, rename); the path written.

    ``str`` data is written as UTF-8. The new file gets the old one's mode (and owner,
    where permitted), else ``mode`` or 0666 minus the umask. A symlink is written
    through (the file it names is replaced, the link kept) unless ``follow_symlinks``
    is False, which refuses it. A directory, FIFO, device or socket is never replaced.
    On any failure (or interrupt) the target is untouched and the temp file removed.
    """
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    with atomic_writer(path, what, follow_symlinks, mode, durable) as f:
        f.write(raw)
    return _target(path, what, follow_symlinks)


__all__ = [
    "STALE_AGE_S",
    "TMP_SUFFIX",
    "FileError",
    "atomic_write",
    "atomic_writer",
    "check_writable",
    "clean_stale_temps",
    "read_regular_file",
]
