"""``--format json`` of the commands that print for people: one JSON document on standard output.

Strings are data: a log's or a file's name goes into the document as it is, and
:func:`~tui_irl.base.textsafe.shown_json` writes the characters a terminal would act on as JSON
escapes, so the document reads back to the same strings. A number that is not finite is
``null`` (JSON has no ``NaN`` or ``Infinity``). Standard library only: no progress bar or
table library is needed to write it.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from tui_irl.analysis.compare import ROWS, UNITS, metric_value
from tui_irl.base.textsafe import shown_json


def _finite(value: object) -> object:
    """``value`` with every float that is not finite replaced by None, in lists and dicts too."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def json_text(doc: dict, *, ascii_only: bool = False) -> str:
    r"""The document as JSON text, one line per field, ending in a line break.

    ``ascii_only`` writes every character past ASCII as an escape (``\u00e9``), for an output
    whose encoding could not hold it.
    """
    text = json.dumps(_finite(doc), indent=1, ensure_ascii=ascii_only, allow_nan=False)
    return (text if ascii_only else shown_json(text)) + "\n"


def write_json(doc: dict) -> None:
    """Write the document to standard output (in ASCII unless its encoding is UTF-8)."""
    encoding = (getattr(sys.stdout, "encoding", None) or "").lower().replace("-", "").replace("_", "")
    sys.stdout.write(json_text(doc, ascii_only=encoding not in ("utf8", "utf8sig")))


def summary_document(metrics, config, *, title: str, log: str | Path | None, end: str | None) -> dict:
    """A session's summary (``train --headless``, ``replay --headless``) as a JSON-ready dict.

    Keys: ``title`` (the table's title), ``log`` (its path, or None without a log), ``end``
    (the end reason, None for a log without an end record), ``config`` (every field, as the
    log's header holds it), ``metrics`` (``episodes`` and every metric of the CSV export under
    its name there, in the unit ``units`` names; None where it does not apply), ``counts``
    (``decisions``, ``rejects``, ``human_decisions``, ``undos``) and ``mean_q``
    (the mean Q of up, down, left, right).
    """
    return {
        "title": title,
        "log": None if log is None else str(log),
        "end": end,
        "config": config.to_dict(),
        "metrics": {"episodes": metrics.episodes, **{name: metric_value(metrics, name) for name, _, _ in ROWS}},
        "units": {"episodes": "episodes", **{name: UNITS[name] for name, _, _ in ROWS}},
        "counts": {name: getattr(metrics, name) for name in ("decisions", "rejects", "human_decisions", "undos")},
        "mean_q": list(metrics.mean_q),
    }
