"""The participant's flow in the app under Pilot: consent, instructions, practice, conditions with
breaks, questionnaire keys, thank-you; and what it records."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tui_irl.app.study import (
    BreakScreen,
    ConsentScreen,
    InstructionsScreen,
    LeaveDialog,
    QuestionnaireScreen,
    StudyApp,
    StudyTrainScreen,
    ThankYouScreen,
    reflow,
    resume_command,
)
from tui_irl.session import read_log
from tui_irl.session.study import Study, load_protocol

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


def page_words(app) -> str:
    """The screen's text as one line: the box's borders gone, every run of spaces one space."""
    return " ".join(screen_text(app).replace("│", " ").split())


async def finish_session(pilot, app) -> None:
    """Accept every proposal until the session's screen is gone."""
    screen = app.screen
    assert isinstance(screen, StudyTrainScreen)
    while app.screen is screen:
        await pilot.press("a")
        await pilot.pause()


async def into_the_first_session(pilot, app) -> None:
    """From the consent (if asked) or the instructions to the first session's training screen."""
    await run_until(pilot, lambda: isinstance(app.screen, (ConsentScreen, InstructionsScreen)))
    if isinstance(app.screen, ConsentScreen):
        await pilot.press("y")
    await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen))
    await pilot.press("enter")
    await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
    await pilot.press("enter")
    await run_until(pilot, lambda: isinstance(app.screen, StudyTrainScreen))


async def through_the_first_condition(pilot, app) -> None:
    """From the instructions to the questionnaire after the first condition."""
    await into_the_first_session(pilot, app)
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
        await run_until(pilot, lambda: isinstance(app.screen, LeaveDialog))
        await pilot.press("y")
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

    monkeypatch.setattr("tui_irl.app.controller.open_log", refuse)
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


# --- leaving asks first -----------------------------------------------------------------------------
def leave_dialogs(app) -> int:
    return sum(isinstance(s, LeaveDialog) for s in app.screen_stack)


@pytest.mark.asyncio
async def test_q_in_a_condition_asks_first_and_only_y_leaves(tmp_path):
    app, person = make_app(tmp_path, consent=False, practice=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await into_the_first_session(pilot, app)
        train = app.screen
        await pilot.press("a", "q")
        await run_until(pilot, lambda: isinstance(app.screen, LeaveDialog))
        text = screen_text(app)
        assert "Leave the study?  y / n" in text
        assert "y leave the study" in text and "n stay" in text  # the footer
        assert resume_command(person) in app.screen.comeback and "--participant p01" in text
        assert "start again from its first episode" in text
        await pilot.press("n")  # stays
        await run_until(pilot, lambda: app.screen is train)
        await pilot.press("a")
        assert train.controller.session.step_count == 2  # the session goes on
        await pilot.press("q", "q")  # a slip typed twice: still one question, still there
        await run_until(pilot, lambda: isinstance(app.screen, LeaveDialog))
        await pilot.pause()
        assert leave_dialogs(app) == 1 and app.is_running
        await pilot.press("escape")  # stays too
        await run_until(pilot, lambda: app.screen is train)
        await pilot.press("ctrl+c")  # asks as q does
        await run_until(pilot, lambda: isinstance(app.screen, LeaveDialog))
        await pilot.press("y")
        await run_until(pilot, lambda: not app.is_running)
    app.settle()
    person.close()
    first = person.sessions[0]
    assert first["status"] == "todo" and [g["reason"] for g in first["interrupted"]] == ["quit"]
    steps = read_log(person.folder / first["interrupted"][0]["log"]).steps
    assert [s["decision"] for s in steps] == ["accept", "accept"]


@pytest.mark.asyncio
@pytest.mark.parametrize("where", [InstructionsScreen, BreakScreen, QuestionnaireScreen])
async def test_q_on_a_page_of_the_study_asks_first(tmp_path, where):
    app, person = make_app(tmp_path, consent=False, practice=False)
    async with app.run_test(size=(80, 24)) as pilot:
        if where is QuestionnaireScreen:
            await through_the_first_condition(pilot, app)
        else:
            await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen))
            if where is BreakScreen:
                await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(app.screen, where))
        page = app.screen
        await pilot.press("q")
        await run_until(pilot, lambda: isinstance(app.screen, LeaveDialog))
        assert "The study goes on where it stopped." in screen_text(app)
        await pilot.press("n")
        await run_until(pilot, lambda: app.screen is page)
        await pilot.press("q")
        await run_until(pilot, lambda: isinstance(app.screen, LeaveDialog))
        await pilot.press("y")
        await run_until(pilot, lambda: not app.is_running)
    app.settle()
    person.close()
    assert person.started and not person.finished


