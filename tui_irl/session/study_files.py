"""The shapes of a study's two JSON files, declared once, and the check that names the field.

``study.json`` (:data:`REGISTRY`) and a participant's ``progress.json`` (:data:`PROGRESS`) are
declared here as nested shapes: objects with their fields, lists, whole numbers with bounds,
texts with a pattern or a set of choices, ``null`` where a field may be empty. :func:`check`
walks a parsed file along its shape and raises :class:`ShapeError` for the first value that
does not fit, naming it by its path in the file (``sessions[1].status``) and saying what it
must be. Rules that tie fields together (a session that is done has a log, an answer lies on
its question's scale) are part of the declaration, as the ``rule`` of their object.

Fields a later version may add are let through; every field named here must be present, except
those an older version did not write (``labels`` of a question).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

from tui_irl.limits import MAX_COUNT, MAX_SEED
from tui_irl.session.protocol import NAME_RE, ORDERS

TODO, RUNNING, DONE = "todo", "running", "done"
STATUSES = (TODO, RUNNING, DONE)
MAX_ITEMS = 100_000
"""The most items of any list in a study file (participants, sessions, interrupted logs)."""
MAX_QUERY = 20
"""The most parameters of a participant's address recorded (a recruiting platform adds three or four)."""
MAX_QUERY_NAME = 64
MAX_QUERY_VALUE = 1000
"""The longest name and value of a parameter of a participant's address, in characters."""
MAX_VISITS = 100
"""The most visits of a participant (with the parameters of their address) kept: the latest."""


class ShapeError(ValueError):
    """A value that does not fit its declared shape; the message names its field."""


def _show(value: object) -> str:
    """A value as the message shows it (JSON's words for what Python reads as nan and inf)."""
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("-" if value < 0 else "") + "Infinity"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"a list of {len(value):,} items"
    text = "null" if value is None else "true" if value is True else "false" if value is False else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _at(where: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if where else key


def _wrong(where: str, want: str, value: object) -> ShapeError:
    return ShapeError(f"{where or 'the file'} must be {want}, not {_show(value)}")


class Shape:
    """What a value must be: :meth:`check` raises :class:`ShapeError` if it is not."""

    want = "a value"

    def check(self, value: object, where: str) -> None:
        raise NotImplementedError


@dataclass(frozen=True)
class Whole(Shape):
    """A whole number from ``low`` to ``high`` (not true or false, not 2.0)."""

    low: int
    high: int

    @property
    def want(self) -> str:
        high = "2**63-1" if self.high == MAX_SEED else f"{self.high:,}"
        return f"a whole number from {self.low} to {high}"

    def check(self, value: object, where: str) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or not self.low <= value <= self.high:
            raise _wrong(where, self.want, value)


@dataclass(frozen=True)
class Text(Shape):
    """A text: any (not empty), one of ``choices``, or one that matches ``pattern`` (told as ``meaning``)."""

    choices: tuple[str, ...] = ()
    pattern: re.Pattern | None = None
    meaning: str = "a text"

    @property
    def want(self) -> str:
        return "one of " + ", ".join(self.choices) if self.choices else self.meaning

    def check(self, value: object, where: str) -> None:
        if (not isinstance(value, str) or not value or (self.choices and value not in self.choices)
                or (self.pattern is not None and not self.pattern.fullmatch(value))):
            raise _wrong(where, self.want, value)


@dataclass(frozen=True)
class Flag(Shape):
    """true or false."""

    want = "true or false"

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, bool):
            raise _wrong(where, self.want, value)


@dataclass(frozen=True)
class Exactly(Shape):
    """One value and no other (a format's name, its version)."""

    value: object

    @property
    def want(self) -> str:
        return _show(self.value)

    def check(self, value: object, where: str) -> None:
        if value != self.value or type(value) is not type(self.value):
            raise _wrong(where, self.want, value)


@dataclass(frozen=True)
class Maybe(Shape):
    """``null`` or the ``inner`` shape."""

    inner: Shape

    @property
    def want(self) -> str:
        return f"null or {self.inner.want}"

    def check(self, value: object, where: str) -> None:
        if value is None:
            return
        container = {ListOf: list, Record: dict}.get(type(self.inner))
        if container is not None and isinstance(value, container):
            self.inner.check(value, where)  # the right kind: the message names the item inside that is wrong
            return
        try:
            self.inner.check(value, where)
        except ShapeError:
            raise _wrong(where, self.want, value) from None


@dataclass(frozen=True)
class ListOf(Shape):
    """A list of at most ``most`` items of the ``item`` shape."""

    item: Shape
    most: int = MAX_ITEMS

    @property
    def want(self) -> str:
        return f"a list of at most {self.most:,} items"

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, list) or len(value) > self.most:
            raise _wrong(where, self.want, value)
        for i, item in enumerate(value):
            self.item.check(item, _at(where, i))


@dataclass(frozen=True)
class Texts(Shape):
    """An object of texts by name: at most ``most``, names of 1 to ``name_most`` characters each.

    Each value is a text of at most ``value_most`` characters.
    """

    most: int
    name_most: int
    value_most: int

    @property
    def want(self) -> str:
        return f"an object of at most {self.most} texts"

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, dict) or len(value) > self.most:
            raise _wrong(where, self.want, value)
        for name, text in value.items():
            if not 1 <= len(name) <= self.name_most:
                raise ShapeError(f"{where} must have names of 1 to {self.name_most} characters, not {_show(name)}")
            if not isinstance(text, str) or len(text) > self.value_most:
                raise _wrong(_at(where, name), f"a text of at most {self.value_most:,} characters", text)


@dataclass(frozen=True)
class Record(Shape):
    """An object with ``fields`` (all present unless ``optional``); ``rule`` checks them together."""

    fields: dict[str, Shape]
    optional: tuple[str, ...] = ()
    rule: Callable[[dict, str], None] | None = field(default=None, compare=False)

    want = "an object"

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, dict):
            raise _wrong(where, self.want, value)
        for key, shape in self.fields.items():
            if key not in value:
                if key in self.optional:
                    continue
                raise ShapeError(f"{_at(where, key)} is missing")
            shape.check(value[key], _at(where, key))
        if self.rule is not None:
            self.rule(value, where)


def check(data: object, shape: Shape) -> None:
    """Check a parsed file against its shape.

    Raises:
        ShapeError: naming the first field that does not fit and what it must be.
    """
    shape.check(data, "")


# --- the declarations -----------------------------------------------------------------------------
NAME = Text(pattern=NAME_RE, meaning="a name of 1-64 letters, digits, '.', '_' or '-'")
FILE_NAME = Text(pattern=re.compile(r"(?!\.\.?$)[^/\\\x00]{1,255}"), meaning="a file name (no folder)")
SHA256 = Text(pattern=re.compile(r"[0-9a-f]{64}"), meaning="64 hexadecimal digits")
WHEN = Text(meaning="a time")
SCALE = Whole(0, 9)  # the protocol's bounds of a question's scale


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
