"""A study as one long table: a row per participant × condition × metric, and per answer.

``tui-irl study export`` writes it as CSV, the shape R (``lme4``), statsmodels, JASP and SPSS
read directly (:data:`COLUMNS`):

* ``participant``, ``simulated`` (``true`` for ``study run --headless``, else ``false``),
  ``condition``, ``position`` (1-based, in the participant's order);
* ``metric`` and ``value``: each of the report's metrics (:data:`~.study_report.METRICS`) with
  its value, empty where it does not apply (response times without a person); then each
  questionnaire answer as metric ``question_1``, ``question_2``, … with the whole number given,
  empty for a skipped question and for answers that fail their check;
* ``check``: on an answer's row, ``verified``, ``unprotected`` or ``failed``
  (:func:`~tui_irl.session.study.answers_check`); ``question``: that question's text;
* ``seed`` and ``log`` (``<participant>/<file>``, in the study folder) of the session;
* every other field of the session's configuration, as its log's header holds it: ``layout``
  named as ``compare`` names it (``paper``, ``custom-RxC-<hash>``), an unset field empty.

The rows are the sessions the report analyses, for the same participants (``--participants``):
a metric's mean over a condition's rows is the report's per-condition mean. Interrupted and
practice sessions are not rows. Texts are shown as text (:func:`~tui_irl.base.textsafe.shown`), as
in the report's CSV; numbers are written with ``repr``, which reads back as the same double.
"""

from __future__ import annotations

import csv
import dataclasses
import io

from tui_irl.analysis.compare import layout_name
from tui_irl.analysis.study_report import METRICS, StudyReport
from tui_irl.base.textsafe import shown
from tui_irl.core.layout import Layout
from tui_irl.session.config import SessionConfig

CONFIG_COLUMNS = tuple(f.name for f in dataclasses.fields(SessionConfig) if f.name != "seed")
"""The configuration's fields after ``seed`` and ``log``, in the order they are declared."""
COLUMNS = ("participant", "simulated", "condition", "position", "metric", "value", "check", "question", "seed",
           "log", *CONFIG_COLUMNS)
"""The export's header (see the module docstring)."""


def _text(value: object) -> str:
    """A cell: empty for None, ``repr`` for a float, the layout's name, any text shown as text."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, Layout):
        return layout_name(value)
    return shown(value)


def export_rows(rep: StudyReport) -> list[list[str]]:
    """The rows of the long table, participants in order of arrival, conditions in the study's order."""
    checks = rep.checks()
    rows = []
    for p, c, values in rep.analysed():
        config: SessionConfig = rep.sessions[p][c]["config"]
        session = [str(config.seed), shown(rep.sessions[p][c]["log"]),
                   *(_text(getattr(config, name)) for name in CONFIG_COLUMNS)]
        head = [shown(p), "true" if rep.kinds.get(p) == "simulated" else "false", shown(c), str(rep.positions[p][c])]
        rows += [[*head, m, _text(values[m]), "", "", *session] for m, _ in METRICS]
        check = checks.get((p, c))
        if check is None:
            continue
        answers = rep.answers.get(p, {}).get(c) or [None] * len(rep.questions)
        for i, (q, a) in enumerate(zip(rep.questions, answers, strict=False), start=1):
            value = "" if a is None else str(a)  # the report leaves out answers that fail their check
            rows.append([*head, f"question_{i}", value, check, shown(q["text"]), *session])
    return rows


def to_long_csv(rep: StudyReport) -> str:
    """The long table as CSV (see the module docstring)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    w.writerows(export_rows(rep))
    return buf.getvalue()
