"""Everything re-fits on every resize: the status line and the timeline end with "…" when cut,
and the footer offers exactly the keys that work at the new size (issue 8 part 5)."""

from __future__ import annotations

import pytest

from tui_irl.app.app import make_app, make_replay_app
from tui_irl.session import SessionConfig, read_log

from conftest import run_logged


def rows(app) -> list[str]:
    return [strip.text for strip in app.screen._compositor.render_strips()]


def status_rows(app) -> list[str]:
    """The two status lines as the terminal shows them (above the footer)."""
    return rows(app)[-3:-1]


CONFIG = SessionConfig(teacher="probabilistic:0.5", mode="shape", alpha=0.5, seed=3, episodes=40)


@pytest.mark.asyncio
async def test_the_status_line_is_cut_with_an_ellipsis_after_a_resize(sessions):
    app = make_app(CONFIG, sessions_dir=sessions)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("full_stop", "full_stop")
        line1 = app.screen.query_one("StatusBar").state.line1
        assert 78 < len(line1) < 98 and status_rows(app)[0].strip() == line1
        await pilot.resize_terminal(80, 24)
        await pilot.pause()
        first, _ = status_rows(app)
        assert len(first) == 80 and first.rstrip().endswith("…")
        assert first.strip()[:-1] == line1[:77]
        await pilot.resize_terminal(100, 30)
        await pilot.pause()
        assert status_rows(app)[0].strip() == line1  # and whole again


@pytest.mark.asyncio
async def test_the_footer_follows_every_resize(sessions):
    """120x40 shows everything (no v); 100x30 needs v; back at 120x40 v is gone again."""
    app = make_app(CONFIG, sessions_dir=sessions)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        assert "v view" not in rows(app)[-1]
        await pilot.resize_terminal(100, 30)
        await pilot.pause()
        assert "v view" in rows(app)[-1]
        await pilot.press("v")
        assert app.screen.view == "steps"  # and v works
        await pilot.resize_terminal(120, 40)
        await pilot.pause()
        assert "v view" not in rows(app)[-1]


@pytest.mark.asyncio
def timeline_row(app) -> str:
    """The screen's row that holds the replay timeline's bar."""
    (row,) = [r for r in rows(app) if "━" in r and ("·" in r or "…" in r) and "greedy" not in r]
    return row


async def test_the_replay_timeline_refits_after_a_resize(sessions):
    log = read_log(run_logged(CONFIG, sessions))
    app = make_replay_app(log, sessions_dir=sessions)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("end", "left", "left")
        label = f"{len(app.screen.timeline) - 2}/{len(app.screen.timeline)} · episode"
        timeline = timeline_row(app)
        assert label in timeline
        assert timeline.rstrip().endswith("episode 40")
        await pilot.resize_terminal(80, 24)
        await pilot.pause()
        timeline = timeline_row(app)
        assert len(timeline) == 80 and timeline.rstrip().endswith("episode 40")
        status = status_rows(app)[1]
        assert status.rstrip().endswith("…")  # "last: … by probabilistic:0.5 … log name" is cut
        await pilot.resize_terminal(30, 10)
        await pilot.pause()
        timeline = timeline_row(app)
        assert timeline.rstrip().endswith("…") and "━" in timeline  # the label is cut, the bar stays
