"""The compare screen under Pilot: pick sessions, see the comparison and its charts."""

from __future__ import annotations

from tui_irl.session import SessionConfig
from tui_irl.ui.app import make_app
from tui_irl.ui.compare import CompareScreen, GroupsBars, GroupsChart

from conftest import run_logged, run_until


def screen_text(app) -> str:
    return "\n".join(strip.text for strip in app.screen._compositor.render_strips())


async def test_pick_sessions_and_compare_them(sessions):
    for seed in range(3):
        run_logged(SessionConfig(teacher="oracle", alpha=0.5, episodes=8, seed=seed), sessions)
        run_logged(SessionConfig(teacher="none", alpha=0.5, episodes=8, seed=seed), sessions)
    app = make_app(SessionConfig(episodes=2, seed=1), sessions_dir=sessions)
    async with app.run_test(size=(140, 45)) as pilot:
        await pilot.press("s")  # from the training screen: the sessions of its folder
        assert isinstance(app.screen, CompareScreen)
        picks = app.screen.query_one("SelectionList")
        await run_until(pilot, lambda: picks.option_count == 6)  # not the live one: no episode yet
        await pilot.press("c")  # nothing picked yet
        assert "Pick two or more" in screen_text(app)
        await pilot.press("a", "c")
        await pilot.pause()
        text = screen_text(app)
        assert "Success rate" in text and text.count("(n=3, t-interval)") == 2
        steps = app.screen.query_one("#c-steps", GroupsChart)
        labels = [label for label, _ in steps._data[1]]
        assert sorted(labels) == ["Q-learning · replace · none", "Q-learning · replace · oracle"]
        assert len(app.screen.query_one("#c-meanq", GroupsBars)._data[0]) == len(labels)
        await pilot.press("g")  # one column per session
        await pilot.pause()
        assert len(steps._data[1]) == 6
        await pilot.press("escape")
        assert not isinstance(app.screen, CompareScreen)
        await pilot.press("a")  # back to training
        assert app.controller.session.step_count == 1
