"""The participant's flow in the app under Pilot: consent, instructions, practice, conditions with
breaks, questionnaire keys, thank-you; and what it records."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tui_irl.session import read_log
from tui_irl.session.study import Study, load_protocol
from tui_irl.ui.study import (
    BreakScreen,
    ConsentScreen,
    InstructionsScreen,
    QuestionnaireScreen,
    StudyApp,
    StudyTrainScreen,
    ThankYouScreen,
    reflow,
)

from conftest import run_until


def protocol_file(folder: Path, *, consent: bool = True, practice: bool = True) -> Path:
    text = textwrap.dedent("""
        [study]
        name = "pilot"
        order = "latin"
        instructions = "Teach the robot [bold]to reach G[/]."
        {consent}
        {practice}
        [[conditions]]
        name = "iq"
        preset = "fast"
        episodes = 2
        max_steps = 6
        teacher = "oracle"
        [[conditions]]
        name = "isarsa"
        preset = "fast"
        algo = "sarsa"
        episodes = 2
        max_steps = 6
        teacher = "oracle"
        [[questions]]
        text = "How well did it learn?"
        scale = [1, 7]
        [[questions]]
        text = "How hard was it?"
        scale = [1, 5]
    """).format(consent='consent = "I agree to [red]be recorded[/]."' if consent else "",
                practice="[study.practice]\npreset = \"fast\"\nepisodes = 1\nmax_steps = 4" if practice else "")
    path = folder / "pilot.toml"
    path.write_text(text)
    return path


def screen_text(app) -> str:
    return "\n".join(strip.text for strip in app.screen._compositor.render_strips())


async def finish_session(pilot, app) -> None:
    """Accept every proposal until the session's screen is gone."""
    screen = app.screen
    assert isinstance(screen, StudyTrainScreen)
    while app.screen is screen:
        await pilot.press("a")
        await pilot.pause()


async def through_the_first_condition(pilot, app) -> None:
    """From the instructions to the questionnaire after the first condition."""
    await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen))
    await pilot.press("enter")
    await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
    await pilot.press("enter")
    await finish_session(pilot, app)
    await run_until(pilot, lambda: isinstance(app.screen, QuestionnaireScreen))


def make_app(tmp_path, **kw):
    protocol = load_protocol(protocol_file(tmp_path, **kw))
    study = Study(protocol, tmp_path / "studies")
    person = study.participant("p01")
    seeds = iter(range(100, 200))
    return StudyApp(person, lambda entry: next(seeds)), person


@pytest.mark.asyncio
async def test_the_whole_flow_records_every_condition_and_the_answers(tmp_path):
    app, person = make_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(app.screen, ConsentScreen))
        assert "I agree to [red]be recorded[/]." in screen_text(app)  # shown as text, not markup
        assert not person.folder.exists()  # nothing is recorded before consent
        await pilot.press("y")
        await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen))
        assert "Teach the robot [bold]to reach G[/]." in screen_text(app)
        await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
        assert "Practice" in screen_text(app)
        await pilot.press("enter")
        await finish_session(pilot, app)
        for position in (1, 2):
            await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
            assert f"Condition {position} of 2" in screen_text(app)
            await pilot.press("enter")
            await finish_session(pilot, app)
            await run_until(pilot, lambda: isinstance(app.screen, QuestionnaireScreen))
            assert "question 1 of 2" in screen_text(app) and "How well did it learn?" in screen_text(app)
            await pilot.press("9")  # off the scale: ignored
            assert app.screen.answers == []
            await pilot.press("3", "backspace", "6")  # back, and a new answer
            assert "question 2 of 2" in screen_text(app)
            await pilot.press("6")  # off the 1-5 scale of the second question
            assert app.screen.answers == [6]
            await pilot.press(str(position + 2))
        await run_until(pilot, lambda: isinstance(app.screen, ThankYouScreen))
        assert "Thank you" in screen_text(app)
        await pilot.press("enter")
    app.settle()
    assert person.finished
    entries = person.sessions
    assert [e["condition"] for e in entries] == ["practice", *person.order]
    assert [e["answers"] for e in entries] == [[], [6, 3], [6, 4]]
    for e in entries:
        log = read_log(person.folder / e["log"])
        assert log.study == {"name": "pilot", "participant": "p01", "condition": e["condition"],
                             "position": e["position"], "protocol_sha256": person.study.protocol.sha256}
        assert log.end["reason"] == "completed"
        assert {s["who"] for s in log.steps} == {"human"}


