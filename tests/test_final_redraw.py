"""The final redraw reaches the terminal, also behind a dialog, and the charts show every
finished episode once auto-run or playback stops (issue 8 parts 2 and 3)."""

from __future__ import annotations

import pytest
from screen_model import full_picture, record, repainted_picture

from tui_irl.app.app import make_app, make_replay_app
from tui_irl.app.charts import StepsChart
from tui_irl.app.screens import HelpScreen, SummaryScreen
from tui_irl.session import SessionConfig, read_log

from conftest import run_logged, run_until


def config(**changes) -> SessionConfig:
    return SessionConfig(**{"alpha": 0.5, "seed": 3, "episodes": 6, "teacher": "oracle", **changes})


def drawn_episodes(app) -> int:
    """How many episodes the steps chart was last drawn with."""
    chart = app.main_screen.query_one(StepsChart)
    return -1 if chart._data is None else len(chart._data[0])


async def settle(pilot, app) -> None:
    """Wait until the charts' timer and workers have nothing left to do."""
    await pilot.pause(0.6)
    await app.workers.wait_for_complete()
    await pilot.pause(0.3)


@pytest.mark.asyncio
async def test_behind_the_summary_the_terminal_shows_the_final_charts(sessions):
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(120, 40)) as pilot:
        term = record(app)
        term.feed(app.screen._compositor.render_update(full=True))
        for _ in range(5):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        await run_until(pilot, lambda: isinstance(app.screen, SummaryScreen))
        await settle(pilot, app)
        assert drawn_episodes(app) == 6
        shown = term.picture()
        assert shown == full_picture(app), term.text()
        assert shown == await repainted_picture(app, pilot), term.text()


@pytest.mark.asyncio
async def test_behind_help_during_playback_the_terminal_follows(sessions):
    log = read_log(run_logged(config(episodes=8), sessions))
    app = make_replay_app(log, sessions_dir=sessions)
    async with app.run_test(size=(120, 40)) as pilot:
        term = record(app)
        term.feed(app.screen._compositor.render_update(full=True))
        for _ in range(4):
            await pilot.press("greater_than_sign")
        await pilot.press("space", "question_mark")
        assert isinstance(app.screen, HelpScreen)
        await run_until(pilot, lambda: not app.main_screen.playing)
        await settle(pilot, app)
        assert drawn_episodes(app) == 8
        shown = term.picture()
        assert shown == full_picture(app), term.text()
        assert shown == await repainted_picture(app, pilot), term.text()


@pytest.mark.asyncio
@pytest.mark.parametrize("stop", ["space", "a"])
async def test_when_auto_run_stops_the_charts_include_every_finished_episode(sessions, stop):
    """Stopped with space, or by a person's decision, the charts catch up with the log."""
    app = make_app(config(episodes=200), sessions_dir=sessions)
    async with app.run_test(size=(120, 40)) as pilot:
        for _ in range(3):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        await run_until(pilot, lambda: len(app.controller.session.episodes) >= 5)
        await pilot.press(stop)
        done = len(app.controller.session.episodes)
        await settle(pilot, app)
        assert drawn_episodes(app) == done == len(app.controller.session.episodes)


@pytest.mark.asyncio
async def test_when_playback_stops_the_charts_include_every_finished_episode(sessions):
    log = read_log(run_logged(config(episodes=60), sessions))
    app = make_replay_app(log, sessions_dir=sessions)
    async with app.run_test(size=(120, 40)) as pilot:
        for _ in range(5):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        screen = app.screen
        await run_until(pilot, lambda: screen.timeline.n_episodes(screen.position) >= 5)
        await pilot.press("space")
        await settle(pilot, app)
        assert drawn_episodes(app) == screen.timeline.n_episodes(screen.position)