@pytest.mark.parametrize(("protocol", "studies", "command"), [
    ("pilot.toml", "studies", "tui-irl study run pilot.toml --participant p01"),
    ("my study/pilot's.toml", "/data/studies", "tui-irl study run 'my study/pilot'\"'\"'s.toml' --participant p01 "
                                               "--studies-dir /data/studies"),
    ("a\x1b[2Jb\n.toml", "s\u202et", "tui-irl study run $'a\\x1b[2Jb\\n.toml' --participant p01 "
                                     "--studies-dir $'s\\u202et'"),
    ("back\\slash\x07'.toml", "studies", "tui-irl study run $'back\\\\slash\\x07\\'.toml' --participant p01"),
])
def test_the_way_back_is_the_command_quoted_for_a_shell_with_controls_escaped(protocol, studies, command):
    from types import SimpleNamespace

    study = SimpleNamespace(protocol=SimpleNamespace(path=Path(protocol)), folder=Path(studies) / "pilot")
    assert resume_command(SimpleNamespace(study=study, id="p01")) == command


def test_the_way_back_runs_in_bash_with_the_arguments_given(tmp_path):
    import shutil
    import subprocess
    from types import SimpleNamespace

    bash = shutil.which("bash")
    assert bash
    protocol, studies = "x \x1b]0;t\x07 'q'\\.toml", "dir\u202eé"
    study = SimpleNamespace(protocol=SimpleNamespace(path=Path(protocol)), folder=Path(studies) / "pilot")
    line = resume_command(SimpleNamespace(study=study, id="p01"))
    assert "\x1b" not in line and "\u202e" not in line
    words = subprocess.run([bash, "-c", f"printf '%s\\0' {line}"], capture_output=True, check=True).stdout
    assert words.decode().split("\0")[:-1] == ["tui-irl", "study", "run", protocol, "--participant", "p01",
                                                "--studies-dir", studies]


# --- instructions and consent in Markdown -----------------------------------------------------------
MARKDOWN = """# How it works

A robot learns to reach the **goal**, with `a` to accept. A line
broken in the source. [red]x[/] and \x1b[2J stay text; so does <b>html</b>.

- [a link](https://example.com/x)
- second item
"""


def text_protocol(tmp_path, suffix: str, text: str) -> Path:
    (tmp_path / f"instructions{suffix}").write_text(text)
    path = protocol_file(tmp_path, consent=False, practice=False)
    path.write_text(path.read_text().replace('"Teach the robot [bold]to reach G[/]."', f'"instructions{suffix}"'))
    return path


@pytest.mark.asyncio
async def test_md_instructions_are_rendered_as_markdown_safely_and_links_open_nothing(tmp_path, monkeypatch):
    from textual.widgets import Markdown

    opened = []
    monkeypatch.setattr(StudyApp, "open_url", lambda self, url, **kw: opened.append(url))
    study = Study(load_protocol(text_protocol(tmp_path, ".md", MARKDOWN)), tmp_path / "studies")
    app = StudyApp(study.participant("p01"), lambda entry: 3)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen) and "second" in screen_text(app))
        text = screen_text(app)
        assert "How it works" in text and "# How" not in text
        assert "reach the goal, with a to accept. A line broken in the source." in page_words(app)
        assert "**" not in text and "`" not in text
        assert "[red]x[/] and \\x1b[2J stay text; so does <b>html</b>." in page_words(app) and "\x1b" not in text
        assert "• a link" in text and "https://example.com" not in text
        link = next(p for p in app.screen.query("MarkdownBlock") if "a link" in str(p.content))
        await pilot.click(link, offset=(1, 0))  # the link's first letter
        await pilot.pause()
        assert opened == [] and isinstance(app.screen, InstructionsScreen)
        assert app.screen.query_one(Markdown)
        assert "⏎ start" in text and "q leave" in text  # the footer's keys
    app.person.close()


@pytest.mark.asyncio
async def test_txt_instructions_stay_text(tmp_path):
    study = Study(load_protocol(text_protocol(tmp_path, ".txt", MARKDOWN)), tmp_path / "studies")
    app = StudyApp(study.participant("p01"), lambda entry: 3)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen))
        text = screen_text(app)
        assert "# How it works" in text and "**goal**" in text and "`a`" in text
    app.person.close()


