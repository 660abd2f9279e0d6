"""A study's protocol: a TOML file read, validated and turned into session configurations.

::

    [study]
    name = "q-vs-sarsa"
    order = "latin"            # fixed | latin | random (seeded by the participant id)
    instructions = "instructions.md"   # text, or a path to a .md/.txt file
    consent = "consent.md"     # optional: shown first; nothing is recorded until accepted
    [study.completion]         # optional: on the thank-you page, for a recruiting platform
    url = "https://app.prolific.com/submissions/complete?cc=C1234"   # http(s); the page links to it
    code = "C1234"             # shown for the participant to copy
    [study.practice]           # optional: kept but not analysed
    preset = "fast"
    episodes = 3
    [[conditions]]
    name = "iq"
    preset = "paper-q"         # and any train option: algo, mode, teacher, episodes, layout, ...
    [[questions]]              # optional: asked after each condition
    text = "How well did the robot learn what you wanted?"
    scale = [1, 7]
    labels = ["not at all", "completely"]   # optional: the ends of the scale

The tables, their keys, what each value must be and the defaults are declared once in
:mod:`tui_irl.session.protocol_schema` (which also makes the protocol's JSON Schema); a
condition's values are checked by the session configuration. Every mistake is a
:class:`ProtocolError` whose message starts with ``file:line:`` (the line of the key at fault, or
of its table) and names the value by its path (``questions[1].scale``). Paths inside the
protocol (instructions, consent, layout files) are relative to the protocol file. The
protocol's hash (:attr:`Protocol.sha256`) covers the file and the text files it names, so
changing any of them is detected.

Orders: :func:`condition_order` gives a participant's order — ``fixed`` as written; ``latin``
a row of the balanced Latin square (:func:`balanced_latin_square`) chosen by the participant's
index (order of arrival); ``random`` a permutation seeded by the participant id.
"""

from __future__ import annotations

import hashlib
import re
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from tui_irl.base.errors import UserError
from tui_irl.core.layout import Layout, LayoutError, load_layout, parse_cell, parse_size
from tui_irl.session.config import PRESETS, SessionConfig, declared, preset_values, tunable, value_type
from tui_irl.session.protocol_schema import (
    COMPLETION,
    CONDITION,
    LABELS,
    LAYOUT_KEYS,
    MAX_CODE,
    MAX_URL,
    NAME_RE,
    ORDERS,
    PRACTICE,
    PROTOCOL,
    QUESTION,
    SCALE,
    STUDY,
)
from tui_irl.session.shapes import ShapeError, check, filled
from tui_irl.session.toml_lines import key_lines, line_of

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SESSION_KEYS = tunable()
"""A condition's configuration keys: the hyperparameters of :class:`SessionConfig`'s declaration."""
CONDITION_KEYS = tuple(CONDITION.fields)
STUDY_KEYS = tuple(STUDY.fields)
QUESTION_KEYS = tuple(QUESTION.fields)
COMPLETION_KEYS = tuple(COMPLETION.fields)
"""The keys of a condition (``[study.practice]`` has all but ``name``), ``[study]``, a question and
``[study.completion]``, as :mod:`.protocol_schema` declares them."""


class ProtocolError(UserError):
    """A protocol file that cannot be used; the message names ``file:line``."""


@dataclass(frozen=True)
class Question:
    """One questionnaire item, answered on a whole-number scale after each condition."""

    text: str
    low: int = SCALE[0]
    high: int = SCALE[1]
    labels: tuple[str, str] = LABELS
    """What the two ends of the scale mean (``labels = ["not at all", "completely"]``)."""


@dataclass(frozen=True)
class Completion:
    """What the thank-you page gives a participant recruited online: a link back, a code, or both."""

    url: str | None = None
    """Where the participant goes to mark their submission complete (http or https)."""
    code: str | None = None
    """The completion code the participant copies into the platform."""


