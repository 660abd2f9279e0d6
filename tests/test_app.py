"""The Textual app under Pilot: every key and flow, and the logs it writes."""

from __future__ import annotations

import pytest

from tui_irl.analysis.metrics import session_metrics
from tui_irl.app.app import make_app
from tui_irl.app.controller import SPEEDS
from tui_irl.app.grid import GridView
from tui_irl.app.panels import StatusBar
from tui_irl.app.screens import TRAIN_KEYS, HelpScreen, SummaryScreen
from tui_irl.session import SessionConfig, read_log, verify

from conftest import run_until

TEACHERS = ["none", "oracle", "noisy:0.2", "probabilistic:0.5", "early:20", "importance:2", "mistake:2@10"]


def config(**changes) -> SessionConfig:
    return SessionConfig(**{"alpha": 0.5, "seed": 3, "episodes": 4, **changes})


def main(app):
    """The training screen (below any dialog)."""
    return app.main_screen


def status(app) -> str:
    st = main(app).query_one(StatusBar).state
    return f"{st.line1}\n{st.line2}"


def screen_text(app) -> str:
    """What the terminal shows now, as plain text."""
    return "\n".join(strip.text for strip in app.screen._compositor.render_strips())


def footer_keys(app) -> set[str]:
    """The actions the footer offers now (the bindings that are shown and apply)."""
    return {b.action.split("(")[0] for (_, b, enabled, _) in app.active_bindings.values()
            if enabled and b.show}


@pytest.mark.asyncio
async def test_accept_moves_the_robot_and_is_logged_as_a_persons_decision(sessions):
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        p = app.controller.proposal
        await pilot.press("a")
        step = app.controller.effect.step
        assert (step.decision, step.who, step.state, step.action) == ("accept", "human", p.state, p.action)
        # replace mode: an accept learns the environment reward, so no human reward is recorded
        assert step.human_reward == 0.0 and step.response_ms is not None and step.response_ms >= 0
        grid = main(app).query_one(GridView).state
        assert grid.robot == app.controller.session.env.layout.cell(step.next_state) or step.terminated
        assert "step 1" in status(app)
        await pilot.press("enter")
        assert app.controller.session.step_count == 2
        await pilot.press("q")
    log = read_log(app.controller.log_path)
    assert [r["who"] for r in log.steps] == ["human", "human"]
    assert log.end["reason"] == "quit"
    assert verify(log).ok


