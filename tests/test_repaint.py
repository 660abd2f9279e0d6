"""What the terminal keeps of the app's incremental repaints is what a full repaint shows: the
mean-Q chart follows every step, not only every finished episode (issue 9 part 9)."""

from __future__ import annotations

import pytest
from screen_model import full_picture, record, repainted_picture

from tui_irl.app.app import make_app, make_replay_app
from tui_irl.app.charts import MeanQChart
from tui_irl.session import SessionConfig, read_log

from conftest import run_logged

SIZES = [(120, 40), (160, 50)]
"""Sizes that show the Q-table and the three charts side by side."""


def config(**changes) -> SessionConfig:
    return SessionConfig(**{"alpha": 0.5, "seed": 3, "episodes": 5, "mode": "shape", "max_steps": 200, **changes})


async def settle(pilot, app) -> None:
    """Wait until the charts' timer and workers have nothing left to do."""
    await pilot.pause(0.6)
    await app.workers.wait_for_complete()
    await pilot.pause(0.3)


def start(app):
    """A model terminal showing the app's screen, fed every update from now on."""
    term = record(app)
    term.feed(app.screen._compositor.render_update(full=True, screen_stack=app._background_screens))
    return term


def moves(before: list[float], after: list[float]) -> set[str]:
    """How the bars went from ``before`` to ``after``: shrink, grow, sign."""
    seen = set()
    for old, new in zip(before, after, strict=True):
        if old * new < 0:
            seen.add("sign")
        elif abs(new) < abs(old):
            seen.add("shrink")
        elif abs(new) > abs(old):
            seen.add("grow")
    return seen


async def steps_then_compare(app, pilot, phases, episodes, mean_q) -> set[str]:
    """Press each phase's keys (all in one episode); after each, the terminal's picture must be
    what a forced full repaint gives. Returns how the mean-Q bars moved over the phases."""
    seen: set[str] = set()
    for keys in phases:
        term = start(app)
        before, done = mean_q(), episodes()
        await pilot.press(*keys)
        await settle(pilot, app)
        assert episodes() == done, "the phase was to stay in one episode"
        seen |= moves(before, mean_q())
        shown = term.picture()
        assert shown == full_picture(app), term.text()
        assert shown == await repainted_picture(app, pilot), f"after {keys}:\n{term.text()}"
    return seen


@pytest.mark.asyncio
@pytest.mark.parametrize("size", SIZES)
async def test_the_mean_q_chart_follows_each_step_on_the_training_screen(sessions, size):
    """Decisions within an episode change the Q-values; the chart stayed as the last finished
    episode left it (only an episode's end redrew the charts), until a resize redrew it."""
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=size) as pilot:
        await pilot.press("a", "a", "a")  # the first episode ends at a hazard
        await settle(pilot, app)
        c = app.controller
        seen = await steps_then_compare(app, pilot, [["r"] * 4, ["u", "u"], ["a"] * 4, ["r", "r"]],
                                        lambda: len(c.session.episodes), c.mean_q)
        assert seen == {"shrink", "grow", "sign"}
        assert app.main_screen.query_one(MeanQChart)._data[0] == tuple(round(v, 6) for v in c.mean_q())


@pytest.mark.asyncio
@pytest.mark.parametrize("size", SIZES)
async def test_the_mean_q_chart_follows_each_step_on_the_replay_screen(sessions, size):
    log = read_log(run_logged(config(teacher="probabilistic:0.5", episodes=4), sessions))
    app = make_replay_app(log, sessions_dir=sessions)
    async with app.run_test(size=size) as pilot:
        await pilot.press("end", "left")  # the last step of the last episode (14 steps)
        await settle(pilot, app)
        screen = app.screen
        seen = await steps_then_compare(app, pilot, [["left"] * 3, ["left"] * 2, ["right"] * 4],
                                        lambda: screen.timeline.n_episodes(screen.position),
                                        lambda: screen.timeline.q_at(screen.position).mean(axis=0).tolist())
        assert seen  # the bars moved
