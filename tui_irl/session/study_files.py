"""The shapes of a study's two JSON files, declared once, and the check that names the field.

``study.json`` (:data:`REGISTRY`) and a participant's ``progress.json`` (:data:`PROGRESS`) are
declared here as nested shapes (:mod:`.shapes`, as the session log's records are): objects with
their fields, lists, whole numbers with bounds, texts with a pattern or a set of choices,
``null`` where a field may be empty. :func:`check` walks a parsed file along its shape and
raises :class:`ShapeError` for the first value that does not fit, naming it by its path in the
file (``sessions[1].status``) and saying what it must be. Rules that tie fields together (a
session that is done has a log, an answer lies on its question's scale) are part of the
declaration, as the ``rule`` of their object.

Fields a later version may add are let through; every field named here must be present, except
those an older version did not write (``labels`` of a question).
"""

from __future__ import annotations

import re

from tui_irl.base.limits import MAX_COUNT, MAX_SEED
from tui_irl.session.protocol_schema import NAME, ORDERS, SCALE_BOUNDS
from tui_irl.session.shapes import Exactly, Flag, ListOf, Maybe, Record, Shape, ShapeError, Text, Texts, Whole
from tui_irl.session.shapes import at as _at
from tui_irl.session.shapes import check as check
from tui_irl.session.shapes import show as _show

TODO, RUNNING, DONE = "todo", "running", "done"
STATUSES = (TODO, RUNNING, DONE)
MAX_QUERY = 20
"""The most parameters of a participant's address recorded (a recruiting platform adds three or four)."""
MAX_QUERY_NAME = 64
MAX_QUERY_VALUE = 1000
"""The longest name and value of a parameter of a participant's address, in characters."""
MAX_VISITS = 100
"""The most visits of a participant (with the parameters of their address) kept: the latest."""


# --- the declarations -----------------------------------------------------------------------------
FILE_NAME = Text(pattern=re.compile(r"(?!\.\.?$)[^/\\\x00]{1,255}"), meaning="a file name (no folder)")
SHA256 = Text(pattern=re.compile(r"[0-9a-f]{64}"), meaning="64 hexadecimal digits")
WHEN = Text(meaning="a time")
SCALE = Whole(SCALE_BOUNDS.low, SCALE_BOUNDS.high)  # the protocol's bounds of a question's scale


def _question_rule(q: dict, where: str) -> None:
    if q["low"] >= q["high"]:
        raise ShapeError(f"{_at(where, 'high')} must be above low ({q['low']}), not {_show(q['high'])}")


def _session_rule(entry: dict, where: str) -> None:
    if entry["status"] != TODO and entry["log"] is None:
        raise ShapeError(f"{_at(where, 'log')} must be a file name while status is {entry['status']}, not null")


def _progress_rule(data: dict, where: str) -> None:
    questions = data["questions"]
    for i, entry in enumerate(data["sessions"]):
        answers = entry["answers"]
        if not answers:
            continue
        at = _at(_at(_at(where, "sessions"), i), "answers")
        if len(answers) != len(questions):
            raise ShapeError(f"{at} must hold {len(questions)} answers (one per question), not {len(answers)}")
        for j, (q, a) in enumerate(zip(questions, answers, strict=True)):
            if a is not None and not q["low"] <= a <= q["high"]:
                raise ShapeError(f"{_at(at, j)} must be null or on its question's scale "
                                 f"{q['low']}-{q['high']}, not {_show(a)}")


QUESTION = Record({"text": Text(), "low": SCALE, "high": SCALE, "labels": ListOf(Text(), most=2)},
                  optional=("labels",), rule=_question_rule)
VISIT = Record({"at": WHEN, "query": Texts(MAX_QUERY, MAX_QUERY_NAME, MAX_QUERY_VALUE)})
"""A visit of a served participant: when, and the parameters of its address (``?STUDY_ID=…``)."""
INTERRUPTED = Record({"log": FILE_NAME, "reason": Text(), "at": WHEN})
SESSION = Record({
    "condition": Text(), "position": Whole(0, MAX_COUNT), "status": Text(choices=STATUSES),
    "log": Maybe(FILE_NAME), "seed": Maybe(Whole(0, MAX_SEED)), "started": Maybe(WHEN), "done": Maybe(WHEN),
    "interrupted": ListOf(INTERRUPTED), "answers": Maybe(ListOf(Maybe(SCALE))), "answers_hash": Maybe(Text()),
}, optional=("answers_hash",), rule=_session_rule)
PROGRESS_FORMAT = "tui-irl-study-participant"
PROGRESS = Record({
    "format": Exactly(PROGRESS_FORMAT), "version": Exactly(1), "study": Text(), "participant": NAME,
    "index": Whole(0, MAX_COUNT), "order_method": Text(choices=ORDERS), "order": ListOf(Text()),
    "protocol_sha256": SHA256, "simulated": Flag(), "consent": Maybe(WHEN), "created": WHEN, "updated": WHEN,
    "finished": Maybe(WHEN), "questions": ListOf(QUESTION), "sessions": ListOf(SESSION), "answers_hashed": Flag(),
    "visits": ListOf(VISIT, most=MAX_VISITS),
}, optional=("answers_hashed", "visits"), rule=_progress_rule)
"""A participant's ``progress.json``. ``answers_hash`` (each session's) and ``answers_hashed`` (the
file gives every answer a digest) are written since answer digests
(:func:`~tui_irl.session.study.answers_digest`); older files lack them."""

STUDY_FORMAT = "tui-irl-study"
REGISTRY = Record({
    "format": Exactly(STUDY_FORMAT), "version": Exactly(1), "name": Text(), "protocol": Text(),
    "protocol_sha256": SHA256, "order": Text(choices=ORDERS), "conditions": ListOf(Text()),
    "history": ListOf(Record({"protocol_sha256": SHA256, "until": WHEN})), "participants": ListOf(NAME),
})
"""A study's ``study.json``: its protocol and its participants in order of arrival."""

SHAPES: dict[str, Shape] = {PROGRESS_FORMAT: PROGRESS, STUDY_FORMAT: REGISTRY}
"""Each study file's shape, by the ``format`` it names."""