@dataclass(frozen=True)
class Condition:
    """One condition (or the practice): its name and the configuration it trains with."""

    name: str
    values: dict
    """The :class:`SessionConfig` field values (preset applied, layout built), seed aside."""

    def config(self, seed: int, *, teacher: str | None = None) -> SessionConfig:
        """The session configuration of this condition with ``seed`` (and another teacher)."""
        values = dict(self.values, seed=seed, name=self.name)
        if teacher is not None:
            values["teacher"] = teacher
        return SessionConfig(**values)


@dataclass(frozen=True)
class Protocol:
    """A validated protocol."""

    path: Path
    name: str
    order: str
    instructions: str
    consent: str | None
    practice: Condition | None
    conditions: tuple[Condition, ...]
    questions: tuple[Question, ...] = ()
    sha256: str = ""
    """SHA-256 of the protocol file's bytes and those of the text files it names."""
    sources: tuple[Path, ...] = field(default=())
    """The files the hash covers (the protocol first)."""
    completion: Completion | None = None
    """``[study.completion]``: the link and code of the thank-you page (None without one)."""
    markdown: frozenset[str] = frozenset()
    """The texts (``instructions``, ``consent``) read from a ``.md`` file: shown as Markdown."""
    tables: dict = field(default_factory=dict, compare=False)
    """The protocol as TOML read it, checked against its declaration and with the defaults filled in."""

    @property
    def condition_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.conditions)

    def condition(self, name: str) -> Condition:
        """The condition (or ``"practice"``) called ``name``."""
        if name == PRACTICE and self.practice is not None:
            return self.practice
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(name)


class _Lines:
    """Names the line of a table or key of the protocol (see :mod:`tui_irl.session.toml_lines`)."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.lines = key_lines(text)

    def line(self, *where: str | int | None) -> int:
        """The line of the key at ``where`` (a path such as ``"conditions", 1, "epsilon"``), or of its table."""
        return line_of(self.lines, tuple(w for w in where if w is not None))

    def error(self, message: str, *where: str | int | None) -> ProtocolError:
        return ProtocolError(f"{self.path}:{self.line(*where)}: {message}")


def _names_file(value: str, *suffixes: str) -> bool:
    """Whether a text of ``[study]`` is the name of a file (ending in one of ``suffixes``)."""
    return "\n" not in value and value.lower().endswith(suffixes)


def _read_text_file(base: Path, value: str, what: str, lines: _Lines, sources: list[Path]) -> str:
    """``[study]``'s ``what`` (its value): the text itself, or that of the .md/.txt file it names."""
    if not _names_file(value, ".md", ".txt"):
        return value
    path = (base / value) if not Path(value).is_absolute() else Path(value)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise lines.error(f"{what} file {value!r} cannot be read: {exc.strerror or exc}", "study", what) from None
    except UnicodeDecodeError:
        raise lines.error(f"{what} file {value!r} is not UTF-8 text", "study", what) from None
    if not text.strip():
        raise lines.error(f"{what} file {value!r} is empty", "study", what)
    sources.append(path)
    return text


def _cell_value(value: object, what: str) -> tuple[int, int]:
    if isinstance(value, str):
        return parse_cell(value, what)
    if (isinstance(value, list) and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value)):
        return (value[0], value[1])
    raise LayoutError(f"{what} must be \"ROW,COL\" or [ROW, COL], not {value!r}")


class _Blame(Exception):
    """A layout key whose value cannot be used: the key (None if no key given is at fault), and why."""

    def __init__(self, key: str | None, message: str) -> None:
        super().__init__(message)
        self.key = key


@contextmanager
def _blame(key: str):
    """Turn a :class:`LayoutError` into a :class:`_Blame` of ``key``."""
    try:
        yield
    except LayoutError as exc:
        raise _Blame(key, str(exc)) from None


_CELL_KEYS = {"goal": "goal", "hazard": "hazards", "shelf": "shelves", "start": "start"}
"""The layout keys by the word a layout's error names their cells with."""


