"""Snapshots of the screens a person sees (pytest-textual-snapshot); `--snapshot-update` renews them."""

from __future__ import annotations

from tui_irl.session import SessionConfig
from tui_irl.ui.app import make_app
from tui_irl.ui.screens import SummaryScreen


def app(**changes):
    config = SessionConfig(**{"alpha": 0.5, "seed": 3, "episodes": 20, "teacher": "oracle", **changes})
    return make_app(config, log=False)  # no log: its file name would hold the time


def test_main_screen_80x24(snap_compare):
    assert snap_compare(app(), terminal_size=(80, 24), press=["a", "a", "r"])


def test_main_screen_120x40_with_heat_map(snap_compare):
    async def play(pilot):
        for _ in range(30):
            await pilot.press("full_stop")  # thirty teacher decisions: some episodes in the charts
        await pilot.press("h")
        pilot.app.main_screen.refresh_charts()  # the charts redraw on a timer; draw them now
        await pilot.pause()

    assert snap_compare(app(), terminal_size=(120, 40), run_before=play)


def test_chart_view_80x24(snap_compare):
    async def play(pilot):
        for _ in range(30):
            await pilot.press("full_stop")
        await pilot.press("v", "v")  # the reward chart
        pilot.app.main_screen.refresh_charts()
        await pilot.pause()

    assert snap_compare(app(), terminal_size=(80, 24), run_before=play)


def test_help_screen(snap_compare):
    assert snap_compare(app(), terminal_size=(80, 24), press=["question_mark"])


def test_summary_screen(snap_compare):
    async def play(pilot):
        for _ in range(6):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        while not isinstance(pilot.app.screen, SummaryScreen):
            await pilot.pause(0.05)
        await pilot.pause()

    assert snap_compare(app(episodes=3), terminal_size=(80, 24), run_before=play)


def study_app(tmp_path):
    from tui_irl.session.study import Study, load_protocol
    from tui_irl.ui.study import StudyApp

    from conftest import BASE, write_protocol

    text = BASE.format(episodes=1).replace("max_steps = 20", "max_steps = 1")
    study = Study(load_protocol(write_protocol(tmp_path, text)), tmp_path / "studies")
    return StudyApp(study.participant("p1"), lambda entry: 3)


def test_study_break_screen(snap_compare, tmp_path):
    assert snap_compare(study_app(tmp_path), terminal_size=(80, 24), press=["enter"])


def test_study_questionnaire_screen(snap_compare, tmp_path):
    from tui_irl.ui.study import QuestionnaireScreen

    async def play(pilot):
        await pilot.press("enter", "enter", "a")  # instructions, condition 1, one step ends it
        while not isinstance(pilot.app.screen, QuestionnaireScreen):
            await pilot.pause(0.05)
        await pilot.pause()

    assert snap_compare(study_app(tmp_path), terminal_size=(80, 24), run_before=play)
