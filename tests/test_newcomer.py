"""A newcomer's first minutes in the app: what the screen says before and after each decision.

Each test reads the screen (or the state a widget shows) as a person would and checks that it
explains itself: what accept and reject do, numbers at α = 0.001, the first step, ties, charts,
the small terminal, colours, replay, the summary's yardsticks, one help and one quit, a still
Q-table.
"""

from __future__ import annotations

import pytest
from rich.color import Color, ColorSystem
from rich.style import Style

from tui_irl.app.app import make_app, make_replay_app
from tui_irl.app.charts import MeanQChart, RewardChart, StepsChart
from tui_irl.app.compare import CompareScreen
from tui_irl.app.grid import GOAL, HAZARD, SHELF, GridState, GridView, greedy_sets, heat, render_grid
from tui_irl.app.numbers import scale_for
from tui_irl.app.panels import QTable, StatusBar
from tui_irl.app.screens import HelpScreen, SummaryScreen
from tui_irl.core.layout import Layout
from tui_irl.session import SessionConfig, read_log
from tui_irl.session.config import preset_values

from conftest import run_logged, run_until


def paper(**changes) -> SessionConfig:
    """The study's Q-learning preset (α = 0.001), as `tui-irl train` starts it."""
    return SessionConfig(**{**preset_values("paper-q"), "seed": 3, **changes})


def screen_text(app) -> str:
    return "\n".join(strip.text for strip in app.screen._compositor.render_strips())


def grid_text(app) -> list[str]:
    lines = app.main_screen.query_one(GridView)._lines
    return ["".join(t for t, _ in line) for line in lines]


def chart_text(chart) -> str:
    return "\n".join(strip.text for strip in chart._lines)


def footer_labels(app) -> list[str]:
    return [b.description for (_, b, enabled, _) in app.active_bindings.values() if enabled and b.show]


# 1 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
@pytest.mark.parametrize(("mode", "reject_line", "moves"), [
    ("replace", "r reject: move anyway, learn -1", True),
    ("shape", "r reject: move, learn env -1", True),
    ("veto", "r reject: stay, learn -1", False),
])
async def test_the_screen_says_what_accept_and_reject_do_in_the_sessions_mode(mode, reject_line, moves):
    app = make_app(paper(mode=mode), log=False)
    async with app.run_test(size=(80, 24)) as pilot:
        shown = screen_text(app)
        assert reject_line in shown
        assert ("a accept: move, learn env +1" if mode == "shape" else "a accept: move, learn env reward") in shown
        before = app.controller.session.env.s
        p = app.controller.proposal
        await pilot.press("r")
        step = app.controller.effect.step
        assert step.executed is moves  # what the line said is what happened
        if not moves:
            assert app.controller.session.env.s == before
        await pilot.press("plus")  # a bonus for the next decision: the lines say it
        assert ("r reject: stay, learn +1" if mode == "veto" else "+1") in screen_text(app)
        assert p is not None


@pytest.mark.asyncio
async def test_the_help_explains_the_three_modes_and_how_to_choose_one():
    app = make_app(paper(), log=False)
    async with app.run_test(size=(80, 60)) as pilot:
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        shown = screen_text(app)
        for mode in ("replace", "shape", "veto"):
            assert f" {mode} " in shown
        flat = " ".join(" ".join(line.strip(" │╭╮╰╯─▁▇█").split()) for line in shown.splitlines())  # unwrapped
        assert "--mode replace|shape|veto" in flat and "robot still moves" in flat and "robot stays" in flat
        assert "--preset fast" in flat


# 2 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
async def test_learning_at_alpha_0001_is_readable_in_table_proposal_heat_map_and_chart():
    app = make_app(paper(teacher="oracle", episodes=200), log=False)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("r")  # one reject: Q moves by a thousandth
        table = "\n".join("".join(t for t, _ in line) for line in app.main_screen.query_one(QTable)._lines)
        assert "in units of 10⁻³" in table and "-1.000" in table
        assert "-0.0010" not in table and "+0.0000" not in table
        while len(app.controller.session.episodes) < 100:
            app.controller.run(500, budget_s=1.0)
        await pilot.press("h")
        app.main_screen.refresh_charts()
        chart = app.main_screen.query_one(MeanQChart)
        await run_until(pilot, lambda: "┤" in chart_text(chart))
        q = app.controller.session.q
        scale = scale_for(q.ravel().tolist())
        # The chart reads in the table's unit: one unit of Q on the screen.
        assert ("Mean Q per action" + (f" ({scale.note})" if scale.note else "")) in chart_text(chart)
        values = q.max(axis=1)
        best = int(values.argmax())
        label = scale.fit(float(values[best]), 9)
        assert any(label in line for line in grid_text(app))  # the best cell's value, readable
        assert "+0.00 " not in "\n".join(grid_text(app))
        assert app.main_screen.query_one("#guide")._lines  # the heat map's key names the range
        key = "".join(t for t, _ in app.main_screen.query_one("#guide")._lines[0])
        assert "heat V(s)" in key and label.strip() in key
        # the colours follow the values on show: the best cell is the deepest blue
        state = app.main_screen.query_one(GridView).state
        low, high = min(state.values), max(state.values)
        assert heat(high, low, high).bgcolor != heat(high / 10, low, high).bgcolor