def _layout(raw: dict, base: Path, sources: list[Path]) -> Layout:
    """The layout a condition's keys describe (as the train options do).

    Raises:
        _Blame: naming the key at fault.
    """
    layout = Layout()
    if "layout" in raw:
        with _blame("layout"):
            spec = raw["layout"]
            if not isinstance(spec, str):
                raise LayoutError(f"layout must be a layout name or file, not {spec!r}")
            candidate = base / spec
            if candidate.is_file():
                sources.append(candidate)
                spec = str(candidate)
            layout = load_layout(spec)
    rows, cols = layout.rows, layout.cols
    if "size" in raw:
        with _blame("size"):
            size = raw["size"]
            if isinstance(size, int) and not isinstance(size, bool):
                size = str(size)
            if not isinstance(size, str):
                raise LayoutError(f"size must be 4 or \"5x7\", not {size!r}")
            rows, cols = parse_size(size)
    lists = {}
    for key, what in (("hazards", "hazard"), ("shelves", "shelf")):
        if key in raw:
            with _blame(key):
                if not isinstance(raw[key], list):
                    raise LayoutError(f"{key} must be a list of cells, not {raw[key]!r}")
                lists[key] = tuple(_cell_value(v, what) for v in raw[key])
    start = layout.start
    if "start" in raw:
        with _blame("start"):
            start = None if raw["start"] == "random" else _cell_value(raw["start"], "start")
    goal = layout.goal
    if "goal" in raw:
        with _blame("goal"):
            goal = _cell_value(raw["goal"], "goal")
    try:
        return Layout(rows=rows, cols=cols, goal=goal, hazards=lists.get("hazards", layout.hazards),
                      shelves=lists.get("shelves", layout.shelves), start=start)
    except LayoutError as exc:  # cells that do not fit together: the keys of the cells named, else the grid's
        text = str(exc)
        named = ["hazards", "shelves"] if "no free cell" in text else \
            [_CELL_KEYS[w] for w in re.findall(r"\b(goal|hazard|shelf|start)\b", text)]
        raise _Blame(next((k for k in (*named, "size", "layout") if k in raw), None), text) from None


_FLOAT_KEYS = tuple(f.name for f, _ in declared() if value_type(f) is float)
"""The keys whose whole numbers (``alpha = 1``) are read as floats, as the log records them."""


def _condition(raw: dict, lines: _Lines, where: tuple[str | int, ...], base: Path, sources: list[Path],
               name: str) -> Condition:
    """The condition (or the practice, ``name``) of the table at ``where``, its keys and name checked."""
    preset = raw.get("preset")
    if preset is not None and (not isinstance(preset, str) or preset not in PRESETS):
        raise lines.error(f"unknown preset {preset!r} (choose from {', '.join(PRESETS)})", *where, "preset")
    algo = raw.get("algo")
    values = preset_values(preset or ("paper-sarsa" if algo == "sarsa" else "paper-q"))
    given = dict(values)
    for key in SESSION_KEYS:  # each key checked on its own, so that the error names its line
        if key not in raw:
            continue
        value = raw[key]
        if key in _FLOAT_KEYS and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if key in ("algo", "mode") and not isinstance(value, str):
            raise lines.error(f"condition {name!r}: {key} must be text, not {value!r}", *where, key)
        try:
            SessionConfig(**dict(given, **{key: value}), name=name)
        except (UserError, TypeError) as exc:
            raise lines.error(f"condition {name!r}: {exc}", *where, key) from None
        values[key] = value
    try:
        values["layout"] = _layout(raw, base, sources)
    except _Blame as exc:
        raise lines.error(f"condition {name!r}: {exc}", *where, exc.key) from None
    try:
        config = SessionConfig(**values, name=name)
    except (UserError, TypeError) as exc:  # keys that do not fit together
        raise lines.error(f"condition {name!r}: {exc}", *where) from None
    values = config.to_dict()
    values["layout"] = config.layout
    del values["seed"], values["name"]
    return Condition(name=name, values=values)


