"""The example protocol's words against what the app shows: the glyphs its instructions name are
the ones the board draws, with that meaning; the keys do what they say; the sessions, the practice
and the questions are as many as the instructions say."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from test_study_app import into_the_first_session

from tui_irl.app.study import StudyApp
from tui_irl.session.study import Study, load_protocol

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "q-vs-sarsa.toml"
NUMBERS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9,
           "ten": 10}


def number(word: str, text: str) -> int:
    """The number the text gives before ``word`` ("two sessions": 2); fails if there is none."""
    found = re.findall(rf"\b({'|'.join(NUMBERS)})\s+(?:short\s+)?{word}\b", text)
    assert len(found) == 1, f"the instructions should say how many {word}, once: {found}"
    return NUMBERS[found[0]]


def test_the_example_says_how_many_sessions_practice_episodes_and_questions_there_are():
    protocol = load_protocol(EXAMPLE)
    text = " ".join(protocol.instructions.split()).replace("*", "")
    assert protocol.practice is not None and "practice" in text
    assert number("episodes", text) == protocol.practice.values["episodes"]
    assert number("sessions", text) == len(protocol.conditions)
    assert number("questions", text) == len(protocol.questions)
    assert {"instructions", "consent"} <= protocol.markdown


def legend_meanings(line: str) -> dict[str, str]:
    """The board's legend ("● robot  G goal  H hazard …") as glyph → its first word."""
    return {glyph: meaning for glyph, meaning in re.findall(r"(\S+) (\w+)", line)}


@pytest.mark.asyncio
async def test_every_glyph_and_key_the_example_names_is_the_boards(tmp_path):
    for f in EXAMPLE.parent.glob("q-vs-sarsa*"):
        shutil.copy(f, tmp_path)
    protocol = load_protocol(tmp_path / EXAMPLE.name)
    # "the hazards `H`", "the goal G": a capital or a symbol standing alone after its word
    named = re.findall(r"(\w+) `?([A-Z]|[^\x00-\x7f])`?(?!\w)", protocol.instructions)
    assert named, "the instructions name no glyph of the board"
    keys = {}  # "- **a** or **enter**: accept the move" → a, enter: accept
    for item, meaning in re.findall(r"^- (.*?): (\w+)", protocol.instructions, re.M):
        keys.update({key: meaning for key in re.findall(r"\*\*(\w+)\*\*", item)})
    assert set(keys) == {"a", "enter", "r"}, keys
    app = StudyApp(Study(protocol, tmp_path / "studies").participant("p01"), lambda entry: 3)
    async with app.run_test(size=(100, 30)) as pilot:
        await into_the_first_session(pilot, app)
        screen = app.screen
        for key, meaning in keys.items():
            assert f"decide('{meaning}')" == screen.active_bindings[key].binding.action
        await pilot.press("a")  # after the first decision the line above the status is the legend
        await pilot.pause()
        lines = [strip.text for strip in screen._compositor.render_strips()]
        legend = next(line for line in lines if "robot" in line and "goal" in line)
        grid = screen.query_one("#grid").region
        board = "\n".join(line[grid.x:grid.right] for line in lines[grid.y:grid.bottom])
    app.settle()
    app.person.close()
    meanings = legend_meanings(legend)
    for word, glyph in named:
        assert meanings.get(glyph) == word.removesuffix("s"), (
            f"the instructions call `{glyph}` {word!r}; the board's legend: {legend.strip()!r}")
        assert glyph in board, f"the board does not draw {glyph!r}:\n{board}"
