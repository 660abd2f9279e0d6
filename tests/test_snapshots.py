"""Snapshots of the screens a person sees (pytest-textual-snapshot); `--snapshot-update` renews them."""

from __future__ import annotations

from tui_irl.app.app import make_app
from tui_irl.app.footer import KeysFooter
from tui_irl.app.screens import SummaryScreen
from tui_irl.session import SessionConfig

from conftest import run_until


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
        await run_until(pilot, lambda: isinstance(pilot.app.screen, SummaryScreen))
        await pilot.pause()

    assert snap_compare(app(episodes=3), terminal_size=(80, 24), run_before=play)


def study_app(tmp_path):
    from tui_irl.app.study import StudyApp
    from tui_irl.session.study import Study, load_protocol

    from conftest import BASE, write_protocol

    text = BASE.format(episodes=1).replace("max_steps = 20", "max_steps = 1")
    study = Study(load_protocol(write_protocol(tmp_path, text)), tmp_path / "studies")
    return StudyApp(study.participant("p1"), lambda entry: 3)


async def _footer_built(pilot) -> None:
    """Wait until the screen's footer shows its keys (it is rebuilt after a screen change)."""
    await run_until(pilot, lambda: bool(pilot.app.screen.query_one(KeysFooter).children))
    await pilot.pause()


def test_study_break_screen(snap_compare, tmp_path):
    from tui_irl.app.study import BreakScreen

    async def play(pilot):
        await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(pilot.app.screen, BreakScreen))
        await _footer_built(pilot)

    assert snap_compare(study_app(tmp_path), terminal_size=(80, 24), run_before=play)


def test_study_questionnaire_screen(snap_compare, tmp_path):
    from tui_irl.app.study import BreakScreen, QuestionnaireScreen
    from tui_irl.app.train import TrainScreen

    async def play(pilot):
        # Each key waits for its screen: a key pressed while the next screen is being pushed
        # reaches the screen that is leaving.
        await pilot.press("enter")  # the instructions
        await run_until(pilot, lambda: isinstance(pilot.app.screen, BreakScreen))
        await pilot.press("enter")  # condition 1
        await run_until(pilot, lambda: isinstance(pilot.app.screen, TrainScreen))
        await pilot.press("a")  # one step ends it
        await run_until(pilot, lambda: isinstance(pilot.app.screen, QuestionnaireScreen))
        await _footer_built(pilot)

    assert snap_compare(study_app(tmp_path), terminal_size=(80, 24), run_before=play)
# --- a newcomer's screens (issue: the first ten minutes) ------------------------------------------
def paper(**changes):
    """The study's Q-learning preset, as `tui-irl` opens it (α = 0.001)."""
    from tui_irl.session.config import preset_values

    return make_app(SessionConfig(**{**preset_values("paper-q"), "seed": 3, **changes}), log=False)


def test_first_screen_80x24_with_the_hint(snap_compare):
    assert snap_compare(paper(), terminal_size=(80, 24))


def test_first_screen_120x40_with_the_hint(snap_compare):
    assert snap_compare(paper(), terminal_size=(120, 40))


def test_replace_session_right_after_a_reject(snap_compare):
    assert snap_compare(paper(mode="replace"), terminal_size=(80, 24), press=["r"])


def test_veto_session_right_after_a_reject(snap_compare):
    assert snap_compare(paper(mode="veto"), terminal_size=(80, 24), press=["r"])


async def _after_an_oracle_run(pilot, episodes: int = 100) -> None:
    controller = pilot.app.controller
    while len(controller.session.episodes) < episodes:
        controller.run(1)
    await pilot.press("h")
    pilot.app.main_screen.refresh_charts()
    await pilot.pause(0.5)  # the charts are drawn in a thread


def test_heat_map_at_alpha_0001_after_an_oracle_run(snap_compare):
    assert snap_compare(paper(teacher="oracle", episodes=200), terminal_size=(120, 40),
                        run_before=_after_an_oracle_run)


class SixteenColours:
    """What a 16-colour terminal (TERM=xterm) shows: every colour cut down to the standard 16."""

    enabled = True

    def apply(self, segments, background):
        from rich.color import ColorSystem
        from rich.segment import Segment
        from rich.style import Style

        def down(color):
            return None if color is None else color.downgrade(ColorSystem.STANDARD)

        out = []
        for text, style, control in segments:
            if style is not None:
                style = style + Style.from_color(down(style.color), down(style.bgcolor))
            out.append(Segment(text, style, control))
        return out


def test_heat_map_in_16_colours(snap_compare):
    app = paper(teacher="oracle", episodes=200)
    app._filters.append(SixteenColours())
    assert snap_compare(app, terminal_size=(80, 24), run_before=lambda pilot: _after_an_oracle_run(pilot, 20))


def test_heat_map_without_colour(snap_compare, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    app = paper(teacher="oracle", episodes=200)
    assert app.no_color
    assert snap_compare(app, terminal_size=(80, 24), run_before=lambda pilot: _after_an_oracle_run(pilot, 20))
