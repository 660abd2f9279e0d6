"""A protocol's errors name the line of the key at fault, in the table at fault, for every key."""

from __future__ import annotations

from pathlib import Path

import pytest

from tui_irl.session.protocol import (
    COMPLETION_KEYS,
    CONDITION_KEYS,
    QUESTION_KEYS,
    STUDY_KEYS,
    ProtocolError,
    load_protocol,
)
from tui_irl.session.toml_lines import key_lines

GOOD = {
    "study": {"name": '"demo"', "order": '"latin"', "instructions": '"Teach the robot."', "consent": '"Say yes."'},
    "condition": {
        "name": '"a"', "preset": '"fast"', "algo": '"q"', "episodes": "2", "max_steps": "20", "alpha": "0.5",
        "gamma": "0.9", "epsilon": "0.5", "epsilon_decay": "0.9", "epsilon_min": "0.01", "mode": '"replace"',
        "teacher": '"oracle"', "reward_size": "1.0", "goal_reward": "10.0", "hazard_reward": "-10.0",
        "step_reward": "0.0", "cell_size": "100", "layout": '"paper"', "size": '"5x6"', "goal": '"4,5"',
        "hazards": "[[1, 2], [3, 2]]", "shelves": '["0,3"]', "start": "[0, 0]",
    },
    "question": {"text": '"How well?"', "scale": "[1, 7]", "labels": '["low", "high"]'},
    "completion": {"url": '"https://example.org/done?cc=C1"', "code": '"C1"'},
}
"""A valid value (as TOML) of every key a protocol accepts; the same in every table."""

TABLES = [  # (header, the keys it holds, the kind of value it takes)
    ("[study]", [k for k in STUDY_KEYS if k not in ("practice", "completion")], "study"),
    ("[study.practice]", [k for k in CONDITION_KEYS if k != "name"], "condition"),
    ("[study.completion]", list(COMPLETION_KEYS), "completion"),
    ("[[conditions]]", list(CONDITION_KEYS), "condition"),
    ("[[conditions]]", list(CONDITION_KEYS), "condition"),
    ("[[questions]]", list(QUESTION_KEYS), "question"),
    ("[[questions]]", list(QUESTION_KEYS), "question"),
]
TARGETS = [(t, "practice") for t, (head, _, _) in enumerate(TABLES) if head == "[study]"]
TARGETS += [(t, key) for t, (_, keys, _) in enumerate(TABLES) for key in keys]
"""Every key of every table: each is given a bad value in turn (``practice`` as a value of [study])."""

BAD = ("[{}]", "nan", "1e400")
"""Values no key accepts: a list holding a table, not-a-number, a number too large for a float."""


def protocol(target: tuple[int, str], bad: str) -> tuple[str, int]:
    """A protocol holding every key in every table, ``bad`` as the target's value; and that line."""
    table, key = target
    lines, at, conditions = [], 0, 0
    for t, (head, keys, kind) in enumerate(TABLES):
        if key == "practice" and head == "[study.practice]":
            continue
        lines += ["", head]
        conditions += head == "[[conditions]]"
        for k in keys:
            value = f'"c{conditions}"' if (head, k) == ("[[conditions]]", "name") else GOOD[kind][k]
            if (t, k) == target:
                value, at = bad, len(lines) + 1
            lines.append(f"{k} = {value}")
        if key == "practice" and (t, "practice") == target:
            lines.append(f"practice = {bad}")
            at = len(lines)
    return "\n".join(lines) + "\n", at


def test_the_protocol_with_every_key_is_valid(tmp_path):
    text, _ = protocol((-1, ""), "")
    path = tmp_path / "p.toml"
    path.write_text(text)
    p = load_protocol(path)
    assert p.condition_names == ("c1", "c2") and len(p.questions) == 2 and p.practice is not None
    assert set(GOOD["condition"]) == set(CONDITION_KEYS) and set(GOOD["question"]) == set(QUESTION_KEYS)
    assert set(GOOD["study"]) | {"practice", "completion"} == set(STUDY_KEYS)
    assert set(GOOD["completion"]) == set(COMPLETION_KEYS) and p.completion is not None


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("target", TARGETS, ids=[f"{TABLES[t][0]}{t}.{k}" for t, k in TARGETS])
def test_a_bad_value_is_reported_at_its_own_line(tmp_path, target, bad):
    text, line = protocol(target, bad)
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(ProtocolError) as err:
        load_protocol(path)
    assert str(err.value).startswith(f"{path}:{line}: "), (text.splitlines()[line - 1], str(err.value))
    assert "\n" not in str(err.value)


BASE = """\
[study]
name = "demo"
instructions = "Teach the robot."

[[conditions]]
name = "a"
epsilon = 0.5
epsilon_min = 0.01

[[conditions]]
name = "b"
epsilon = 0.5
"""