def test_each_sign_of_the_heat_map_uses_the_whole_colour_range():
    assert heat(-0.001, -0.001, 0.5).bgcolor == heat(-10, -10, 0.5).bgcolor  # the deepest orange
    assert heat(0.5, -0.001, 0.5).bgcolor.triplet.blue > heat(0.05, -0.001, 0.5).bgcolor.triplet.blue
    assert heat(0.0, -1, 1) == Style()


@pytest.mark.asyncio
async def test_a_newcomer_is_told_that_the_fast_preset_learns_visibly():
    app = make_app(paper(), log=False)
    async with app.run_test(size=(120, 40)):
        assert "try --preset fast to see learning sooner" in screen_text(app)
    fast = make_app(SessionConfig(**{**preset_values("fast"), "seed": 3}), log=False)
    async with fast.run_test(size=(120, 40)):
        assert "--preset fast" not in screen_text(fast)  # it is the fast preset already


# 3 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
@pytest.mark.parametrize("size", [(80, 24), (100, 30)])
async def test_a_first_step_is_suggested_until_the_first_decision_then_the_legend(size):
    app = make_app(paper(), log=False)
    async with app.run_test(size=size) as pilot:
        shown = screen_text(app)
        assert "Press a to accept the move the arrow proposes, or r to reject it" in shown
        await pilot.press("a")
        shown = screen_text(app)
        assert "Press a to accept" not in shown
        assert "● robot  G goal  H hazard  ▒ shelf  ━▶ greedy" in shown  # the legend, at this size


@pytest.mark.asyncio
async def test_footer_labels_read_as_words_and_the_reward_size_is_not_called_h():
    app = make_app(paper(), log=False)
    async with app.run_test(size=(80, 24)) as pilot:
        labels = footer_labels(app)
        # replace mode: + and - set the reward a reject teaches
        assert {"accept", "reject", "reject +", "reject −", "auto", "help", "quit"} <= set(labels)
        assert not any("h" == label.strip("+-") for label in labels)
        status = app.main_screen.query_one(StatusBar).state.line2
        assert status.startswith("reward ±1") and "h ±" not in status
        await pilot.press("right_square_bracket")
        assert app.main_screen.query_one(StatusBar).state.line2.startswith("reward ±2")
        assert "r reject: move anyway, learn -2" in screen_text(app)


# 4 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
async def test_a_greedy_choice_among_equal_values_is_called_a_tie():
    app = make_app(paper(epsilon=0.0, epsilon_min=0.0), log=False)  # never exploring
    async with app.run_test(size=(80, 24)):
        assert "greedy (tie of 4: random)" in screen_text(app)  # nothing is known yet


def test_the_heat_map_draws_ties_as_ties():
    import numpy as np

    q = np.zeros((16, 4))
    q[0] = [0.0, 0.5, 0.0, 0.5]  # DOWN and RIGHT tie in (0,0)
    q[1] = [0.0, 0.0, 0.2, 0.0]  # LEFT alone in (0,1)
    policy = greedy_sets(q)
    assert policy[0] == (1, 3) and policy[1] == (2,) and policy[5] == ()
    values = tuple(q.max(axis=1).tolist())
    lines = render_grid(GridState(Layout(), (3, 3), None, False, values, policy), 33, 13)
    text = ["".join(t for t, _ in line) for line in lines]
    assert text[2][1:8].strip() == "↓→"  # both tied arrows, not the first maximum
    assert text[2][9:16].strip() == "←"
    assert text[5][9:16].strip() == ""  # all four tie: no arrow


