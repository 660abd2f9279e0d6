"""No crash under keys: typed-ahead keys, the palette, narrow charts, and a seeded key storm."""

from __future__ import annotations

import pytest
from textual import events
from textual.command import CommandPalette

from tui_irl.session import SessionConfig
from tui_irl.ui.app import make_app

from conftest import run_until


def config(**changes) -> SessionConfig:
    return SessionConfig(**{"alpha": 0.5, "seed": 3, "episodes": 4, **changes})


def type_ahead(app, *keys: str) -> None:
    """Post keys at once, as a terminal delivers keys typed faster than the app reads them."""
    for key in keys:
        app.post_message(events.Key(key, "\r" if key == "enter" else None))


@pytest.mark.asyncio
async def test_two_enters_typed_ahead_in_the_palette_run_its_command_once(sessions):
    """``ctrl+p enter enter`` crashed with ScreenStackError (issue 9 part 2)."""
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+p")
        await pilot.press(*"accept the")
        palette = app.screen
        assert isinstance(palette, CommandPalette)
        await run_until(pilot, lambda: palette.query_one("CommandList").option_count == 1)
        type_ahead(app, "enter", "enter")
        await run_until(pilot, lambda: not isinstance(app.screen, CommandPalette))
        await pilot.pause(0.2)
        assert app.is_running and app.return_code is None
        assert app.controller.session.step_count == 1  # the command ran once
        await pilot.press("a")  # and the board takes keys again
        assert app.controller.session.step_count == 2


@pytest.mark.asyncio
async def test_a_search_in_a_palette_being_taken_down_does_not_end_the_app(sessions):
    """A palette taken down while its search runs (keys typed fast in a real terminal) made
    Textual's search fail on its missing list (NoMatches: CommandList), which ended the app."""
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("ctrl+p")
        palette = app.screen
        assert isinstance(palette, CommandPalette)
        await run_until(pilot, lambda: palette.query("CommandList"))
        await palette.query_one("CommandList").remove()  # what taking the palette down does first
        palette._gather_commands("acc")  # the search that the last key typed started
        await pilot.pause(0.3)
        assert app.is_running and app.return_code is None and app.crash is None
        palette.dismiss()
        await run_until(pilot, lambda: not isinstance(app.screen, CommandPalette))
        await pilot.press("a")
        await run_until(pilot, lambda: app.controller.session.step_count == 1)


@pytest.mark.asyncio
async def test_the_mean_q_chart_at_ten_columns_does_not_end_the_app(sessions):
    """Replay at 80x24, end, v v v, resize until the chart has 10 columns: plotext's bar chart
    failed with ``ValueError: not enough values to unpack`` in the chart worker (issue 9 part 2)."""
    from tui_irl.session import read_log
    from tui_irl.ui.app import make_replay_app
    from tui_irl.ui.charts import MeanQChart

    from conftest import run_logged

    # A small learning rate: mean Q-values of a few thousandths, whose long axis labels leave
    # plotext no room for the bars.
    log = read_log(run_logged(config(teacher="oracle", episodes=3, alpha=0.01), sessions))
    app = make_replay_app(log, sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("end", "v", "v", "v")
        chart = app.screen.query_one(MeanQChart)
        await pilot.resize_terminal(44, 24)
        await run_until(pilot, lambda: chart.size.width == 10 and chart._lines
                        and chart._lines[0].cell_length == 10)
        await pilot.pause(0.3)
        assert app.is_running and app.return_code is None
        shown = "\n".join(line.text for line in chart._lines)
        # Drawn, or its title and "too small to draw": never the worker's ValueError.
        assert "█" in shown or ("Mean Q" in shown and "too small" in shown), shown
        await pilot.press("left")  # the app still takes keys
        assert app.screen.position == len(app.screen.timeline) - 1


STORM_KEYS = (
    "a enter r plus minus left_square_bracket right_square_bracket space full_stop less_than_sign "
    "greater_than_sign u s c h v question_mark escape ctrl+p tab up down left right home end g b "
    "comma l j x 1 3 backspace"
).split()
"""Every key of the train, replay, summary, help, jump, compare screens and the palette, but
``q``, ``ctrl+c`` (they end the app) and ``w`` (the pygame window)."""
STORM_SIZES = ((80, 24), (120, 40), (100, 30), (46, 24), (44, 24), (60, 18), (30, 10), (110, 32))


async def storm(app, rng, keys: int) -> int:
    """Type ``keys`` random keys (some typed ahead in bursts) with a resize every few dozen.

    Returns the keys typed before the app ended (a palette command may quit it).
    """
    typed = 0
    async with app.run_test(size=(80, 24)) as pilot:
        while typed < keys and app.is_running and app.return_code is None:
            if rng.random() < 0.05:
                await pilot.resize_terminal(*STORM_SIZES[rng.integers(len(STORM_SIZES))])
            burst = [STORM_KEYS[i] for i in rng.integers(len(STORM_KEYS), size=int(rng.integers(1, 9)))]
            if rng.random() < 0.85:
                type_ahead(app, *burst)
                await pilot.pause()
            else:
                await pilot.press(*burst)
            typed += len(burst)
        await pilot.pause(0.2)
    return typed


@pytest.mark.asyncio
@pytest.mark.parametrize("screen", ["train", "replay"])
async def test_a_storm_of_random_keys_and_resizes_crashes_nothing(sessions, screen):
    """1,500 seeded random keys per screen (3,000 in all), palette and dialogs included, with
    resizes down to 30x10: no exception (Pilot re-raises any the app had), the app ends only by
    a command, and its log stays valid."""
    import numpy as np

    from tui_irl.session import read_log, verify
    from tui_irl.ui.app import make_replay_app

    from conftest import run_logged

    rng = np.random.default_rng(2026 if screen == "train" else 2027)
    recorded = read_log(run_logged(config(teacher="oracle", episodes=6), sessions)) if screen == "replay" else None
    left = 1500
    while left > 0:
        app = (make_app(config(teacher="oracle", episodes=3), sessions_dir=sessions) if screen == "train"
               else make_replay_app(recorded, sessions_dir=sessions))
        left -= await storm(app, rng, left)
        assert app.return_code in (None, 0)
        for controller in app.controllers:
            if controller.log_path is not None:
                assert verify(read_log(controller.log_path)).ok
