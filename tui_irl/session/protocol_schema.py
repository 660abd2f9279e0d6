"""A study protocol's tables, declared once: their checks, defaults and JSON Schema follow from here.

The protocol (:mod:`.protocol`) is a TOML file whose tables are declared below with the shapes
of :mod:`.shapes`: ``[study]`` (:data:`STUDY`), ``[study.completion]`` (:data:`COMPLETION`),
each ``[[questions]]`` (:data:`QUESTION`), each ``[[conditions]]`` and ``[study.practice]``
(:data:`CONDITION`, :data:`PRACTICE_CONDITION`) and the file as a whole (:data:`PROTOCOL`).
Each table's keys, what each value must be, which keys may be left out and their defaults are
read from these declarations by the loader (an unknown key is named with the keys allowed; a
value that does not fit is named by its path, ``questions[1].scale``, which the loader turns
into its TOML line), and :func:`protocol_schema` is their JSON Schema, published as
``docs/protocol-schema.json`` (``python -m tui_irl.session.protocol_schema FILE``).

A condition's keys are the configuration's hyperparameters (:func:`~.config.tunable`) and the
layout's keys; their values are checked by the configuration itself
(:class:`~.config.SessionConfig`, whose messages name the condition and the key), so here they
are :class:`Configured`: declared for the keys and the schema.

Standard library only.
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass

from tui_irl.core.layout import MAX_SIDE
from tui_irl.session.config import PRESETS, tunable
from tui_irl.session.records import config_shape
from tui_irl.session.shapes import MAX_ITEMS, Either, ListOf, Record, Shape, ShapeError, Span, Text, Whole, write_schema

ORDERS = ("fixed", "latin", "random")
PRACTICE = "practice"
"""The condition name of the practice session (in the log header and the progress file)."""
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
"""Names of studies, conditions and participants (they become folder and file names)."""
MAX_URL = 2000
"""The longest completion URL (what every browser takes)."""
MAX_CODE = 100
"""The longest completion code."""
SCALE_BOUNDS = Span(0, 9)
"""A question's scale: its ends are keys 0-9, one key each."""
SCALE = (1, 7)
LABELS = ("lowest", "highest")
"""A question's scale and the words of its ends when the protocol gives none."""


@dataclass(frozen=True)
class Configured(Shape):
    """A condition's key whose value the session configuration checks (``inner`` is its shape).

    :func:`~.protocol.load_protocol` hands a condition's values to
    :class:`~.config.SessionConfig` and the layout, key by key, so that the message is the
    configuration's own and names the key's line; here the key is declared for the table's keys
    and for the schema, and its check lets any value through to them.
    """

    inner: Shape

    @property
    def want(self) -> str:
        return self.inner.want

    def check(self, value: object, where: str) -> None:
        return None

    def schema(self) -> dict:
        return self.inner.schema()


# --- the declarations -----------------------------------------------------------------------------
NAME = Text(pattern=NAME_RE, meaning="a name of 1-64 letters, digits, '.', '_' or '-'")
CONDITION_NAME = Text(pattern=re.compile(rf"(?!{PRACTICE}$){NAME_RE.pattern}"),
                      meaning=f"a name of 1-64 letters, digits, '.', '_' or '-' other than '{PRACTICE}' (the "
                              "practice's)")
FILLED = re.compile(r"\s*\S[\s\S]*")
"""A text that is not blank."""
TEXT = Text(pattern=FILLED, meaning="a text that is not blank")
TEXT_OR_FILE = Text(pattern=FILLED, meaning="a text that is not blank, or the name of a .md or .txt file")
URL = Text(pattern=re.compile(r"[Hh][Tt][Tt][Pp][Ss]?://(?:[^\s/?#@]*@)?(?:[^\s/?#@\[\]:]+|\[[0-9A-Fa-f:.]+\])"
                              r"(?::[0-9]*)?(?:[/?#]\S*)?"), most=MAX_URL, printable=True,
           meaning="an http:// or https:// address without spaces")
"""A completion link: http or https, a host (a name or ``[IPv6]``), an optional port, no spaces."""
CODE = Text(pattern=re.compile(r"\S(?:.*\S)?"), most=MAX_CODE, printable=True,
            meaning="a text without spaces around it")
CELL = Either((Text(meaning='"ROW,COL"'), ListOf(Whole(0, MAX_SIDE - 1), least=2, most=2, meaning="[ROW, COL]")))


CELLS = ListOf(CELL, meaning="a list of cells")
LAYOUT_SHAPES: dict[str, Shape] = {
    "layout": Text(meaning="a built-in layout's name or a layout file beside the protocol"),
    "size": Either((Whole(1, MAX_SIDE), Text(meaning='"ROWSxCOLS"'))), "goal": CELL, "hazards": CELLS,
    "shelves": CELLS, "start": Either((CELL, Text(choices=("random",)))),
}
LAYOUT_DOCS = {
    "layout": "a built-in layout (paper, shelves-6x6, ...) or a layout file, relative to the protocol",
    "size": "the grid: 4 (square) or \"5x7\"", "goal": "the goal cell: \"ROW,COL\" or [ROW, COL]",
    "hazards": "the hazard cells", "shelves": "the shelf cells (walls)",
    "start": "the start cell, or \"random\" (a random free cell each episode)",
}
"""A condition's layout keys (the layout checks their values), their shapes and what they mean."""
LAYOUT_KEYS = tuple(LAYOUT_SHAPES)