# 5 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
async def test_charts_say_when_there_is_nothing_yet_and_count_whole_episodes():
    app = make_app(paper(teacher="oracle"), log=False)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.main_screen
        screen.refresh_charts()
        await pilot.pause()
        for chart in (StepsChart, RewardChart):
            assert "no finished episode yet" in chart_text(screen.query_one(chart))
        assert "no Q-value learned yet" in chart_text(screen.query_one(MeanQChart))
        await run_until(pilot, lambda: bool(app.controller.run(1)) and len(app.controller.session.episodes) >= 1)
        screen.redraw()
        screen.refresh_charts()
        steps = screen.query_one(StepsChart)
        await run_until(pilot, lambda: "episode" in chart_text(steps) and "no finished" not in chart_text(steps))
        text = chart_text(steps)
        assert "0.5" not in text and "1.5" not in text  # not an axis from 0.50 to 1.50
        ticks = text.splitlines()[-2].split()
        assert ticks[0] == "1" and ticks[-1] == "10" and all(t.isdigit() for t in ticks)
        meanq = chart_text(screen.query_one(MeanQChart))
        assert all(arrow in meanq for arrow in "↑↓←→")  # every bar's label is on screen


# 6 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
async def test_the_auto_run_speed_fits_the_status_line_at_80x24():
    app = make_app(paper(teacher="probabilistic:0.5"), log=False)
    async with app.run_test(size=(80, 24)):
        assert "auto ⏸ 10/s" in screen_text(app)