@pytest.mark.asyncio
@pytest.mark.parametrize("mode", ["replace", "veto"])
async def test_plus_says_it_is_a_rejects_reward_and_an_accept_does_not_use_it(sessions, mode):
    app = make_app(config(mode=mode), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        labels = {b.description for (_, b, enabled, _) in app.active_bindings.values() if enabled and b.show}
        assert {"reject +", "reject −"} <= labels and not {"bonus", "penalty"} & labels
        await pilot.press("plus")
        assert "(next +1, if rejected)" in status(app)
        await pilot.press("a")
        step = app.controller.effect.step
        assert step.decision == "accept" and step.human_reward == 0.0 and step.reward == step.env_reward
        await pilot.press("q")
    log = read_log(app.controller.log_path)
    assert log.episodes == [] or log.episodes[0]["human_reward"] == 0.0
    assert session_metrics(log, with_policy=False).total_human_reward == 0.0


@pytest.mark.asyncio
async def test_reject_and_reward_sizes(sessions):
    app = make_app(config(mode="shape"), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("r")
        assert app.controller.effect.step.human_reward == -1.0
        await pilot.press("right_square_bracket", "right_square_bracket")  # 1 -> 2 -> 5
        assert "reward ±5" in status(app)
        await pilot.press("r")
        assert app.controller.effect.step.human_reward == -5.0
        await pilot.press("left_square_bracket")  # 5 -> 2
        await pilot.press("plus")
        assert "(next +2)" in status(app)  # shape: the next decision, whichever it is
        await pilot.press("r")  # a reject that carries the +2 set with '+'
        assert app.controller.effect.step.human_reward == 2.0
        assert app.controller.pending is None  # used once
        await pilot.press("minus", "minus")  # the same key again clears it
        assert app.controller.pending is None
        await pilot.press("minus", "a")
        assert app.controller.effect.step.human_reward == -2.0
        await pilot.press("q")
    log = read_log(app.controller.log_path)
    assert [r["human_reward"] for r in log.steps] == [-1.0, -5.0, 2.0, -2.0]
    # shape mode: the update used env reward + the human reward
    assert all(r["reward"] == r["env_reward"] + r["human_reward"] for r in log.steps)
    assert verify(log).ok


@pytest.mark.asyncio
@pytest.mark.parametrize("teacher", TEACHERS)
async def test_auto_run_with_each_teacher(sessions, teacher):
    app = make_app(config(teacher=teacher, episodes=1000), sessions_dir=sessions)
    async with app.run_test(size=(120, 40)) as pilot:
        for _ in range(SPEEDS.index(500) - SPEEDS.index(10)):
            await pilot.press("greater_than_sign")
        await pilot.press("less_than_sign")  # one step slower: 500 -> 200
        assert app.controller.speed == 200
        await pilot.press("space")
        assert main(app).running and "auto ▶ 200/s" in status(app)
        await run_until(pilot, lambda: app.controller.session.step_count >= 40)
        await pilot.press("space")
        assert not main(app).running
        made = app.controller.session.step_count
        await pilot.pause(0.2)
        assert app.controller.session.step_count == made  # stopped means stopped
        await pilot.press("full_stop")  # one teacher decision
        assert app.controller.session.step_count == made + 1
        await pilot.press("q")
    log = read_log(app.controller.log_path)
    assert {r["who"] for r in log.steps} == {f"teacher:{teacher.split(':')[0].split('@')[0]}"}
    assert verify(log).ok


@pytest.mark.asyncio
async def test_the_person_takes_over_during_auto_run(sessions):
    app = make_app(config(teacher="oracle", episodes=1000), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("space")
        await run_until(pilot, lambda: app.controller.session.step_count >= 3)
        await pilot.press("r")
        assert not main(app).running
        assert app.controller.effect.step.who == "human"
        await pilot.press("q")
    assert verify(read_log(app.controller.log_path)).ok


@pytest.mark.asyncio
async def test_undo_steps_back_and_the_footer_follows(sessions):
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        assert "undo" not in footer_keys(app)
        first = app.controller.proposal
        await pilot.press("a", "a")
        assert "undo" in footer_keys(app)
        await pilot.press("u")
        assert app.controller.session.step_count == 1
        await pilot.press("u")
        assert app.controller.proposal == first
        assert "undo" not in footer_keys(app)
        await pilot.press("q")
    log = read_log(app.controller.log_path)
    assert log.undos == 2 and log.steps == []
    assert verify(log).ok


@pytest.mark.asyncio
async def test_episode_budget_opens_the_summary_and_closes_the_log(sessions):
    app = make_app(config(teacher="oracle", episodes=3), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        assert {"decide", "auto"} <= footer_keys(app)
        for _ in range(6):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        await run_until(pilot, lambda: isinstance(app.screen, SummaryScreen))
        await pilot.pause()
        assert app.controller.session.closed
        log = read_log(app.controller.log_path)  # complete on disk while the summary shows
        assert log.end["reason"] == "completed" and len(log.episodes) == 3
        assert "decide" not in footer_keys(app) and "auto" not in footer_keys(app)
        metrics = app.controller.metrics
        assert metrics.episodes == 3
        shown = screen_text(app)
        for label in ("Average total reward per episode", "Success rate", "Average steps per episode",
                      "Exploration rate", "continue for 3 more episodes"):
            assert label in shown
        assert f"{100 * metrics.success_rate:.1f} %" in shown
        await pilot.press("c")  # continue: three more episodes into the same log
        assert not isinstance(app.screen, SummaryScreen)
        assert "decide" in footer_keys(app)
        await pilot.press("space")
        await run_until(pilot, lambda: isinstance(app.screen, SummaryScreen))
        await pilot.press("q")
    log = read_log(app.controller.log_path)
    assert [r["type"] for r in log.records if r["type"] in ("end", "resume")] == ["end", "resume", "end"]
    assert len(log.episodes) == 6
    assert verify(log).ok


@pytest.mark.asyncio
async def test_help_lists_every_key_and_closes(sessions):
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 60)) as pilot:  # tall enough for the whole help
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        shown = screen_text(app)
        for key, _ in TRAIN_KEYS:
            assert key in shown
        bound = {b.key for b in main(app).BINDINGS}
        for key in ("a", "r", "u", "h", "v", "q", "space"):
            assert any(key in k.split(",") for k in bound)
        await pilot.press("escape")
        assert not isinstance(app.screen, HelpScreen)
        await pilot.press("a")  # keys work again
        assert app.controller.session.step_count == 1


@pytest.mark.asyncio
async def test_heat_map_and_policy_toggle(sessions):
    app = make_app(config(teacher="oracle"), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        assert main(app).query_one(GridView).state.values is None
        await pilot.press("h")
        grid = main(app).query_one(GridView).state
        assert grid.values is not None and len(grid.values) == 16 and grid.policy is not None
        await pilot.press("h")
        assert main(app).query_one(GridView).state.values is None


@pytest.mark.asyncio
async def test_small_terminals_cycle_views_and_large_ones_show_everything(sessions):
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        assert main(app).has_class("-narrow") and "view" in footer_keys(app)
        shown = lambda *ids: [main(app).query_one(f"#{i}").display for i in ids]  # noqa: E731
        assert shown("middle", "right") == [True, False]
        await pilot.press("v")
        assert main(app).view == "steps"
        assert shown("middle", "right", "steps", "reward", "meanq") == [False, True, True, False, False]
        await pilot.press("v")
        assert shown("steps", "reward", "meanq") == [False, True, False]
        await pilot.press("v", "v")
        assert main(app).view == "table"
        await pilot.resize_terminal(120, 40)
        await pilot.pause()
        assert main(app).has_class("-wide") and "view" not in footer_keys(app)
        assert shown("middle", "right", "steps", "reward", "meanq") == [True] * 5


@pytest.mark.asyncio
async def test_the_command_palette_offers_the_session_commands(sessions):
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        titles = [c.title for c in app.get_system_commands(app.screen)]
        for title in ("Accept the proposal", "Reject the proposal", "Start or stop auto-run",
                      "Toggle the heat map", "Quit"):
            assert title in titles
        assert "Undo the last step" not in titles  # nothing to undo yet
        accept = next(c for c in app.get_system_commands(app.screen) if c.title == "Accept the proposal")
        accept.callback()
        await pilot.pause()
        assert app.controller.session.step_count == 1


@pytest.mark.asyncio
async def test_ctrl_c_quits_and_closes_the_log(sessions):
    app = make_app(config(), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("a")
        await pilot.press("ctrl+c")
    log = read_log(app.controller.log_path)
    assert log.end["reason"] == "quit" and len(log.steps) == 1


@pytest.mark.asyncio
async def test_escape_on_the_summary_goes_back_to_the_session(sessions):
    """Escape closes the summary dialog; it does not quit (issue 8 part 11). q quits."""
    app = make_app(config(teacher="oracle", episodes=2), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        for _ in range(6):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        await run_until(pilot, lambda: isinstance(app.screen, SummaryScreen))
        await pilot.press("escape")
        await pilot.pause()
        assert app.is_running and app.return_code is None
        assert not isinstance(app.screen, SummaryScreen)
        assert "summary" in footer_keys(app) and "decide" not in footer_keys(app)
        await pilot.press("c")  # the summary again, and continue from it
        assert isinstance(app.screen, SummaryScreen)
        await pilot.press("c")
        assert "decide" in footer_keys(app) and "summary" not in footer_keys(app)
        await pilot.press("q")
    assert app.return_code == 0
    log = read_log(app.controller.log_path)
    assert [r["type"] for r in log.records if r["type"] in ("end", "resume")] == ["end", "resume", "end"]
    assert log.end["reason"] == "quit"


@pytest.mark.asyncio
async def test_a_summary_left_open_after_continue_quits_with_reason_quit(sessions):
    """The summary opens once however often it is asked for; quitting from a summary after the
    session went on (its budget raised, not yet used up) ends with reason quit, not completed —
    a key storm found a log whose end said completed after 15 of 18 episodes."""
    app = make_app(config(teacher="oracle", episodes=2), sessions_dir=sessions)
    async with app.run_test(size=(80, 24)) as pilot:
        for _ in range(6):
            await pilot.press("greater_than_sign")
        await pilot.press("space")
        await run_until(pilot, lambda: isinstance(app.screen, SummaryScreen))
        board = app.main_screen
        board.action_summary()  # asked for again while it is open: still one summary
        await pilot.pause()
        assert sum(isinstance(s, SummaryScreen) for s in app.screen_stack) == 1
        await pilot.press("c")  # continue: the budget goes up, the session is open again
        assert not app.controller.session.finished
        board._after_summary("quit")  # a late "quit" from a summary
    log = read_log(app.controller.log_path)
    assert log.end["reason"] == "quit"
    assert verify(log).ok