FORMS = [
    # (the protocol, the line named, a part of the message)
    (BASE + "epsilon_decay = 0.0\n", 13, "epsilon_decay must be in (0, 1]"),
    (BASE + "epsilon_min = 2.0\n", 13, "epsilon_min must be in [0, 1]"),
    (BASE + '"epsilon_min" = 2.0\n', 13, "epsilon_min must be"),  # a quoted key
    (BASE + '"epsilon\\u005fmin" = 2.0\n', 13, "epsilon_min must be"),  # spelt with an escape
    (BASE.replace("name = \"a\"", "name = \"a\"\nhazards = [\n  [1, 1],\n  [9, 9],\n]"), 7, "hazard (9,9) is outside"),
    (BASE + 'hazards = [\n  [1, 1],  # [[conditions]]\n]\nepsilon_decay = 0.0\n', 16, "epsilon_decay"),
    (BASE.replace('instructions = "Teach the robot."',
                  'instructions = """\n[[conditions]]\nepsilon_decay = 2\n"""') + "epsilon_decay = 2\n", 16,
     "epsilon_decay"),  # a text that looks like a table, in a multi-line string
    (BASE.replace('name = "demo"', 'name = "demo"\npractice.episodes = 0'), 3, "episodes must be at least 1"),
    (BASE.replace('name = "demo"', 'name = "demo"\npractice = { preset = "fast", episodes = 0 }'), 3,
     "episodes must be at least 1"),
    (BASE.replace('name = "demo"', 'name = "demo"\npractice = {episodes = 1}') + "epsilon_decay = 0\n", 14,
     "epsilon_decay"),
    ('conditions = [\n  {name = "a"},\n  {name = "b", epsilon_min = 7},\n]\n\n[study]\nname = "demo"\n'
     'instructions = "x"\n', 3, "epsilon_min"),  # an array of inline tables
    (BASE + "size = 3\n", 13, "hazard (3,2) is outside the 3x3 grid"),  # the default hazards, off the new grid
    (BASE + 'layout = "paper"\ngoal = [1, 2]\n', 14, "is on the"),  # the goal moved onto a hazard
    (BASE + "shelves = [[0, 0]]\nhazards = [[0, 1]]\nstart = [0, 0]\n", 15, "start (0,0) is on the shelf"),
    (BASE + "hazards = [[0, 1]]\nshelves = [[0, 1]]\n", 14, "shelf (0,1) is on the hazard"),
    (BASE + "teacher = 3\nalgo = \"q\"\n", 13, "teacher must be a string"),
    (BASE + "mode = 3\n", 13, "mode must be text"),
    (BASE + "[conditions.extra]\nx = 1\n", 13, "conditions[1] has an unknown key 'extra'"),
    (BASE + "\n[[questions]]\ntext = \"ok\"\n\n[[questions]]\ntext = \"ok\"\nscale = [0, 1]\nlabels = [1, 2]\n",
     20, "questions[1].labels[0] must be a text that is not blank, not 1"),
]


@pytest.mark.parametrize(("text", "line", "message"), FORMS)
def test_the_line_is_the_keys_whatever_its_toml_form(tmp_path, text, line, message):
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(ProtocolError) as err:
        load_protocol(path)
    assert str(err.value).startswith(f"{path}:{line}: "), str(err.value)
    assert message in str(err.value)


def test_key_lines_places_tables_keys_and_elements():
    text = ('[study]\nname = "x"  # [x]\n\n[[conditions]]\nhazards = [\n  [1, 2],\n  "3,4",\n]\n'
            "[[conditions]]\n'lit.key' = 1\na.b = { c = [1, { d = 2 }] }\n")
    lines = key_lines(text)
    assert lines[("study",)] == 1 and lines[("study", "name")] == 2
    assert lines[("conditions", 0)] == 4 and lines[("conditions", 0, "hazards")] == 5
    assert lines[("conditions", 0, "hazards", 0)] == 6 and lines[("conditions", 0, "hazards", 1)] == 7
    assert lines[("conditions", 1)] == 9 and lines[("conditions", 1, "lit.key")] == 10
    assert lines[("conditions", 1, "a")] == lines[("conditions", 1, "a", "b", "c", 1, "d")] == 11


def test_the_example_protocol_loads(tmp_path):
    example = Path(__file__).resolve().parent.parent / "examples" / "q-vs-sarsa.toml"
    assert load_protocol(example).condition_names == ("iq", "isarsa")


def test_arrays_nested_too_deeply_are_a_one_line_error(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(BASE + "hazards = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(ProtocolError) as err:
        load_protocol(path)
    assert str(err.value) == f"{path}:1: not valid TOML (arrays or tables nested too deeply)"