@pytest.mark.asyncio
async def test_declining_consent_records_nothing(tmp_path):
    app, person = make_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(app.screen, ConsentScreen))
        await pilot.press("n")
    app.settle()
    assert not person.folder.exists() and not person.started


@pytest.mark.asyncio
async def test_quitting_mid_condition_sets_it_aside_and_the_next_run_resumes_there(tmp_path):
    app, person = make_app(tmp_path, consent=False, practice=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await through_the_first_condition(pilot, app)
        await pilot.press("4", "4")
        await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
        await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(app.screen, StudyTrainScreen))
        await pilot.press("a", "q")
    app.settle()
    person.close()
    second = person.sessions[1]
    assert second["status"] == "todo" and [g["reason"] for g in second["interrupted"]] == ["quit"]
    kept = person.folder / second["interrupted"][0]["log"]
    assert read_log(kept).end["reason"] == "quit"  # the log is kept

    study = Study(load_protocol(tmp_path / "pilot.toml"), tmp_path / "studies")
    again = StudyApp(study.participant("p01"), lambda entry: 7)
    async with again.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(again.screen, InstructionsScreen))
        await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(again.screen, BreakScreen))
        text = screen_text(again)
        assert "Condition 2 of 2" in text and "Welcome back" in text
        await pilot.press("enter")
        await finish_session(pilot, again)
        await run_until(pilot, lambda: isinstance(again.screen, QuestionnaireScreen))
        await pilot.press("5", "5")
        await run_until(pilot, lambda: isinstance(again.screen, ThankYouScreen))
    again.settle()
    assert again.person.finished
    assert again.person.sessions[1]["status"] == "done" and kept.exists()


def test_pages_reflow_markdown_paragraphs_but_keep_lists_and_indented_lines():
    text = "A robot learns\nfrom you.\n\n  a   accept\n  r   reject\n\n- one\n- two\n"
    assert reflow(text) == "A robot learns from you.\n\n  a   accept\n  r   reject\n\n- one\n- two"


@pytest.mark.asyncio
async def test_a_log_that_cannot_be_made_ends_the_app_with_the_reason(tmp_path, monkeypatch):
    from tui_irl.session.writer import LogWriteError

    def refuse(*args, **kw):
        raise LogWriteError("cannot create session log x.jsonl: the disk is full")

    monkeypatch.setattr("tui_irl.ui.controller.open_log", refuse)
    app, person = make_app(tmp_path, consent=False, practice=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen))
        await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
        await pilot.press("enter")
        await run_until(pilot, lambda: app.exit_status == 2)
    app.settle()
    assert app.exit_status == 2 and "the disk is full" in app.failure
    assert person.sessions[0]["status"] == "todo" and person.sessions[0]["log"] is None  # nothing half-recorded


@pytest.mark.asyncio
async def test_protocol_texts_are_shown_as_text_with_controls_escaped(tmp_path):
    path = protocol_file(tmp_path, practice=False)
    path.write_text(path.read_text().replace("I agree to [red]be recorded[/].", "I agree [red]x\\u001b[2J.")
                    .replace("How well did it learn?", "How well [red]x\\u001b[2J?"))
    protocol = load_protocol(path)
    app = StudyApp(Study(protocol, tmp_path / "studies").participant("p01"), lambda entry: 3)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(app.screen, ConsentScreen))
        text = screen_text(app)
        assert "I agree [red]x\\x1b[2J." in text and "\x1b" not in text
        await pilot.press("y")
        await through_the_first_condition(pilot, app)
        text = screen_text(app)
        assert "How well [red]x\\x1b[2J?" in text and "\x1b" not in text
        await pilot.press("q")
    app.settle()
    app.person.close()
