"""No crash under keys: typed-ahead keys, the palette, narrow charts, and a seeded key storm."""

from __future__ import annotations

import pytest
from textual import events
from textual.actions import parse
from textual.command import CommandPalette
from textual.widgets import Input

from tui_irl.app.app import make_app
from tui_irl.app.screens import Palette
from tui_irl.session import SessionConfig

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


async def until(pilot, app, condition) -> None:
    """Let the app run until ``condition()`` holds; a crash of the app fails at once, with its error."""
    await run_until(pilot, lambda: app.crash is not None or condition())
    assert app.crash is None, app.crash_traceback


def press_now(screen, key: str) -> None:
    """Run at once what ``key`` does on ``screen``: its binding's action, called as Textual's
    dispatch calls it (no frame can be drawn in between), or the key itself if unbound."""
    bound = [b for b in screen.BINDINGS if key in b.key.replace(" ", "").split(",")]
    if not bound:
        type_ahead(screen.app, key)
        return
    _, name, params = parse(bound[0].action)
    action = getattr(screen, f"_action_{name}", None) or getattr(screen, f"action_{name}")
    action(*params)


def keys_after_each_fill(monkeypatch, *keys: str) -> list[int]:
    """Press ``keys`` each time a palette fills its list, before the list is laid out again (keys
    typed just as the commands come in); returns how many options each fill left."""
    fill = CommandPalette._refresh_command_list
    fills: list[int] = []

    def filled(palette, command_list, *args) -> None:
        fill(palette, command_list, *args)
        fills.append(command_list.option_count)
        for key in keys:
            press_now(palette, key)

    monkeypatch.setattr(CommandPalette, "_refresh_command_list", filled)
    return fills


async def usable(app, pilot) -> None:
    """The palette still runs a command, and the board takes a key once it is closed."""
    palette = app.screen
    assert isinstance(palette, CommandPalette) and app.is_running and app.crash is None
    palette.query_one(Input).value = ""
    await pilot.press(*"accept the")
    await until(pilot, app, lambda: palette.query_one("CommandList").option_count == 1)
    await pilot.press("enter")
    await until(pilot, app, lambda: not isinstance(app.screen, CommandPalette))
    await until(pilot, app, lambda: app.controller.session.step_count == 1)
    await pilot.press("a")
    assert app.controller.session.step_count == 2 and app.is_running and app.crash is None


@pytest.mark.asyncio
@pytest.mark.parametrize("page", ["pagedown", "pageup"])
async def test_page_keys_in_the_palette_do_not_end_the_app(sessions, monkeypatch, page):
    """``ctrl+p`` then ``pagedown`` ended the app with ``KeyError: 0``: the page move came between
    the list's filling and its first layout, when Textual's list has counted none of its lines.
    The keys come at every filling: when the palette opens, with a search that matches some
    commands, and with one that matches none."""
    app = make_app(config(), sessions_dir=sessions)
    fills = keys_after_each_fill(monkeypatch, page, "pageup" if page == "pagedown" else "pagedown",
                                 "home", "end", "ctrl+end", "ctrl+home")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+p")
        palette = app.screen
        assert isinstance(palette, CommandPalette)
        commands = palette.query_one("CommandList")
        await until(pilot, app, lambda: fills and commands.option_count > 1)
        await pilot.press(page, "ctrl+end", "end", "ctrl+home", "home")
        before = len(fills)
        await pilot.press(*"reward")  # some matches
        # A fill after the search began that shows commands: how many depends on how far the
        # palette had gathered its commands, which a loaded machine slows down.
        await until(pilot, app, lambda: len(fills) > before and commands.option_count > 0
                    and commands.get_option_at_index(0).id != palette._NO_MATCHES)
        await pilot.press(page, "ctrl+end", "end", "ctrl+home", "home")
        await pilot.press(*"xqzv")  # none
        await until(pilot, app, lambda: commands.option_count == 1
                        and commands.get_option_at_index(0).id == palette._NO_MATCHES)
        await pilot.press(page, "ctrl+home", "home", "ctrl+end", "end")
        assert len(fills) >= 3 and app.screen is palette
        await usable(app, pilot)