def _condition(*, named: bool) -> Record:
    """A condition's table (``named``) or the practice's: the configuration's keys, then the layout's."""
    config = config_shape()
    fields: dict[str, Shape] = {"name": CONDITION_NAME} if named else {}
    fields["preset"] = Configured(Text(choices=tuple(PRESETS)))
    fields.update({key: Configured(config.fields[key]) for key in tunable()})
    fields.update({key: Configured(shape) for key, shape in LAYOUT_SHAPES.items()})
    docs = {"name": "the condition's name (in logs, the progress file and the report)",
            "preset": "the preset the other keys change (default: paper-q, or paper-sarsa with algo = \"sarsa\")",
            **{key: config.docs[key] for key in tunable()}, **LAYOUT_DOCS}
    return Record(fields, optional=tuple(k for k in fields if k != "name"), closed=True, want="a table",
                  docs={k: v for k, v in docs.items() if k in fields})


def _needs_url_or_code(table: dict, where: str) -> None:
    if not table:
        raise ShapeError(f"{where} needs a url, a code or both")


CONDITION = _condition(named=True)
"""A ``[[conditions]]`` table."""
PRACTICE_CONDITION = _condition(named=False)
"""``[study.practice]``: a condition without a name (it is called ``practice``)."""
COMPLETION = Record({"url": URL, "code": CODE}, optional=("url", "code"), rule=_needs_url_or_code, closed=True,
                    want="a table with url and/or code", docs={
                        "url": "where the participant marks their submission complete (http or https); the "
                               "thank-you page links to it",
                        "code": "the completion code the participant copies into the platform",
                    })
"""``[study.completion]``: what the thank-you page gives a participant recruited online."""
STUDY = Record({
    "name": NAME, "order": Text(choices=ORDERS), "instructions": TEXT_OR_FILE, "consent": TEXT_OR_FILE,
    "practice": PRACTICE_CONDITION, "completion": COMPLETION,
}, optional=("consent", "practice", "completion"), defaults={"order": "fixed"}, closed=True, want="a table", docs={
    "name": "the study's name: its folder under the studies folder",
    "order": "the order of the conditions: fixed (as written), latin (a balanced Latin square's row by order "
             "of arrival) or random (seeded by the participant id)",
    "instructions": "the instructions shown before the first condition: a text, or a .md (shown as Markdown) or "
                    ".txt file relative to the protocol",
    "consent": "the consent text shown first (nothing is recorded until it is accepted): a text, or a .md or .txt "
               "file",
    "practice": "a practice session before the conditions, kept but not analysed",
    "completion": "for a recruiting platform: the link and code of the thank-you page",
})
"""``[study]``."""
QUESTION = Record({
    "text": TEXT, "scale": SCALE_BOUNDS, "labels": ListOf(TEXT, least=2, most=2, meaning="two texts [LOW, HIGH]"),
}, defaults={"scale": list(SCALE), "labels": list(LABELS)}, closed=True, want="a table", docs={
    "text": "the question, asked after each condition",
    "scale": "the whole numbers of the answers, one key each",
    "labels": "what the two ends of the scale mean",
})
"""A ``[[questions]]`` table."""
PROTOCOL = Record({
    "study": STUDY, "conditions": ListOf(CONDITION, least=1, meaning=f"1 to {MAX_ITEMS:,} [[conditions]] tables"),
    "questions": ListOf(QUESTION, meaning=f"at most {MAX_ITEMS:,} [[questions]] tables"),
}, defaults={"questions": []}, closed=True, want="a table", docs={
    "study": "a [study] table, with name and instructions",
    "conditions": "at least one [[conditions]] table",
    "questions": "asked after each condition (none: no questionnaire)",
})
"""A protocol file, as TOML reads it."""


def protocol_schema() -> dict:
    """The JSON Schema of a protocol (the document TOML reads from it)."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "A tui-irl study protocol",
        "description": "A study's protocol is a TOML file; this is the schema of the document it reads as. "
                       "Generated from the declarations in tui_irl/session/protocol_schema.py: "
                       "python -m tui_irl.session.protocol_schema docs/protocol-schema.json",
        **PROTOCOL.schema(),
    }


def schema_text() -> str:
    """:func:`protocol_schema` as the text of ``docs/protocol-schema.json``."""
    return json.dumps(protocol_schema(), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    sys.exit(write_schema(sys.argv[1:], "tui_irl.session.protocol_schema",
                          "the protocol's JSON Schema, e.g. docs/protocol-schema.json", schema_text))
