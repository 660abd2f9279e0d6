"""No orphan files: a full disk, a kill while a log is created, files in a sessions folder that
are not logs, and --force in front of things that are not files."""

from __future__ import annotations

import contextlib
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from tui_irl.session import SessionConfig

from conftest import run_logged

ENV = {**{k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}, "COLUMNS": "250"}


def tui(*args: str, cwd: Path, preexec=None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=ENV, capture_output=True,
                          text=True, timeout=timeout, preexec_fn=preexec)


@contextlib.contextmanager
def full_disk(folder: Path):
    """A small tmpfs at ``folder``, filled to the last byte; None where mount is not permitted."""
    folder.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k,nr_inodes=64", "tmpfs", str(folder)],
                          capture_output=True)
    if done.returncode != 0:
        yield None
        return
    try:
        fd = os.open(folder / "filler", os.O_WRONLY | os.O_CREAT)
        with contextlib.suppress(OSError):
            while True:
                os.write(fd, b"x" * 512)
        os.close(fd)
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], capture_output=True)


def _limit_file_size():
    import resource

    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))


def test_a_full_disk_at_start_leaves_no_file_and_says_so(tmp_path):
    with full_disk(tmp_path / "full") as folder:
        if folder is not None:  # a real full file system
            done = tui("train", "--headless", "--episodes", "3", "--sessions-dir", str(folder), cwd=tmp_path)
            reason = "the disk is full"
        else:  # where mount is not permitted: a file size limit of 0 bytes
            folder = tmp_path / "full"
            done = tui("train", "--headless", "--episodes", "3", "--sessions-dir", str(folder), cwd=tmp_path,
                       preexec=_limit_file_size)
            reason = "file size limit"
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
        assert "cannot create session log" in done.stderr and reason in done.stderr
        assert "cannot find a free log file name" not in done.stderr
        left = sorted(p.name for p in folder.iterdir())
        assert left in ([], ["filler"]), left  # no empty log, no temporary file
        again = tui("sessions", "--sessions-dir", str(folder), cwd=tmp_path)
        assert again.returncode == 0 and "no session logs" in again.stdout


KILL_AT_LINK = """
import os, signal, sys
from tui_irl.session import SessionConfig, open_log
real_link = os.link
def link(src, dst, *a, **k):  # the kill comes after the file is made, before it has its name
    os.kill(os.getpid(), signal.SIGKILL)
os.link = link
open_log(SessionConfig(seed=1), sys.argv[1])
"""


def test_a_kill_while_a_log_is_created_leaves_nothing(tmp_path):
    sessions = tmp_path / "sessions"
    done = subprocess.run([sys.executable, "-c", KILL_AT_LINK, str(sessions)], env=ENV, capture_output=True,
                          timeout=60)
    assert done.returncode == -9
    assert list(sessions.iterdir()) == []  # no log without a header, and no hidden file either
    good = run_logged(SessionConfig(episodes=2, seed=3, teacher="oracle"), sessions)
    listing = tui("sessions", "--sessions-dir", str(sessions), cwd=tmp_path)
    assert listing.returncode == 0, listing.stderr
    assert good.stem in listing.stdout
    assert tui("compare", str(sessions), "--no-charts", cwd=tmp_path).returncode == 0


def test_folder_wide_commands_skip_files_that_are_not_logs_with_a_warning(tmp_path):
    sessions = tmp_path / "sessions"
    good = run_logged(SessionConfig(episodes=2, seed=3, teacher="oracle"), sessions)
    (sessions / "empty.jsonl").write_bytes(b"")
    (sessions / "cut-header.jsonl").write_bytes(good.read_bytes()[:40])
    (sessions / "notes.jsonl").write_text('{"type": "note", "text": "not a log"}\n')
    (sessions / "folder.jsonl").mkdir()
    os.mkfifo(sessions / "fifo.jsonl")  # reading it would wait for ever
    for args in (["sessions", "--sessions-dir", str(sessions)], ["compare", str(sessions), "--no-charts"]):
        done = tui(*args, cwd=tmp_path, timeout=60)
        assert done.returncode == 0, done.stderr
        assert "Traceback" not in done.stderr
        warnings = done.stderr.strip().splitlines()
        assert len(warnings) == 5 and all(w.startswith("tui-irl: warning: ") for w in warnings), warnings
        for name in ("empty", "cut-header", "notes", "folder", "fifo"):
            assert any(f"{name}.jsonl" in w and "skipped" in w for w in warnings), (name, warnings)
    listing = tui("sessions", "--sessions-dir", str(sessions), cwd=tmp_path)
    assert good.stem in listing.stdout
    named = tui("compare", str(sessions / "empty.jsonl"), cwd=tmp_path)  # named on its own: an error
    assert named.returncode == 2 and "empty file" in named.stderr


def test_force_replaces_files_only(tmp_path):
    log = run_logged(SessionConfig(episodes=2, seed=3, teacher="oracle"), tmp_path / "sessions")
    target = tmp_path / "precious.txt"
    target.write_text("keep me\n")
    folder = tmp_path / "out.csv"
    folder.mkdir()
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    cases = {folder: "a folder", fifo: "a FIFO", link: "a symbolic link"}
    device = tmp_path / "null.csv"
    with contextlib.suppress(PermissionError):  # making a device node needs privileges
        os.mknod(device, stat.S_IFCHR | 0o600, os.makedev(1, 3))
        cases[device] = "a device"
    for path, kind in cases.items():
        before = os.lstat(path)
        done = tui("compare", str(log), "--format", "csv", "-o", str(path), "--force", cwd=tmp_path)
        assert done.returncode == 2, (kind, done.stderr)
        assert f"is {kind}, not a file" in done.stderr and done.stderr.count("\n") == 1
        after = os.lstat(path)
        assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)  # left as it was
    assert target.read_text() == "keep me\n"  # nothing written through the link
    plain = tmp_path / "table.csv"
    plain.write_text("old\n")
    done = tui("compare", str(log), "--format", "csv", "-o", str(plain), "--force", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert plain.read_text().startswith("metric") or "old" not in plain.read_text()


@pytest.mark.parametrize("kind", ["folder", "fifo"])
def test_a_sessions_folder_entry_in_the_way_of_a_new_log_is_never_replaced(tmp_path, kind):
    from tui_irl.session.writer import LogWriteError, LogWriter

    path = tmp_path / "taken.jsonl"
    path.mkdir() if kind == "folder" else os.mkfifo(path)
    with pytest.raises(LogWriteError, match="exists already"):
        LogWriter(path, SessionConfig())
    assert path.is_dir() if kind == "folder" else stat.S_ISFIFO(os.lstat(path).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["taken.jsonl"]  # no temporary file left


def test_without_unnamed_files_a_log_is_made_through_a_hidden_file_that_goes(tmp_path, monkeypatch):
    """Where the file system has no O_TMPFILE, the header goes to a hidden file, linked and removed."""
    from tui_irl.base import atomic
    from tui_irl.session import open_log

    monkeypatch.setattr(atomic, "_open_unnamed", lambda folder: None)
    made = []
    real_link = os.link
    monkeypatch.setattr(os, "link", lambda src, dst, **k: (made.append(Path(src).name), real_link(src, dst, **k)))
    log = open_log(SessionConfig(seed=1), tmp_path)
    log.close()
    assert len(made) == 1 and made[0].startswith(f".{log.path.name}.") and made[0].endswith(".tmp")
    assert [p.name for p in tmp_path.iterdir()] == [log.path.name]
    assert log.path.read_bytes().startswith(b'{"type":"header"')
