"""Files that come into being whole: the one way tui-irl writes a file atomically.

Every file tui-irl makes at once — an export, a figure, a snapshot, a study's progress, the
header of a session log — is written with one guarantee:

1. the bytes go to a temporary file in the file's own folder: a file without a name where the
   file system has them (Linux ``O_TMPFILE``, for :func:`create_whole`), else a hidden
   ``.NAME.XXXXXXXX.tmp`` (never a name tui-irl reads);
2. the temporary file is synced to the disk (``fsync``);
3. it gets its name: ``link`` where an existing file must never be replaced, ``rename``
   where it is (``--force``, a progress file written again);
4. the folder is synced, so that the name too survives a power cut.

A reader sees the old file or the whole new one, never part of one, and a kill at any moment
leaves at most the hidden temporary file, never a half-written file under the real name. The
file's mode is any new file's of the user's, ``0o666`` less the umask: the system applies the
umask to the mode the temporary file is opened with (nothing is read from ``/proc``).
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Iterable
from pathlib import Path

MODE = 0o666
"""The mode a new file is opened with; the system takes the umask off it."""

_UNSYNCABLE = (errno.EINVAL, errno.EROFS, errno.ENOTSUP, errno.EOPNOTSUPP)
"""``fsync`` errors of a file system that does not sync (a pipe-like or read-only one): no failure."""

__all__ = ["MODE", "create_whole", "describe", "sync_folder", "write_all", "write_atomic"]


def describe(exc: OSError) -> str:
    """What an ``OSError`` of a write means, in words (``the disk is full`` for ENOSPC)."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return "the disk is full"
    if exc.errno == errno.EFBIG:
        return "the file is larger than the file size limit allows"
    return exc.strerror or str(exc)


def write_all(fd: int, data: bytes | bytearray | memoryview) -> None:
    """Write all of ``data`` to ``fd`` (``os.write`` may write less than it is given)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _sync(fd: int) -> None:
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in _UNSYNCABLE:
            raise


def sync_folder(folder: Path) -> None:
    """Sync ``folder`` to the disk, so that the names made in it last (a no-op where it cannot be)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as exc:
        if exc.errno in (errno.EACCES, errno.EPERM):  # a folder that can be written but not read
            return
        raise
    try:
        _sync(fd)
    finally:
        os.close(fd)


def _hidden(path: Path) -> tuple[int, Path]:
    """A new hidden temporary file beside ``path``, open for writing, and its path."""
    name = path.name if len(os.fsencode(path.name)) <= 200 else path.name[:50]  # room for the rest
    for _ in range(100):
        temp = path.parent / f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), MODE), temp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(path))


def _open_unnamed(folder: Path) -> int | None:
    """A file without a name in ``folder`` (Linux ``O_TMPFILE``), or None where there is none."""
    flag = getattr(os, "O_TMPFILE", None)
    if flag is None or not os.path.isdir("/proc/self/fd"):
        return None
    try:
        return os.open(folder, flag | os.O_WRONLY | getattr(os, "O_CLOEXEC", 0), MODE)
    except OSError as exc:
        if exc.errno in (errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL):  # not on this file system
            return None
        raise


def write_atomic(path: Path, data: bytes | Iterable[bytes], *, replace: bool = False) -> None:
    """Write ``data`` to ``path`` whole, as the module says: temporary file, sync, name, sync folder.

    ``data`` is the bytes, or chunks of them made as they are written (a file larger than
    memory should hold at once). With ``replace`` an existing file at ``path`` is replaced
    (``rename``); without it the file is linked into place, which never replaces anything.

    Raises:
        FileExistsError: if ``path`` exists and ``replace`` is not set (even if it came meanwhile).
        OSError: if it cannot be written; the old file, if any, is left as it was and no
            temporary file is left behind.
    """
    path = Path(path)
    fd, temp = _hidden(path)
    try:
        try:
            for chunk in [data] if isinstance(data, (bytes, bytearray, memoryview)) else data:
                write_all(fd, chunk)
            _sync(fd)
        finally:
            os.close(fd)
        if replace:
            os.replace(temp, path)
        else:
            os.link(temp, path)
            os.unlink(temp)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise
    sync_folder(path.parent)


def create_whole(path: Path, first: bytes) -> int:
    """Create ``path`` holding ``first``, whole, and keep it open: the descriptor, at the end.

    For a file that goes on growing (a session log): its first bytes are written and synced as
    :func:`write_atomic` does, then linked under ``path`` — ``link`` never replaces an existing
    name — and the folder is synced. A file without a name is used where the file system has
    them, so that a kill leaves nothing behind; elsewhere the hidden temporary file is linked
    and removed, and a kill between the two leaves at most that hidden file.

    Raises:
        FileExistsError: if ``path`` exists.
        OSError: if the file cannot be made or written.
    """
    path = Path(path)
    fd = _open_unnamed(path.parent)
    if fd is not None:
        try:
            write_all(fd, first)
            _sync(fd)
            os.link(f"/proc/self/fd/{fd}", path)
        except FileExistsError:
            os.close(fd)
            raise
        except OSError:  # e.g. a /proc that does not link: the hidden file below
            os.close(fd)
            fd = None
        except BaseException:
            os.close(fd)
            raise
    if fd is None:
        fd, temp = _hidden(path)
        try:
            write_all(fd, first)
            _sync(fd)
            os.link(temp, path)
        except BaseException:
            os.close(fd)
            raise
        finally:
            with contextlib.suppress(OSError):
                os.unlink(temp)
    try:
        sync_folder(path.parent)
    except BaseException:
        os.close(fd)
        raise
    return fd
