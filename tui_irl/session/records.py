"""The session log's records, declared once: each line's fields, in the order they are written.

A log is JSON Lines: a ``header`` line, then ``step``, ``undo``, ``episode``, ``end`` and
``resume`` records (:data:`RECORDS`), each declared here as a :class:`~.shapes.Record` whose
fields are in the writer's order. The header's ``config`` is the session configuration's own
declaration (:class:`~tui_irl.session.config.SessionConfig`, :func:`config_shape`). The log
reader (:mod:`.log`) takes each record's fields, their JSON types, their order and which are
counts from here; :func:`log_schema` is the JSON Schema of a line of the log as this version
writes it (schema 3), published as ``docs/log-schema.json``.

Standard library only.
"""

from __future__ import annotations

import json
import re
import sys

from tui_irl.base import limits
from tui_irl.core.layout import MAX_SIDE
from tui_irl.session import config as _config
from tui_irl.session import shapes
from tui_irl.session.logline import HASH_DIGITS, SCHEMA, TOOL
from tui_irl.session.shapes import Exactly, Flag, ListOf, Maybe, Number, Record, Shape, Text, Whole

INT64 = 2**63 - 1
N_ACTIONS = 4
COUNT = Whole(0, INT64)
"""A count or an index of steps or episodes: the reader checks it is from 0 to 2**63-1."""
CELL = Whole(0, INT64)
"""A cell of the layout (``row * cols + col``): the reader checks it against the header's layout."""
ACTION = Whole(0, N_ACTIONS - 1)
"""An action: 0 up, 1 down, 2 left, 3 right."""
RATE = Number(0.0, 1.0)
FINITE = Number()
Q_ROW = ListOf(FINITE, least=N_ACTIONS, most=N_ACTIONS)
DECISIONS = ("accept", "reject")
OUTCOMES = ("goal", "hazard", "timeout")
END_REASONS = ("completed", "quit", "interrupted", "error", "disconnected")
SHA256 = Text(pattern=re.compile(r"[0-9a-f]{64}"), meaning="64 hexadecimal digits")
WHO = Text(pattern=re.compile(r"human|teacher:[a-z]+"), meaning="human or teacher:<name>")

STEP = Record({
    "type": Exactly("step"), "step": COUNT, "episode": COUNT, "t": COUNT, "state": CELL, "action": ACTION,
    "explored": Flag(), "epsilon": RATE, "decision": Text(choices=DECISIONS), "who": WHO, "feedback": Flag(),
    "human_reward": FINITE, "env_reward": FINITE, "reward": FINITE, "executed": Flag(), "next_state": CELL,
    "terminated": Flag(), "truncated": Flag(), "q": Q_ROW, "response_ms": Maybe(Number(0.0)),
}, closed=True, docs={
    "step": "the step's number in the session (undone steps are numbered again)",
    "t": "the step's number in its episode", "state": "the robot's cell before the step",
    "action": "the proposed action: 0 up, 1 down, 2 left, 3 right",
    "explored": "whether the proposal was exploratory (ε-greedy's random choice)",
    "epsilon": "ε in effect", "who": "who decided: human or teacher:<name>",
    "feedback": "whether the decider gave feedback (a teacher may stay silent)",
    "human_reward": "the human reward that entered the update (schema 2: the reward given)",
    "env_reward": "the environment's reward", "reward": "the reward the update used",
    "executed": "false only for a vetoed action", "q": "Q(state, ·) after the update",
    "response_ms": "the person's response time in milliseconds, null for a teacher",
})
UNDO = Record({"type": Exactly("undo"), "step": COUNT, "episode": COUNT, "t": COUNT}, closed=True,
              docs={"step": "the step undone (the last one)"})
EPISODE = Record({
    "type": Exactly("episode"), "episode": COUNT, "steps": COUNT, "env_reward": FINITE, "human_reward": FINITE,
    "outcome": Text(choices=OUTCOMES), "epsilon": RATE, "explored": RATE, "feedback": COUNT, "decisions": COUNT,
}, closed=True, docs={
    "steps": "executed steps", "env_reward": "total environment reward",
    "human_reward": "total human reward that entered the episode's updates", "epsilon": "ε during the episode",
    "explored": "share of the executed steps whose action was exploratory",
    "feedback": "decisions with feedback", "decisions": "all decisions, vetoed ones included",
})
END = Record({
    "type": Exactly("end"), "reason": Text(choices=END_REASONS), "steps": COUNT, "episodes": COUNT,
    "epsilon": RATE, "q": ListOf(Q_ROW),
}, closed=True, docs={"q": "the final Q-table, one row per cell of the layout"})
RESUME = Record({"type": Exactly("resume"), "episodes": COUNT}, closed=True,
                docs={"episodes": "the session's new budget of episodes (more than before)"})
RECORDS: dict[str, Record] = {"step": STEP, "undo": UNDO, "episode": EPISODE, "end": END, "resume": RESUME}
"""Every record after the header, by its ``type``."""

