"""A log that cannot be written stops the session: no decision is taken unlogged."""

from __future__ import annotations

import os
import resource
import subprocess
import sys

import pytest

from tui_irl.app.app import make_app
from tui_irl.app.panels import StatusBar
from tui_irl.session import Session, SessionConfig, open_log, read_log, verify
from tui_irl.session.writer import LogWriteError


def _break(writer) -> None:
    """From now on every write of the log fails as on a full disk (/dev/full gives ENOSPC)."""
    full = os.open("/dev/full", os.O_WRONLY)
    os.dup2(full, writer._fd)
    os.close(full)


def test_a_failed_write_stops_the_writer_for_good(sessions):
    config = SessionConfig(episodes=50, seed=4)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    for _ in range(20):
        session.teacher_step()
    writer.flush()
    on_disk = len(read_log(writer.path).steps)
    assert on_disk == 20
    _break(writer)
    with pytest.raises(LogWriteError, match="the disk is full; the session stopped"):
        while True:  # at most a millisecond of steps is made before the write that fails
            session.teacher_step()
    with pytest.raises(LogWriteError, match="the disk is full"):
        session.teacher_step()  # the session is stuck half-way: no more decisions
    with pytest.raises(LogWriteError, match="the disk is full"):
        session.close("quit")
    log = read_log(writer.path)
    assert len(log.steps) == 20 and log.end is None  # the log is valid up to its last line
    assert verify(log).ok



def test_after_a_failed_write_every_kind_of_record_is_refused(sessions):
    config = SessionConfig(episodes=50, seed=4)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    first = session.teacher_step()
    while session.episode == 0:
        session.teacher_step()
    episode = session.episodes[0]
    writer.flush()
    size = writer.path.stat().st_size
    _break(writer)
    with pytest.raises(LogWriteError, match="the disk is full"):
        writer.undo(first.step, first.episode, first.t, first.state)
    for record in (lambda: writer.step(first), lambda: writer.episode(episode),
                   lambda: writer.undo(first.step, first.episode, first.t, first.state)):
        with pytest.raises(LogWriteError, match="the disk is full"):
            record()
    assert writer.path.stat().st_size == size
    assert verify(read_log(writer.path)).ok


@pytest.mark.asyncio
async def test_the_app_stops_taking_decisions_and_keeps_saying_why(sessions):
    app = make_app(SessionConfig(episodes=50, seed=4, alpha=0.5), sessions_dir=sessions)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("a", "a", "r")
        controller = app.controller
        assert controller.session.step_count == 3
        _break(controller.writer)
        await pilot.press("a")  # a person's pace: this decision is written at once, and fails
        assert controller.failure and "the disk is full" in controller.failure
        made = controller.session.step_count
        await pilot.press("a", "r", "enter", "t", "space", "u")
        await pilot.pause(0.5)
        assert controller.session.step_count == made  # nothing more was decided
        assert controller.proposal is None
        line2 = app.main_screen.query_one(StatusBar).state.line2
        assert line2.startswith("LOG STOPPED") and "the disk is full" in line2
        await pilot.pause(2.0)  # still there a while later
        assert app.main_screen.query_one(StatusBar).state.line2 == line2
        assert any("the disk is full" in str(n.message) for n in app._notifications)
        await pilot.press("q")
    assert app.return_code == 2 or app.exit_status == 2
    log = read_log(controller.log_path)
    assert len(log.steps) == 3 and verify(log).ok


def test_a_file_size_limit_mid_run_is_one_line_and_the_log_stays_valid(tmp_path):
    def limit():  # the log may not grow past 30 kB
        resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, 30_000))

    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
    done = subprocess.run(
        [sys.executable, "-m", "tui_irl", "train", "--headless", "--episodes", "2000", "--seed", "2",
         "--no-progress"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
        preexec_fn=limit,
    )
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "Traceback" not in done.stderr  # one line
    assert "file size limit" in done.stderr and "the session stopped" in done.stderr
    (path,) = (tmp_path / "sessions").glob("*.jsonl")
    assert path.stat().st_size <= 30_000
    log = read_log(path)
    assert len(log.steps) > 10 and log.end is None
    assert verify(log).ok