@pytest.mark.asyncio
async def test_page_keys_in_the_theme_picker_do_not_end_the_app(sessions, monkeypatch):
    """The palette's "Theme" command opens Textual's theme picker, a palette of its own."""
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+p", *"theme")
        palette = app.screen
        commands = palette.query_one("CommandList")

        def theme() -> int | None:
            titles = [str(commands.get_option_at_index(i).hit.text) for i in range(commands.option_count)]
            return titles.index("Theme") if "Theme" in titles else None

        await until(pilot, app, lambda: theme() is not None)
        await pilot.pause(0.3)  # every match is in
        commands.highlighted = theme()
        fills = keys_after_each_fill(monkeypatch, "pagedown", "pageup")
        await pilot.press("enter")
        await until(pilot, app, lambda: app.screen is not palette and isinstance(app.screen, CommandPalette))
        themes = app.screen
        await until(pilot, app, lambda: fills and themes.query_one("CommandList").option_count > 1)
        await pilot.press("pagedown", "end", "pageup", "home", "escape")
        await until(pilot, app, lambda: app.screen is not themes)
        assert app.is_running and app.crash is None
        await pilot.press("ctrl+p")
        await usable(app, pilot)


@pytest.mark.asyncio
async def test_ctrl_p_twice_and_right_after_escape_opens_one_palette(sessions, monkeypatch):
    """``ctrl+p`` typed twice opens one palette. ``ctrl+p`` right after a palette was closed
    (escape, or a command that opens a dialog) reached the app while the closed palette was still
    being removed, and Textual's palette id made the new one fail: ``DuplicateIds
    '--command-palette'``, which ended the app."""
    app = make_app(config(), sessions_dir=sessions)
    dismiss = Palette.dismiss

    def dismissed(palette, result=None):
        done = dismiss(palette, result)
        app.action_command_palette()  # ctrl+p's action, while the closed palette is on its way out
        return done

    monkeypatch.setattr(Palette, "dismiss", dismissed)
    async with app.run_test(size=(80, 24)) as pilot:
        type_ahead(app, "ctrl+p", "ctrl+p")
        await until(pilot, app, lambda: isinstance(app.screen, Palette))
        await pilot.press("ctrl+p")
        await pilot.pause(0.2)
        assert [type(s) for s in app.screen_stack].count(Palette) == 1
        first = app.screen
        await pilot.press("escape")
        await until(pilot, app, lambda: isinstance(app.screen, Palette) and app.screen is not first)
        await pilot.pause(0.2)
        assert app.is_running and app.crash is None
        monkeypatch.setattr(Palette, "dismiss", dismiss)
        await usable(app, pilot)


@pytest.mark.asyncio
async def test_the_mean_q_chart_at_ten_columns_does_not_end_the_app(sessions):
    """Replay at 80x24, end, v v v, resize until the chart has 10 columns: plotext's bar chart
    failed with ``ValueError: not enough values to unpack`` in the chart worker (issue 9 part 2)."""
    from tui_irl.app.app import make_replay_app
    from tui_irl.app.charts import MeanQChart
    from tui_irl.session import read_log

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
    "greater_than_sign u s c h v question_mark escape ctrl+p ctrl+p tab up down left right home end "
    "pageup pagedown ctrl+home ctrl+end g b comma l j x 1 3 backspace"
).split()
"""Every key of the train, replay, summary, help, jump, compare screens and the palette (its
page keys too), but ``q``, ``ctrl+c`` (they end the app) and ``w`` (the pygame window);
``ctrl+p`` twice, so that it often comes while a palette opens or closes."""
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

    from tui_irl.app.app import make_replay_app
    from tui_irl.session import read_log, verify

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