CELL_PAIR = ListOf(Whole(0, INT64), least=2, most=2)
LAYOUT = Record({"rows": Whole(1, MAX_SIDE), "cols": Whole(1, MAX_SIDE), "goal": CELL_PAIR,
                 "hazards": ListOf(CELL_PAIR), "shelves": ListOf(CELL_PAIR), "start": Maybe(CELL_PAIR)}, closed=True,
                docs={"start": "a fixed start cell [row, col], or null: random each episode"})
"""A configuration's ``layout`` (:meth:`tui_irl.core.layout.Layout.to_dict`)."""
PARENT = Record({"log": Text(), "step": COUNT, "frame": COUNT}, optional=("frame",), closed=True,
                docs={"log": "the log the session branched from", "step": "the steps kept from it"})
STUDY = Record({"name": Text(), "participant": Text(), "condition": Text(), "position": COUNT,
                "protocol_sha256": SHA256}, closed=True)
RATE_PAIR = ListOf(RATE, least=2, most=2)
TEACHER_MODEL = Record({
    "pooled": RATE_PAIR, "states": ListOf(ListOf(Maybe(RATE), least=2, most=2)), "decisions": Whole(1, INT64),
    "sources": ListOf(SHA256, least=1, most=100_000),
}, closed=True, docs={
    "pooled": "the accept rates of an optimal and of a non-optimal proposal over all states",
    "states": "one [optimal, non-optimal] pair per cell, each a rate or null for the pooled one",
    "decisions": "the person's decisions fitted", "sources": "the SHA-256 of each log fitted",
})
"""A fitted teacher's rates (schema 3, teacher ``model:PATH``)."""


def _setting_shape(f, s: _config.Setting) -> Shape:
    """A configuration field's shape, from its declaration."""
    shape: Shape
    if f.name == "layout":
        shape = LAYOUT
    elif f.name == "preset":
        shape = Text(choices=tuple(_config.PRESETS))
    elif s.choices is not None:
        shape = Text(choices=s.choices)
    elif isinstance(s.bounds, limits.Whole):
        shape = Whole(s.bounds.low, s.bounds.high)
    elif isinstance(s.bounds, limits.Number):
        shape = Number(s.bounds.low, s.bounds.high, s.bounds.low_open)
    else:
        shape = Text(pattern=re.compile(s.pattern)) if s.pattern else Text()
    return Maybe(shape) if s.nullable else shape


def config_shape() -> Record:
    """The header's ``config``: every field of the configuration's declaration, in its order."""
    declared = list(_config.declared())
    return Record({f.name: _setting_shape(f, s) for f, s in declared}, closed=True,
                  docs={f.name: s.help for f, s in declared})


def header_shape() -> Record:
    """The header line (schema 3): what it holds besides ``hash``."""
    return Record({
        "type": Exactly("header"), "schema": Whole(1, SCHEMA), "tool": Exactly(TOOL), "version": Text(),
        "created": Text(meaning="a UTC time (ISO 8601)"), "seed": _setting_shape(*_field("seed")),
        "config": config_shape(), "parent": Maybe(PARENT), "study": STUDY, "teacher_model": TEACHER_MODEL,
    }, optional=("study", "teacher_model"), closed=True, docs={
        "schema": "the log's schema: 3 this version's, 2 the older records, 1 without the hash chain",
        "seed": "the configuration's seed", "parent": "for a branched session, where it came from",
        "study": "for a study's session: the study, participant, condition and its position",
        "teacher_model": "for a model:PATH teacher: the fitted rates it decides by",
    })


def _field(name: str):
    return next((f, s) for f, s in _config.declared() if f.name == name)


def log_schema() -> dict:
    """The JSON Schema of one line of a session log as this version writes it."""
    hashed = {"hash": {"description": "the hash chain's digest (schemas 2 and 3)", "type": "string",
                       "pattern": f"^[0-9a-f]{{{HASH_DIGITS}}}$"}}
    defs = {}
    for name, record in {"header": header_shape(), **RECORDS}.items():
        body = record.schema()
        body["properties"].update(hashed)
        body["required"].append("hash")
        defs[name] = body
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"A line of a tui-irl session log (schema {SCHEMA})",
        "description": "A session log is JSON Lines: a header line, then step, undo, episode, end and resume "
                       "records, each with its fields in the order given here and the hash chain's digest last. "
                       "Generated from the declarations in tui_irl/session/config.py and records.py: "
                       "python -m tui_irl.session.records docs/log-schema.json",
        "oneOf": [{"$ref": f"#/$defs/{name}"} for name in defs],
        "$defs": defs,
    }


def schema_text() -> str:
    """:func:`log_schema` as the text of ``docs/log-schema.json``."""
    return json.dumps(log_schema(), indent=2, ensure_ascii=False) + "\n"


def write_schema(argv: list[str]) -> int:
    """``python -m tui_irl.session.records FILE``: write :func:`schema_text` to FILE; the exit status."""
    return shapes.write_schema(argv, "tui_irl.session.records", "the log's JSON Schema, e.g. docs/log-schema.json",
                               schema_text)


if __name__ == "__main__":
    sys.exit(write_schema(sys.argv[1:]))
