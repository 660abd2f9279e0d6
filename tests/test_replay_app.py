"""The replay screen under Pilot: walking a log both ways, jumping, playing, branching."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tui_irl.app.app import make_replay_app
from tui_irl.app.grid import GridView
from tui_irl.app.panels import QTable, StatusBar
from tui_irl.app.replay import ReplayScreen, TimelineBar
from tui_irl.app.train import TrainScreen
from tui_irl.session import Session, SessionConfig, open_log, read_log, rebuild, verify

from conftest import run_logged


@pytest.fixture
def recorded(sessions):
    """A session with undos: 12 episodes of a noisy teacher, two steps undone every 9."""
    config = SessionConfig(teacher="noisy:0.2", alpha=0.5, episodes=12, seed=5)
    return read_log(run_logged(config, sessions, undo_every=9))


def table(screen) -> np.ndarray:
    return np.array(screen.query_one(QTable).state.q)


def agrees_with_rebuild(screen: ReplayScreen, log) -> None:
    """What the screen shows is the state the session was in after that many frames."""
    session = rebuild(log, frames=screen.position)
    assert np.array_equal(table(screen), session.q)
    grid = screen.query_one(GridView).state
    if not session.finished and screen.timeline.waiting(screen.position) is not None:
        p = session.propose()
        assert grid.robot == log.config.layout.cell(p.state)
        assert (grid.action, grid.explored) == (p.action, p.explored)


async def test_stepping_both_ways_shows_the_session_as_it_was(recorded):
    app = make_replay_app(recorded)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.main_screen
        assert isinstance(screen, ReplayScreen) and screen.position == 0
        total = len(screen.timeline)
        assert total == sum(r["type"] in ("step", "undo") for r in recorded.records)
        for _ in range(10):
            await pilot.press("right")
        assert screen.position == 10
        agrees_with_rebuild(screen, recorded)
        assert f"10/{total}" in "".join(t for t, _ in screen.query_one(TimelineBar)._lines[0])
        await pilot.press("left", "left", "left")
        assert screen.position == 7
        agrees_with_rebuild(screen, recorded)
        await pilot.press("end")
        assert screen.position == total
        agrees_with_rebuild(screen, recorded)
        await pilot.press("left")  # a step back from the end is one row write, not a re-run
        assert screen.position == total - 1
        agrees_with_rebuild(screen, recorded)
        await pilot.press("home")
        assert screen.position == 0 and not table(screen).any()
        await pilot.press("q")


async def test_undo_frames_take_the_table_back(recorded):
    app = make_replay_app(recorded)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.main_screen
        undo_at = next(i for i, f in enumerate(screen.timeline.frames) if f.kind == "undo")
        screen.move_to(undo_at + 1)
        await pilot.pause()
        assert "undo of step" in screen.query_one(StatusBar).state.line2
        agrees_with_rebuild(screen, recorded)


async def test_play_runs_to_the_end_and_stops(recorded):
    app = make_replay_app(recorded)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.main_screen
        for _ in range(3):
            await pilot.press("greater_than_sign")  # 10/s -> 100/s: about 2 s for this log
        await pilot.press("space")
        assert screen.playing
        waited = 0.0
        while screen.playing and waited < 20:
            await pilot.pause(0.05)
            waited += 0.05
        assert not screen.playing and screen.position == len(screen.timeline)
        assert "play" not in {b.action for (_, b, on, _) in app.active_bindings.values() if on}


async def test_jump_to_an_episode(recorded):
    app = make_replay_app(recorded)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.main_screen
        await pilot.press("g")
        await pilot.press("5", "enter")
        await pilot.pause()
        assert screen.position == screen.timeline.episode_start(4)
        assert screen.timeline.waiting(screen.position)["episode"] == 4
        agrees_with_rebuild(screen, recorded)


async def test_branch_trains_on_from_the_exact_state_into_a_new_log(recorded, tmp_path):
    branches = tmp_path / "branches"
    app = make_replay_app(recorded, sessions_dir=branches)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = app.main_screen
        screen.move_to(40)
        await pilot.pause()
        expected = rebuild(recorded, frames=40)
        await pilot.press("b")
        await pilot.pause()
        train = app.screen
        assert isinstance(train, TrainScreen)
        session = train.controller.session
        assert session.step_count == expected.step_count
        assert np.array_equal(session.q, expected.q)
        assert session.agent.epsilon == expected.agent.epsilon
        assert session.propose() == expected.propose()  # the same random state: the same proposal
        await pilot.press("a", "r", "full_stop")
        assert session.step_count == expected.step_count + 3
        await pilot.press("q")
    (child,) = branches.glob("*.jsonl")
    header = json.loads(child.read_text().splitlines()[0])
    assert header["parent"] == {"log": str(recorded.path), "step": expected.step_count, "frame": 40}
    log = read_log(child)
    assert verify(log).ok  # the branch replays on its own
    parent_steps = [r for r in recorded.records if r["type"] == "step"]
    child_steps = [r for r in log.records if r["type"] == "step"]
    strip = lambda r: {k: v for k, v in r.items() if k != "_line"}  # noqa: E731
    first_frames = [r for r in recorded.records if r["type"] in ("step", "undo")][:40]
    n = sum(r["type"] == "step" for r in first_frames)  # step records before the branch point
    assert [strip(r) for r in child_steps[:n]] == [strip(r) for r in parent_steps[:n]]
    assert [r["who"] for r in child_steps[n:]] == ["human", "human", "teacher:noisy"]


async def test_branch_from_the_end_of_a_finished_session_goes_on(sessions, tmp_path):
    config = SessionConfig(teacher="oracle", alpha=0.5, episodes=3, seed=2)
    writer = open_log(config, sessions)
    s = Session(config, sink=writer)
    while not s.finished:
        s.teacher_step()
    s.close()
    log = read_log(writer.path)
    app = make_replay_app(log, sessions_dir=tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("end", "b")
        await pilot.pause()
        session = app.screen.controller.session
        assert not session.finished and session.episodes_target == 6
        await pilot.press("a")
        await pilot.press("q")
    (child,) = tmp_path.glob("*.jsonl")
    assert verify(read_log(child)).ok


async def test_replay_help_lists_its_keys(recorded):
    from tui_irl.app.replay import REPLAY_KEYS
    from tui_irl.app.screens import HelpScreen

    app = make_replay_app(recorded)
    async with app.run_test(size=(80, 60)) as pilot:
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        text = "\n".join(strip.text for strip in app.screen._compositor.render_strips())
        for key, _ in REPLAY_KEYS:
            assert key in text


async def test_replay_counts_steps_and_epsilon_as_training_showed_them(sessions):
    """At every moment of a session — a proposal waiting, an episode just ended, a step undone,
    the end — the replay's status says the step and ε the training screen said."""
    import re

    from tui_irl.app.app import make_app

    moment = re.compile(r"step \d+ · ε [0-9.]+")
    said = lambda app: moment.search(app.main_screen.query_one(StatusBar).state.line1).group()  # noqa: E731
    app = make_app(SessionConfig(teacher="oracle", alpha=0.5, episodes=3, seed=4, epsilon=0.9,
                                 epsilon_decay=0.5), sessions_dir=sessions)
    seen = []  # (frames, what the training screen said)
    async with app.run_test(size=(120, 40)) as pilot:
        session = app.controller.session
        frames = 0
        seen.append((frames, said(app)))
        undone = False
        while not session.finished:
            episodes = len(session.episodes)
            await pilot.press("full_stop")
            frames += 1
            seen.append((frames, said(app)))
            if len(session.episodes) > episodes and not undone and not session.finished:
                await pilot.press("u")  # the episode's last step taken back, then taken again
                frames += 1
                undone = True
                seen.append((frames, said(app)))
        await pilot.pause()
        seen.append((frames, said(app)))  # the end: the last ε decay done
        await pilot.press("escape", "q")
    assert undone and len({text for _, text in seen}) > 3
    (path,) = sessions.glob("*.jsonl")
    replay = make_replay_app(read_log(path))
    async with replay.run_test(size=(120, 40)):
        screen = replay.main_screen
        assert len(screen.timeline) == frames
        for position, text in seen:
            screen.move_to(position)
            assert said(replay) == text, position
