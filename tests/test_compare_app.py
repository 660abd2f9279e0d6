"""The compare screen under Pilot: pick sessions, see the comparison and its charts."""

from __future__ import annotations

from tui_irl.app.app import make_app
from tui_irl.app.compare import CompareScreen, GroupsBars, GroupsChart
from tui_irl.app.numbers import scale_for
from tui_irl.session import SessionConfig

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


async def open_sessions(pilot, count: int):
    """From the training screen, the compare screen with its ``count`` sessions listed."""
    await pilot.press("s")
    picks = pilot.app.screen.query_one("SelectionList")
    await run_until(pilot, lambda: picks.option_count == count)
    return picks


def picks_rows(app) -> list[str]:
    return [line.strip("▊▎ ") for line in screen_text(app).splitlines() if "ep ·" in line]


async def test_space_picks_the_first_row_at_once_and_a_glyph_marks_what_is_picked(sessions):
    for seed in range(3):
        run_logged(SessionConfig(alpha=0.5, episodes=3, seed=seed), sessions)
    app = make_app(SessionConfig(episodes=2, seed=1), sessions_dir=sessions)
    async with app.run_test(size=(140, 45)) as pilot:
        picks = await open_sessions(pilot, 3)
        await pilot.press("space")  # no arrow key first
        assert len(picks.selected) == 1
        rows = picks_rows(app)
        assert rows[0].startswith("[x] ") and all(r.startswith("[ ] ") for r in rows[1:]), rows
        await pilot.press("down", "down", "space", "up", "up", "space")  # the first one off again
        await pilot.pause()
        assert [r[:4] for r in picks_rows(app)] == ["[ ] ", "[ ] ", "[x] "]


async def test_sessions_of_two_learning_rates_are_two_columns_named_by_it(sessions):
    from test_chart_ticks import axis_labels, is_round_axis

    for seed in range(2):
        run_logged(SessionConfig(alpha=0.001, episodes=4, seed=seed), sessions)
        run_logged(SessionConfig(alpha=0.5, episodes=4, seed=seed), sessions)
    app = make_app(SessionConfig(episodes=2, seed=1), sessions_dir=sessions)
    async with app.run_test(size=(140, 45)) as pilot:
        await open_sessions(pilot, 4)
        assert all(" · alpha 0." in row for row in picks_rows(app))  # the rows name it too
        await pilot.press("a", "c")
        await pilot.pause()
        labels = sorted(label for label, _ in app.screen.query_one("#c-steps", GroupsChart)._data[1])
        assert labels == ["Q-learning · replace · none · alpha 0.001", "Q-learning · replace · none · alpha 0.5"]
        assert screen_text(app).count("(n=2, t-interval)") == 2
        assert "is a branch of" not in screen_text(app)
        bars = app.screen.query_one("#c-meanq", GroupsBars)
        drawn = lambda: "\n".join(strip.text for strip in bars._lines)  # noqa: E731
        await run_until(pilot, lambda: "┤" in drawn())
        note = scale_for(v for means in bars._data[1] for v in means).note
        assert note and f"Mean Q per action ({note})" in drawn()  # one factor, named: not -0.00
        ys, _ = axis_labels(drawn())
        assert is_round_axis(ys), ys


async def test_a_branch_compared_with_its_parent_is_warned_about_on_screen(sessions):
    from tui_irl.session import read_log
    from tui_irl.session.replay import branch

    parent = read_log(run_logged(SessionConfig(teacher="oracle", alpha=0.5, episodes=4, seed=3), sessions))
    session, writer = branch(parent, 10, sessions)
    while not session.finished:
        session.teacher_step()
    session.close()
    app = make_app(SessionConfig(episodes=2, seed=1), sessions_dir=sessions)
    async with app.run_test(size=(140, 45)) as pilot:
        await open_sessions(pilot, 2)
        await pilot.press("a", "c")
        await pilot.pause()
        box = app.screen.query_one("#compare-table").region  # the table's column, not the charts beside
        lines = screen_text(app).splitlines()[box.y:box.y + box.height]
        text = " ".join(" ".join(line[box.x:box.x + box.width] for line in lines).split())
        assert f"warning: {writer.path.stem} is a branch of {parent.path.stem} from its step 10" in text
        assert any("is a branch of" in n.message for n in app._notifications)


def test_the_compare_screen_at_80x24_in_a_real_terminal(tmux, sessions):
    import sys

    from test_terminal import wait_for

    for seed in range(2):
        run_logged(SessionConfig(alpha=0.001, episodes=4, seed=seed), sessions)
        run_logged(SessionConfig(alpha=0.5, episodes=4, seed=seed), sessions)
    tmux("new-session", "-d", "-s", "cmp", "-x", "80", "-y", "24",
         f"{sys.executable} -m tui_irl train --episodes 3 --sessions-dir {sessions}")
    screen = lambda: tmux("capture-pane", "-p", "-t", "cmp")  # noqa: E731
    wait_for(screen, lambda s: "step 0" in s)
    tmux("send-keys", "-t", "cmp", "s")
    wait_for(screen, lambda s: s.count("[ ] ") == 4)
    tmux("send-keys", "-t", "cmp", "Space")
    shown = wait_for(screen, lambda s: s.count("[x] ") == 1)
    assert "▐X▌" not in shown and shown.count("[ ] ") == 3
    tmux("send-keys", "-t", "cmp", "a", "c")
    shown = wait_for(screen, lambda s: "alpha 0.5" in s and "group" in s and "[ ] " not in s)
    table = " ".join(line.strip("│ ") for line in shown.splitlines() if line.startswith("│"))
    assert "alpha 0.001" in table and "alpha 0.5" in table  # whole, where the narrow table cut them
    assert all(len(line) <= 80 for line in shown.splitlines())
    tmux("send-keys", "-t", "cmp", "Escape")
    wait_for(screen, lambda s: "step 0" in s)
    tmux("send-keys", "-t", "cmp", "q")
