"""A log's strings and file names are shown as text in the apps: control characters escaped
visibly, markup never read (issue 9 part 8)."""

from __future__ import annotations

import shutil

import pytest
from screen_model import record

from tui_irl.app.app import make_app, make_replay_app
from tui_irl.app.compare import CompareScreen
from tui_irl.app.screens import SummaryScreen
from tui_irl.session import SessionConfig, read_log

from conftest import run_logged, run_until

EVIL = "\u001b[2J\u001b]0;PWNED\u0007[red]x[/red]"
SHOWN = "\\x1b[2J\\x1b]0;PWNED\\x07[red]x[/red]"
"""What the screen must show for EVIL: the escapes as characters, the markup as typed."""


def screen_text(app) -> str:
    return "\n".join(strip.text for strip in app.screen._compositor.render_strips())


def no_control_characters(app) -> None:
    for strip in app.screen._compositor.render_strips():
        for segment in strip:
            if segment.control is None:
                assert all(c.isprintable() for c in segment.text), repr(segment.text)


@pytest.mark.asyncio
async def test_a_logs_who_and_file_name_are_shown_as_text_in_the_replay(sessions):
    path = run_logged(SessionConfig(teacher="oracle", episodes=2, seed=4), sessions)
    evil_path = path.with_name("[red]y.jsonl")
    shutil.move(path, evil_path)
    log = read_log(evil_path)
    for rec in log.records:  # as a crafted log would say
        if rec["type"] == "step":
            rec["who"] = EVIL
    log.warnings.append(f"line 9: {EVIL}")
    app = make_replay_app(log, sessions_dir=sessions)
    async with app.run_test(size=(100, 30)) as pilot:
        term = record(app)
        await pilot.press("right", "right")
        await pilot.pause(0.3)
        shown = screen_text(app)
        assert f"by {SHOWN}" in shown  # the status line
        assert "[red]y.jsonl" in shown  # the file name as it is
        notices = [(n.message, n.markup) for n in app._notifications]
        assert (f"line 9: {SHOWN}", False) in notices  # the warning notice, not read as markup
        no_control_characters(app)
        assert "PWNED" not in term.screen.title  # what reached the terminal set no title
        assert f"by {SHOWN}" in term.text()


@pytest.mark.asyncio
async def test_file_names_with_markup_in_the_summary_and_the_compare_screen(sessions, monkeypatch):
    monkeypatch.chdir(sessions)  # a short path, on one line of the summary
    app = make_app(SessionConfig(teacher="oracle", episodes=2, seed=4), sessions_dir="[red]y")
    async with app.run_test(size=(120, 40)) as pilot:
        for _ in range(6):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        await run_until(pilot, lambda: isinstance(app.screen, SummaryScreen))
        await pilot.pause(0.2)
        assert str(app.controller.log_path) in screen_text(app)
        assert "[red]y" in str(app.controller.log_path)
    folder = sessions / "[b]dir"
    folder.mkdir()
    for i, name in enumerate(["[red]a", EVIL.replace("/", "")]):
        path = run_logged(SessionConfig(teacher="oracle", episodes=2, seed=4 + i), folder)
        shutil.move(path, folder / f"{name}.jsonl")
    app = make_replay_app(read_log(next(folder.glob("*a.jsonl"))), sessions_dir=sessions)
    async with app.run_test(size=(160, 40)) as pilot:
        app.push_screen(CompareScreen(folder))
        await run_until(pilot, lambda: "[red]a" in screen_text(app))
        shown = screen_text(app)
        assert f"Sessions in {folder}" in shown
        assert SHOWN.replace("/", "") in shown
        no_control_characters(app)
