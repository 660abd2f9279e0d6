"""The replay's timeline and status line name the same episode, the session's (issue 8 part 4)."""

from __future__ import annotations

import re

import pytest

from tui_irl.app.app import make_replay_app
from tui_irl.app.panels import StatusBar
from tui_irl.app.replay import TimelineBar
from tui_irl.session import Session, SessionConfig, open_log, read_log, rebuild

from conftest import run_logged


def cut_mid_episode(folder, episodes: int) -> object:
    """A log that stops in the middle of an episode (the app quit there, say)."""
    config = SessionConfig(teacher="oracle", alpha=0.5, episodes=episodes + 5, seed=8)
    writer = open_log(config, folder)
    session = Session(config, sink=writer)
    while len(session.episodes) < episodes:
        session.teacher_step()
    for _ in range(2):
        session.teacher_step()
    session.close("quit")
    return read_log(writer.path)


def labels(screen) -> tuple[int | None, int | None]:
    """The episode the timeline names and the one the status line names."""
    bar = "".join(text for text, _ in screen.query_one(TimelineBar)._lines[0])
    status = screen.query_one(StatusBar).state.line1
    found = [re.search(pattern, text) for pattern, text in ((r"episode (\d+)", bar), (r"ep (\d+)", status))]
    return tuple(int(m.group(1)) if m else None for m in found)


async def walk(log) -> None:
    app = make_replay_app(log)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.screen
        n = len(screen.timeline)
        for pos in range(n + 1):
            screen.move_to(pos)
            bar, status = labels(screen)
            assert bar == status, f"position {pos}: timeline says episode {bar}, status says ep {status}"
            if pos % 23 == 0 and screen.timeline.waiting(pos) is not None:
                assert bar == rebuild(log, frames=pos).episode + 1  # the episode the session is in
        await pilot.pause()
        return bar


@pytest.mark.asyncio
async def test_a_log_that_stops_mid_episode(sessions):
    log = cut_mid_episode(sessions, episodes=16)
    assert len(log.episodes) == 16 and log.steps[-1]["episode"] == 16
    assert await walk(log) == 17  # the 17th episode, cut off


@pytest.mark.asyncio
async def test_a_log_with_undone_episode_ends(sessions):
    config = SessionConfig(teacher="noisy:0.2", alpha=0.5, episodes=12, seed=5)
    log = read_log(run_logged(config, sessions, undo_every=7))
    from tui_irl.session.timeline import Timeline

    undone_ends = [f for f in Timeline(log).frames
                   if f.kind == "undo" and (f.rec["terminated"] or f.rec["truncated"])]
    assert undone_ends  # steps that ended an episode were taken back
    await walk(log)
