"""Reading a file named by the user, boundedly: regular files only, up to a size limit.

``/dev/zero`` would be read until memory runs out, a FIFO would block for ever, and a folder or a
device is not what anyone meant; :func:`read_regular` refuses them all without reading, and
refuses a file larger than the caller's limit (it never holds more than ``limit + 1`` bytes).
:func:`path_too_long` says, before any look at it, whether a path is longer than the system takes
(Python's ``Path.exists()`` would end in ``OSError: File name too long``).
"""

from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path

from tui_irl.base.atomic import describe


class UnreadableFile(ValueError):
    """A file that was not read; the message says why, without the file's name."""


def _limit(name: str, default: int) -> int:
    try:
        return os.pathconf("/", name)
    except (OSError, ValueError, AttributeError):
        return default


PATH_MAX = _limit("PC_PATH_MAX", 4096)
"""The longest path the system takes, in bytes, the closing NUL included (4096 on Linux)."""
NAME_MAX = _limit("PC_NAME_MAX", 255)
"""The longest name of one file or folder the system takes, in bytes (255 on most file systems)."""


def path_too_long(path: str | Path) -> str | None:
    """Why the system would refuse ``path`` as too long (``File name too long``), or None.

    Checked before the path is used, so that the error names the path (shortened) rather than
    ending in ``OSError``.
    """
    raw = os.fsencode(path)
    if len(raw) >= PATH_MAX:
        return f"the path is {len(raw):,} bytes long, more than the {PATH_MAX - 1:,} a path may have"
    longest = max(len(name) for name in raw.split(b"/"))
    if longest > NAME_MAX:
        return f"a name in it is {longest:,} bytes long, more than the {NAME_MAX} a file or folder name may have"
    return None


def shortened(text: str | Path, keep: int = 60) -> str:
    """``text`` as it is if it has at most ``keep`` characters, else its start and end around ``…``."""
    text = str(text)
    if len(text) <= keep:
        return text
    half = (keep - 1) // 2
    return f"{text[:half]}…{text[-half:]}"


_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a device"),
          (stat.S_ISBLK, "a device"), (stat.S_ISSOCK, "a socket"))


def _size(n: int) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.0f} {unit}" if n % scale == 0 else f"{n / scale:.1f} {unit}"
    return f"{n} bytes"


def read_regular(path: str | Path, limit: int) -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``limit`` bytes.

    The file is opened without blocking (a FIFO with no writer would otherwise hang the open)
    and checked with ``fstat`` before anything is read.

    Raises:
        UnreadableFile: why, as ``"it is a FIFO (named pipe), not a regular file"``, ``"it is
            larger than the 1 MiB limit"`` or ``"No such file or directory"``.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except IsADirectoryError:
        raise UnreadableFile("it is a folder") from None
    except OSError as exc:
        raise UnreadableFile(exc.strerror or str(exc)) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _KINDS if test(mode)), "a special file")
            raise UnreadableFile(f"it is {kind}, not a regular file")
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:
            raise UnreadableFile(f"it is larger than the {_size(limit)} limit")
        return b"".join(chunks)
    except OSError as exc:
        raise UnreadableFile(exc.strerror or str(exc)) from None
    finally:
        os.close(fd)


def make_folders(folder: Path, error: type[Exception] = OSError) -> list[Path]:
    """Make ``folder`` and the parents it lacks, one by one; returns those made, deepest first.

    (``Path.mkdir(parents=True)`` recurses once per missing folder: 2,000 of them end in
    ``RecursionError``.)

    Raises:
        error: (the class given) naming the folder if it cannot be made.
    """
    missing: list[Path] = []
    for f in (folder, *folder.parents):
        try:
            if f.is_dir():
                break
        except OSError:
            pass  # mkdir says why
        missing.append(f)
    made: list[Path] = []
    for f in reversed(missing):
        try:
            f.mkdir()
        except FileExistsError:
            if f.is_dir():  # made by another process meanwhile
                continue
            remove_empty(made[::-1])
            raise error(f"cannot make folder {shortened(folder, 200)}: a file is in the way") from None
        except OSError as exc:
            remove_empty(made[::-1])
            reason = "a file is in the way" if isinstance(exc, NotADirectoryError) else describe(exc)
            raise error(f"cannot make folder {shortened(folder, 200)}: {reason}") from None
        made.append(f)
    return made[::-1]


def remove_empty(folders: list[Path]) -> None:
    """Remove the folders (deepest first) that are still empty."""
    for f in folders:
        with contextlib.suppress(OSError):
            f.rmdir()
