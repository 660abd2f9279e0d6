"""An exclusive lock between processes: ``flock`` on a lock file.

The participant lock of a study (:class:`tui_irl.session.study.Lock`) is this lock with the
study's errors.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import json
import os
import socket
import time
from pathlib import Path

from tui_irl.base.atomic import describe
from tui_irl.base.errors import UserError
from tui_irl.base.files import make_folders, remove_empty, shortened

BUSY_SECONDS = 0.1
"""How long :meth:`Lock.acquire` tries again while a lock is taken: :meth:`Lock.holder` takes it
for a moment to look."""


class LockHeld(UserError):
    """A lock that another process (or another lock of this one) holds; the message names it."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")


def _abridged(path: str | Path) -> str:
    return shortened(path, 200)


class Lock:
    """An exclusive lock: ``flock`` on a lock file, which the kernel lets go when its holder ends.

    However the holder ends (SIGKILL included), its lock ends with it, so there is no stale lock
    to detect and take over: a lock file left by a process that is gone, or by an earlier version
    of tui-irl (whose lock was the file's being there), holds nothing. The file holds the holder's
    ``{"pid", "host", "since"}`` for the message that refuses a second process, and is removed
    on :meth:`release`.

    Raises:
        LockHeld: from :meth:`acquire` if another process (or another lock of this one) holds it
            (:attr:`held_error`, a subclass, if one is set).
    """

    error: type[Exception] = OSError
    """What :meth:`acquire` raises when the lock file cannot be made or written (a message naming it)."""
    held_error: type[LockHeld] = LockHeld
    """What :meth:`acquire` raises when another process holds the lock."""

    def __init__(self, path: Path, what: str) -> None:
        self.path = path
        self.what = what
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None

    def holder(self) -> dict | None:
        """The record of the process that holds the lock, or None if no process holds it."""
        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError:  # no lock file: free (one that cannot be opened cannot be locked either)
            return None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)  # shared: lookers do not stop each other
            except BlockingIOError:
                return _record(fd)
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    def acquire(self) -> Lock:
        """Take the lock, or refuse at once (within :data:`BUSY_SECONDS`) if it is held.

        Raises:
            LockHeld: naming the holder if the lock is held.
            error: naming the file if it cannot be made.
        """
        if self._fd is not None:
            return self
        made = make_folders(self.path.parent, self.error)
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                remove_empty(made)
                raise self.error(f"cannot create lock {_abridged(self.path)}: {describe(exc)}") from None
            if not _flock(fd):
                holder = _record(fd)
                os.close(fd)
                raise self.held_error(f"{self.what} is running already (pid {holder['pid']} on {holder['host']}, "
                                 f"since {holder['since']})")
            if _same_file(fd, self.path):
                break
            os.close(fd)  # released and removed between the open and the lock: lock the new file
        record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": _now()}).encode()
        try:
            os.ftruncate(fd, 0)
            if os.pwrite(fd, record, 0) != len(record):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        except OSError as exc:  # a full disk: leave no empty lock file behind
            with contextlib.suppress(OSError):
                self.path.unlink()
            os.close(fd)
            remove_empty(made)
            raise self.error(f"cannot write lock {_abridged(self.path)}: {describe(exc)}") from None
        self._fd = fd
        return self

    def release(self) -> None:
        """Let the lock go and remove its file (only while it is still this lock's file)."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        if _same_file(fd, self.path):
            with contextlib.suppress(OSError):
                self.path.unlink()  # still locked here: a process that opened it meanwhile sees it gone
        os.close(fd)

    def __enter__(self) -> Lock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _flock(fd: int) -> bool:
    """Lock ``fd`` exclusively without waiting; True if taken (tried again for :data:`BUSY_SECONDS`)."""
    deadline = time.monotonic() + BUSY_SECONDS
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd``."""
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _record(fd: int) -> dict:
    """The holder's record in a lock file, ``?`` for what it does not say (it may be being written)."""
    try:
        info = json.loads(os.pread(fd, 4096, 0))
    except (OSError, ValueError):
        info = None
    if not isinstance(info, dict):
        info = {}
    return {"pid": str(info.get("pid", "?")), "host": str(info.get("host", "?")),
            "since": str(info.get("since", "just now"))}