@pytest.mark.asyncio
async def test_the_compare_table_keeps_each_group_on_one_line_at_80x24(sessions):
    for seed in range(3):
        run_logged(SessionConfig(teacher="oracle", alpha=0.5, episodes=8, seed=seed), sessions)
    app = make_app(SessionConfig(episodes=2, seed=1), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("s")
        assert isinstance(app.screen, CompareScreen)
        picks = app.screen.query_one("SelectionList")
        await run_until(pilot, lambda: picks.option_count == 3)
        await pilot.press("a", "g")  # one group per session: three rows
        await pilot.pause()
        rows = [line for line in screen_text(app).splitlines() if "Q-learning" in line and "%" in line
                and "│" in line]
        assert len(rows) == 3  # one line per session, every figure on it
        assert all(line.count("%") == 2 for line in rows)
        await pilot.press("v")  # the charts, over the whole width
        assert app.screen.query_one("#compare-charts").display and not app.screen.query_one("#compare-table").display


# 7 -------------------------------------------------------------------------------------------
def standard(color) -> int:
    return Color.parse(str(color)).downgrade(ColorSystem.STANDARD).number


def test_in_16_colours_heat_never_takes_the_goal_or_hazard_colour():
    kept = {standard(GOAL.bgcolor.name), standard(HAZARD.bgcolor.name)}
    for x in (0.01, 0.2, 0.5, 0.8, 1.0):
        assert standard(heat(x, -1, 1).bgcolor.name) not in kept
        assert standard(heat(-x, -1, 1).bgcolor.name) not in kept
    assert standard(heat(1, -1, 1).bgcolor.name) != standard(heat(-1, -1, 1).bgcolor.name)
    assert standard(SHELF.bgcolor.name) not in kept


def test_without_colour_letters_and_shapes_tell_the_cells_apart():
    layout = Layout(shelves=((0, 0),))
    values = tuple([0.5] * 16)
    text = ["".join(t for t, _ in line)
            for line in render_grid(GridState(layout, (3, 3), None, False, values, greedy_sets_of(16)), 33, 13)]
    assert text[7][17:24].strip() == "G" and text[8][17:24].strip() == "goal"
    assert text[4][17:24].strip() == "H" and text[5][17:24].strip() == "hazard"
    assert text[1][1:8] == "▒" * 7  # a shelf
    assert text[1][9:16].strip() == "+500.00"  # a heat cell: its value (×10⁻³), with a sign


def greedy_sets_of(n: int) -> tuple:
    return tuple([(3,)] * n)


# 8 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
async def test_replay_speaks_plainly_keeps_notices_off_the_timeline_and_cells_two_rows_high(sessions):
    config = SessionConfig(teacher="oracle", alpha=0.5, episodes=3, seed=5)
    log = read_log(run_logged(config, sessions, undo_every=4))
    app = make_replay_app(log)
    async with app.run_test(size=(80, 24), notifications=True) as pilot:
        screen = app.screen
        undo_at = next(i for i, f in enumerate(screen.timeline.frames) if f.kind == "undo")
        screen.move_to(undo_at)
        await pilot.pause()
        shown = screen_text(app)
        assert "frame" not in shown
        assert f"next: undo (step {screen.timeline.frames[undo_at].rec['step'] + 1} taken back)" in shown
        await pilot.press("h")
        grid = grid_text(app)
        assert len(grid) == 13  # cells two rows high at 80x24 ...
        assert all(grid[1 + 3 * r][1 + 8 * c:8 + 8 * c].strip() for r in range(4) for c in (0, 1))  # ... with values
        app.notify("a notice")
        await run_until(pilot, lambda: bool(app.screen.query("Toast")))
        await pilot.pause()
        toast = app.screen.query_one("Toast")
        timeline = app.screen.query_one("#timeline")
        assert toast.region.y + toast.region.height <= timeline.region.y


# 9 -------------------------------------------------------------------------------------------
@pytest.mark.asyncio
@pytest.mark.parametrize(("preset", "figures"), [("paper-q", ("75 %", "7.5", "12", "30 %")),
                                                 ("paper-sarsa", ("60 %", "3.8", "16.13", "25 %"))])
async def test_the_summary_gives_each_figure_a_meaning_and_the_studys_yardstick(preset, figures):
    config = SessionConfig(**{**preset_values(preset), "seed": 3, "teacher": "oracle", "episodes": 3})
    app = make_app(config, log=False)
    async with app.run_test(size=(80, 60)) as pilot:
        await pilot.press(*[">"] * 6, "space")
        await run_until(pilot, lambda: isinstance(app.screen, SummaryScreen))
        await pilot.pause()
        shown = screen_text(app)
        assert "this session" in shown and "the study" in shown
        def row(label: str) -> str:
            line = next(line.split(label, 1)[1] for line in shown.splitlines() if label in line)
            return line.replace("│", " ")

        assert row("Success rate").split()[-2:] == figures[0].split()  # the study's, last
        assert row("Average total reward per episode").split()[-1] == figures[1]
        assert row("Average steps per episode").split()[-1] == figures[2]
        assert row("Exploration rate").split()[-2:] == figures[3].split()
        assert "100 % = every one" in shown and "100 % = all" in shown and "0 = nothing" in shown
        flat = " ".join(" ".join(line.strip(" │╭╮╰╯─▁▇█").split()) for line in shown.splitlines())  # unwrapped
        assert "--preset fast" in flat


# 10 ------------------------------------------------------------------------------------------
@pytest.mark.asyncio
async def test_the_palette_has_one_help_and_one_quit():
    app = make_app(paper(), log=False)
    async with app.run_test(size=(80, 24)):
        titles = [c.title for c in app.get_system_commands(app.screen)]
        assert "Keys" not in titles
        assert titles.count("Quit") == 1 and titles.count("Show the keys") == 1
        quit_command = next(c for c in app.get_system_commands(app.screen) if c.title == "Quit")
        assert quit_command.callback.func.__name__ == "action_quit_session"  # the app's, closing the log


# 11 ------------------------------------------------------------------------------------------
@pytest.mark.asyncio
async def test_the_q_table_stays_put_when_the_proposal_line_grows():
    config = SessionConfig(**{**preset_values("fast"), "seed": 3, "teacher": "oracle", "episodes": 150})
    app = make_app(config, log=False)
    async with app.run_test(size=(80, 24)) as pilot:
        x = app.main_screen.query_one("#middle").region.x
        while len(app.controller.session.episodes) < 100:
            app.controller.run(1)
        app.main_screen.redraw()
        await pilot.pause()
        assert "episode 101" in screen_text(app)
        assert app.main_screen.query_one("#middle").region.x == x
        # Whatever the panel under the grid holds, the column keeps the grid's width.
        panel = app.main_screen.query_one("#proposal")
        panel.set_lines([(("a proposal line far wider than the grid is " * 2, Style()),)] * 6)
        await pilot.pause()
        assert app.main_screen.query_one("#middle").region.x == x


@pytest.mark.asyncio
async def test_the_grid_and_its_column_follow_a_resize():
    app = make_app(paper(), log=False)
    async with app.run_test(size=(80, 24)) as pilot:
        assert app.main_screen.query_one("#left").region.width == 34
        await pilot.resize_terminal(120, 40)
        await pilot.pause()
        grid = grid_text(app)
        assert len(grid[0]) == 41 and len(grid) == 17  # cells of 9 x 3
        assert app.main_screen.query_one("#left").region.width == 42
        await pilot.resize_terminal(80, 24)
        await pilot.pause()
        assert len(grid_text(app)) == 13 and app.main_screen.query_one("#left").region.width == 34