@pytest.mark.asyncio
async def test_a_long_text_scrolls_and_its_keys_stay_in_sight(tmp_path):
    long = "\n\n".join(f"Paragraph {i}: " + "words " * 30 for i in range(15)) + "\n\nThe last line."
    study = Study(load_protocol(text_protocol(tmp_path, ".md", long)), tmp_path / "studies")
    app = StudyApp(study.participant("p01"), lambda entry: 3)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen)
                        and "↑↓ scroll" in screen_text(app))
        text = screen_text(app)
        assert "Paragraph 0" in text and "The last line." not in text
        assert "enter start · q leave" in text and "⏎ start" in text
        await pilot.press("end")
        await run_until(pilot, lambda: "The last line." in screen_text(app))
        text = screen_text(app)
        assert "Paragraph 0" not in text and "enter start · q leave" in text and "⏎ start" in text
        await pilot.press("enter")  # the keys still go on
        await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
        assert "scroll" not in screen_text(app)  # a text that fits has nothing to scroll
    app.person.close()


# --- the questionnaire: back to an answer ----------------------------------------------------------
@pytest.mark.asyncio
async def test_back_in_the_questionnaire_shows_the_earlier_answer_to_keep_or_change(tmp_path):
    app, person = make_app(tmp_path, consent=False, practice=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await through_the_first_condition(pilot, app)
        screen = app.screen
        assert "Your answer" not in screen_text(app) and "keep" not in screen_text(app)
        await pilot.press("enter")  # nothing to keep yet: nothing happens
        assert screen.answers == []
        await pilot.press("3", "backspace")
        text = screen_text(app)
        assert "question 1 of 2" in text
        assert "Your answer: 3 (key 3) · enter or 3 keeps it, others change it" in text  # on one line
        assert "1  2   3   4" in text  # the earlier answer marked on the scale
        marked = screen.get_component_rich_style("questionnaire--earlier")
        assert marked.reverse and marked.bold
        assert "⏎ keep the answer" in text  # the footer
        await pilot.press("enter")  # kept
        assert screen.answers == [3] and "question 2 of 2" in screen_text(app)
        assert "Your answer" not in screen_text(app)  # the second was never answered
        await pilot.press("backspace")
        assert "Your answer: 3 (key 3)" in screen_text(app)
        await pilot.press("5")  # changed
        assert screen.answers == [5]
        await pilot.press("2", )
        await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
        await pilot.press("q")
        await run_until(pilot, lambda: isinstance(app.screen, LeaveDialog))
        await pilot.press("y")
    app.settle()
    person.close()
    assert person.sessions[0]["answers"] == [5, 2]


def test_a_crash_inside_a_study_says_so_and_sets_the_condition_aside_as_an_error(tmp_path, monkeypatch, capsys):
    """An exception in a condition ends the study with one line and status 1, never quietly as a quit."""
    from textual.app import App

    from tui_irl.app import study as study_ui

    protocol = load_protocol(protocol_file(tmp_path, consent=False, practice=False))
    person = Study(protocol, tmp_path / "studies").participant("p01")

    def fail(self, decision):
        raise RuntimeError("planted fault")

    async def keys(pilot):
        app = pilot.app
        await run_until(pilot, lambda: isinstance(app.screen, InstructionsScreen))
        await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
        await pilot.press("enter")
        await run_until(pilot, lambda: isinstance(app.screen, StudyTrainScreen))
        await pilot.press("a")

    monkeypatch.setattr(StudyTrainScreen, "action_decide", fail)
    monkeypatch.setattr(study_ui.StudyApp, "run", lambda self: App.run(self, headless=True, size=(80, 24),
                                                                        auto_pilot=keys))
    status = study_ui.run_study_app(person, lambda entry: 7)
    out, err = capsys.readouterr()
    assert status == 1
    lines = [line for line in err.splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith("tui-irl: error: the app crashed (RuntimeError: planted fault)")
    assert "to go on later" not in out  # a crash is not a participant's leaving
    person.close()
    first = person.sessions[0]
    assert first["status"] == "todo" and [g["reason"] for g in first["interrupted"]] == ["error"]
    assert read_log(person.folder / first["interrupted"][0]["log"]).end["reason"] == "error"
