"""One atomic write for every file made at once: temporary file, fsync, name, fsync of the folder.

The three writers — an export (:func:`tui_irl.analysis.export.write_atomic`), a study's JSON
files (:func:`tui_irl.session.study.write_json_atomic`) and a session log's header
(:class:`tui_irl.session.writer.LogWriter`) — all go through :mod:`tui_irl.base.atomic`, with
its one guarantee and the umask's mode.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

import pytest

from tui_irl.analysis.export import write_atomic as export_file
from tui_irl.base import atomic
from tui_irl.base.errors import UserError
from tui_irl.session import SessionConfig, open_log
from tui_irl.session.study import StudyError, write_json_atomic


def export(path: Path) -> Path:
    export_file(path, b"metric,value\n")
    return path


def export_again(path: Path) -> Path:
    path.write_text("old\n")
    export_file(path, b"metric,value\n", force=True)
    return path


def progress(path: Path) -> Path:
    write_json_atomic(path, {"format": "x", "name": "ü"})
    return path


def progress_again(path: Path) -> Path:
    path.write_text("{}\n")
    return progress(path)


def session_log(path: Path) -> Path:
    log = open_log(SessionConfig(seed=1, episodes=1), path.parent)
    log.close()
    return log.path


WRITERS = {"export": export, "export --force": export_again, "progress": progress,
           "progress again": progress_again, "session log": session_log}


@pytest.fixture
def events(monkeypatch) -> list[tuple[str, object]]:
    """What the process does to the disk, in order: each fsync (of a file or of which folder) and each name made."""
    seen: list[tuple[str, object]] = []
    real_fsync, real_link, real_replace = os.fsync, os.link, os.replace

    def fsync(fd: int) -> None:
        st = os.fstat(fd)
        seen.append(("sync folder", st.st_ino) if stat.S_ISDIR(st.st_mode) else ("sync file", None))
        real_fsync(fd)

    def link(src, dst, **kw) -> None:
        real_link(src, dst, **kw)
        seen.append(("name", Path(dst).name))

    def replace(src, dst, **kw) -> None:
        real_replace(src, dst, **kw)
        seen.append(("name", Path(dst).name))

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "link", link)
    monkeypatch.setattr(os, "replace", replace)
    return seen


@pytest.mark.parametrize("writer", list(WRITERS))
def test_every_writer_syncs_the_file_names_it_then_syncs_its_folder(tmp_path, events, writer):
    path = WRITERS[writer](tmp_path / "out.file")
    folder = os.stat(path.parent).st_ino
    named = next(i for i, e in enumerate(events) if e == ("name", path.name))
    assert ("sync file", None) in events[:named], events  # the bytes are on the disk before the name
    assert ("sync folder", folder) in events[named + 1:], events  # and the name after it
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left


@pytest.mark.parametrize("umask", [0o002, 0o022, 0o077])
@pytest.mark.parametrize("writer", list(WRITERS))
def test_every_writer_gives_the_file_the_umasks_mode(tmp_path, writer, umask):
    old = os.umask(umask)
    try:
        path = WRITERS[writer](tmp_path / "out.file")
    finally:
        os.umask(old)
    assert oct(stat.S_IMODE(path.stat().st_mode)) == oct(0o666 & ~umask)


def _full_disk(monkeypatch) -> None:
    real_write = os.write

    def write(fd: int, data) -> int:
        if os.readlink(f"/proc/self/fd/{fd}").endswith(".tmp"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", write)


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="the temporary file is told apart through /proc")
@pytest.mark.parametrize("replace", [False, True])
def test_a_full_disk_leaves_the_old_file_and_no_temporary_file(tmp_path, monkeypatch, replace):
    path = tmp_path / "table.csv"
    if replace:
        path.write_text("old\n")
    _full_disk(monkeypatch)
    with pytest.raises(OSError) as failed:
        atomic.write_atomic(path, b"new\n", replace=replace)
    assert atomic.describe(failed.value) == "the disk is full"
    assert sorted(p.name for p in tmp_path.iterdir()) == (["table.csv"] if replace else [])
    if replace:
        assert path.read_text() == "old\n"


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="the temporary file is told apart through /proc")
def test_the_callers_say_a_full_disk_in_one_line(tmp_path, monkeypatch):
    _full_disk(monkeypatch)
    with pytest.raises(UserError, match=r"^cannot write .*table\.csv: the disk is full$"):
        export_file(tmp_path / "table.csv", b"x")
    with pytest.raises(StudyError, match=r"^cannot write .*progress\.json: the disk is full$"):
        write_json_atomic(tmp_path / "progress.json", {})
    assert list(tmp_path.iterdir()) == []


def test_a_name_taken_meanwhile_is_never_replaced(tmp_path, monkeypatch):
    path = tmp_path / "figure.svg"
    real_link = os.link

    def link(src, dst, **kw) -> None:
        Path(dst).write_text("someone else's\n")  # made between the check and the link
        real_link(src, dst, **kw)

    monkeypatch.setattr(os, "link", link)
    with pytest.raises(FileExistsError):
        atomic.write_atomic(path, b"mine\n")
    assert path.read_text() == "someone else's\n"
    assert [p.name for p in tmp_path.iterdir()] == ["figure.svg"]


def test_a_long_name_still_gets_a_temporary_file(tmp_path):
    path = tmp_path / ("é" * 125 + ".csv")  # 254 bytes: the name fits in NAME_MAX (255), ".NAME.XXXX.tmp" would not
    atomic.write_atomic(path, b"x")
    assert path.read_bytes() == b"x"