def load_protocol(path: str | Path) -> Protocol:
    """Read and validate a protocol file.

    Raises:
        ProtocolError: ``file:line: what is wrong``.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except IsADirectoryError:
        raise ProtocolError(f"{p}: is a folder, not a protocol file") from None
    except OSError as exc:
        raise ProtocolError(f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
        raw = tomllib.loads(text)
    except UnicodeDecodeError:
        raise ProtocolError(f"{p}:1: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column \d+\)", str(exc))
        line = m.group(1) if m else "1"
        reason = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc)) or "invalid TOML"
        raise ProtocolError(f"{p}:{line}: not valid TOML ({reason})") from None
    except RecursionError:  # tomllib reads nested arrays and tables by recursion
        raise ProtocolError(f"{p}:1: not valid TOML (arrays or tables nested too deeply)") from None
    lines = _Lines(p, text)
    try:
        check(raw, PROTOCOL)
    except ShapeError as exc:
        raise lines.error(str(exc), *exc.path) from None
    tables = cast(dict, filled(raw, PROTOCOL))
    study = tables["study"]
    base = p.parent
    sources: list[Path] = [p]
    instructions = _read_text_file(base, study["instructions"], "instructions", lines, sources)
    consent = _read_text_file(base, study["consent"], "consent", lines, sources) if "consent" in study else None
    completion = None
    if "completion" in study:
        completion = Completion(url=study["completion"].get("url"), code=study["completion"].get("code"))
    practice = None
    if "practice" in study:
        practice = _condition(study["practice"], lines, ("study", "practice"), base, sources, PRACTICE)
    conditions: list[Condition] = []
    for i, c in enumerate(tables["conditions"]):
        if any(c["name"] == other.name for other in conditions):
            raise lines.error(f"condition name {c['name']!r} is used twice", "conditions", i, "name")
        conditions.append(_condition(c, lines, ("conditions", i), base, sources, c["name"]))
    questions = tuple(Question(q["text"].strip(), q["scale"][0], q["scale"][1],
                               (q["labels"][0].strip(), q["labels"][1].strip())) for q in tables["questions"])
    digest = hashlib.sha256()
    for source in sources:
        digest.update(hashlib.sha256(source.read_bytes() if source != p else data).digest())
    return Protocol(path=p, name=study["name"], order=study["order"], instructions=instructions.strip(),
                    consent=consent.strip() if consent else None, practice=practice,
                    conditions=tuple(conditions), questions=questions,
                    sha256=digest.hexdigest(), sources=tuple(sources), completion=completion,
                    markdown=frozenset(k for k in ("instructions", "consent")
                                       if k in study and _names_file(study[k], ".md")), tables=tables)


def balanced_latin_square(k: int) -> list[list[int]]:
    """The rows of a balanced Latin square of ``k`` conditions (Williams' design).

    For even ``k``, ``k`` rows: every condition comes at every position once and follows every
    other condition once. For odd ``k`` no ``k``-row square balances the carry-over, so the
    standard construction adds the ``k`` rows reversed: ``2k`` rows in which every condition is
    at every position twice and follows every other twice. Either way, any ``k`` consecutive rows
    starting at a multiple of ``k`` put every condition first once.
    """
    if k < 1:
        raise ValueError("a Latin square needs at least one condition")
    first = [0]
    lo, hi = 1, k - 1
    while len(first) < k:
        first.append(lo)
        lo += 1
        if len(first) < k:
            first.append(hi)
            hi -= 1
    rows = [[(c + i) % k for c in first] for i in range(k)]
    if k % 2:
        rows += [row[::-1] for row in rows]
    return rows


def _id_seed(participant: str) -> int:
    return int.from_bytes(hashlib.sha256(participant.encode()).digest()[:8], "little")


def condition_order(protocol: Protocol, participant: str, index: int) -> list[str]:
    """The order in which ``participant`` (the ``index``-th to arrive, from 0) does the conditions."""
    names = list(protocol.condition_names)
    if protocol.order == "fixed":
        return names
    if protocol.order == "latin":
        rows = balanced_latin_square(len(names))
        return [names[i] for i in rows[index % len(rows)]]
    rng = np.random.default_rng(_id_seed(participant))
    return [names[i] for i in rng.permutation(len(names))]


__all__ = [
    "LAYOUT_KEYS",
    "MAX_CODE",
    "MAX_URL",
    "NAME_RE",
    "ORDERS",
    "PRACTICE",
    "Completion",
    "Condition",
    "Protocol",
    "ProtocolError",
    "Question",
    "balanced_latin_square",
    "condition_order",
    "load_protocol",
]
