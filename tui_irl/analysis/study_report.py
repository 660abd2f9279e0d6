"""The report of a study: conditions compared within participants, at small n.

:func:`build_report` reads a study folder (see :mod:`tui_irl.session.study`): each participant's
progress file names the log of every condition they completed; those logs are measured as
``compare`` measures a session (the reference study's Table 2 and the human effort). Practice
sessions and interrupted sessions are listed, never analysed.

Statistics:

* per condition, across participants: n, mean, sd and the 95 % **t-interval** of the mean
  (``mean ± t₀.₉₇₅,ₙ₋₁ · sd / √n``), which keeps its coverage at small n far better than the
  percentile bootstrap (``benchmarks/bench_study_coverage.py`` measures both; the figures are
  in docs/how-to/studies.md, "Why a t-interval");
* with more than two conditions, the Friedman test per metric;
* every pair of conditions, within participants (those who completed both): the mean
  difference with its paired t-interval, the Wilcoxon signed-rank p-value (two-sided, zero
  differences dropped, exact up to 300 non-zero differences), the paired t-test p-value and
  Cohen's d_z (mean difference / sd of the differences) with its interval — all from
  :mod:`tui_irl.analysis.inference`, so they do not change with scipy's version. With more than
  two conditions the p-values are corrected (Holm by default, Bonferroni or none);
* order effects: each metric by the position at which a condition was done, with the Friedman
  test across positions;
* the questionnaire: per condition and question, n, mean, sd, median and the count of each
  answer.

The same report is written as a terminal table, CSV, JSON or Markdown (:func:`sections` is what
the table and Markdown show), and as figures (:func:`write_figures`).
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tui_irl.analysis import inference
from tui_irl.analysis.export import write_atomic
from tui_irl.analysis.figures import _pyplot
from tui_irl.analysis.metrics import session_metrics
from tui_irl.analysis.stats import t_ci
from tui_irl.base.errors import UserError
from tui_irl.base.textsafe import shown, shown_json
from tui_irl.session.log import read_log
from tui_irl.session.study import (
    DONE,
    FAILED,
    PRACTICE,
    PROGRESS_FORMAT,
    STUDY_FILE,
    STUDY_FORMAT,
    UNPROTECTED,
    VERIFIED,
    answers_check,
    balanced_latin_square,
    check_study_folder,
    cut_short,
    participant_files,
    read_json,
)

LEVEL = 0.95
METRICS: tuple[tuple[str, str], ...] = (
    ("success_rate", "success rate"),
    ("avg_total_reward", "avg total reward"),
    ("avg_steps", "avg steps / episode"),
    ("exploration_rate", "exploration rate"),
    ("feedback", "feedback given"),
    ("reject_share_of_decisions", "rejected, of decisions"),
    ("reject_share_of_feedback", "rejected, of feedback"),
    ("mean_response_ms", "mean response (ms)"),
)
"""The Table 2 metrics, then the human effort, as (SessionMetrics field, label)."""
_SHARES = {"success_rate", "exploration_rate", "reject_share_of_decisions", "reject_share_of_feedback"}


def t_interval(values, level: float = LEVEL) -> tuple[float, float] | None:
    """The t-interval of the mean of ``values`` (None for fewer than two values), as ``compare``'s."""
    x = np.asarray(values, dtype=float)
    return t_ci(x, level) if x.size >= 2 else None


@dataclass(frozen=True)
class Summary:
    """A metric over participants."""

    n: int
    mean: float | None
    sd: float | None
    ci_low: float | None
    ci_high: float | None

    @classmethod
    def of(cls, values) -> Summary:
        x = np.asarray([v for v in values if v is not None], dtype=float)
        if x.size == 0:
            return cls(0, None, None, None, None)
        ci = t_interval(x)
        return cls(int(x.size), float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else None,
                   ci[0] if ci else None, ci[1] if ci else None)

    def as_dict(self) -> dict:
        return {"n": self.n, "mean": self.mean, "sd": self.sd, "ci_low": self.ci_low, "ci_high": self.ci_high}


@dataclass(frozen=True)
class Paired:
    """Condition ``a`` minus condition ``b`` within participants, for one metric.

    The differences are rounded to :data:`~tui_irl.analysis.inference.SIGNIFICANT_DIGITS`
    significant digits of the largest value (:func:`~tui_irl.analysis.inference.exact_differences`)
    before anything is computed from them. ``*_adjusted`` are the p-values corrected over the
    pairs of the same metric (:meth:`StudyReport.pairs`); here they are the p-values themselves.
    """

    a: str
    b: str
    metric: str
    diff: Summary
    wilcoxon_p: float | None
    t_p: float | None
    d_z: float | None
    wilcoxon_n: int = 0
    """Non-zero differences (the signed-rank test drops the zeros)."""
    w_plus: float | None = None
    wilcoxon_method: str | None = None
    """``exact`` or ``normal`` (above :data:`~tui_irl.analysis.inference.EXACT_MAX_N`)."""
    t: float | None = None
    dz_low: float | None = None
    dz_high: float | None = None
    wilcoxon_p_adjusted: float | None = None
    t_p_adjusted: float | None = None

    def as_dict(self) -> dict:
        diff = {f"diff_{k}": v for k, v in self.diff.as_dict().items()}
        return {"a": self.a, "b": self.b, "metric": self.metric, **diff,
                "wilcoxon_p": self.wilcoxon_p, "wilcoxon_p_adjusted": self.wilcoxon_p_adjusted,
                "wilcoxon_n": self.wilcoxon_n, "w_plus": self.w_plus, "wilcoxon_method": self.wilcoxon_method,
                "t": self.t, "t_p": self.t_p, "t_p_adjusted": self.t_p_adjusted,
                "d_z": self.d_z, "d_z_ci_low": self.dz_low, "d_z_ci_high": self.dz_high}


def paired(a: str, b: str, metric: str, x, y) -> Paired:
    """The paired comparison of ``x`` (condition ``a``) and ``y`` (``b``), participant by participant."""
    units, q = inference.exact_differences(x, y)
    with np.errstate(over="ignore", invalid="ignore"):  # differences past the float range: no mean, no t
        d = units * q
        summary = Summary.of(d)
        tt = inference.paired_t(d) if np.all(np.isfinite(d)) else None
    sr = inference.signed_rank(units) if units.size >= 2 else None
    dz = dz_ci = None
    if tt is not None:
        dz = tt[0] / math.sqrt(d.size)
        dz_ci = inference.dz_interval(dz, int(d.size), LEVEL)
    wp = sr.p if sr else None
    tp = tt[1] if tt else None
    return Paired(a, b, metric, summary, wp, tp, dz, wilcoxon_n=sr.n if sr else 0,
                  w_plus=sr.w_plus if sr else None, wilcoxon_method=sr.method if sr else None,
                  t=tt[0] if tt else None, dz_low=dz_ci[0] if dz_ci else None, dz_high=dz_ci[1] if dz_ci else None,
                  wilcoxon_p_adjusted=wp, t_p_adjusted=tp)


@dataclass(frozen=True)
class Test:
    """A Friedman test of one metric: across the conditions, or across the positions."""

    metric: str
    n: int
    """Participants with a value at every condition (or position)."""
    result: inference.Omnibus | None

    def as_dict(self) -> dict:
        r = self.result
        return {"metric": self.metric, "n": self.n, "test": "friedman", "chi2": r.chi2 if r else None,
                "df": r.df if r else None, "p": r.p if r else None}


def friedman_of(metric: str, table: list[list[float]]) -> Test:
    """The Friedman test of rows of values (a row per participant), compared at 12 significant digits."""
    if len(table) < 2:
        return Test(metric, len(table), None)
    units, _ = inference.exact_units(table)
    return Test(metric, len(table), inference.friedman(units))


@dataclass(frozen=True)
class Analysis:
    """Every statistic of a report, computed once for all its formats."""

    per_condition: dict[str, dict[str, Summary]]
    pairs: list[Paired]
    omnibus: list[Test]
    """Across the conditions, per metric (empty for two conditions)."""
    order: dict[str, dict[int, Summary]]
    order_tests: list[Test]
    questionnaire: list[dict]


@dataclass
class StudyReport:
    """Everything the report shows."""

    name: str
    folder: Path
    conditions: list[str]
    questions: list[dict]
    """``{"text", "low", "high"}`` per question."""
    values: dict[str, dict[str, dict]] = field(default_factory=dict)
    """participant → condition → metric → value (completed conditions only)."""
    positions: dict[str, dict[str, int]] = field(default_factory=dict)
    """participant → condition → position (1-based)."""
    answers: dict[str, dict[str, list]] = field(default_factory=dict)
    """participant → condition → answers."""
    participants: list[str] = field(default_factory=list)
    """The participants analysed (those :attr:`selection` takes), in order of arrival."""
    interrupted: list[dict] = field(default_factory=list)
    practice: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    kinds: dict[str, str] = field(default_factory=dict)
    """participant → ``person`` or ``simulated``, for every participant of the study."""
    selection: str = "all"
    """Who is analysed: ``people``, ``simulated`` or ``all`` (:data:`SELECTIONS`)."""
    correction: str = "holm"
    """The correction of the pairwise p-values (:data:`~tui_irl.analysis.inference.CORRECTIONS`)."""
    orders: dict[str, list[str]] = field(default_factory=dict)
    """participant → the order of conditions assigned."""
    order_method: str | None = None
    sessions: dict[str, dict[str, dict]] = field(default_factory=dict)
    """participant → condition → ``{"log", "config"}`` of each session analysed: the log as
    ``<participant>/<file>``, its header's :class:`~tui_irl.session.config.SessionConfig`."""
    answer_checks: list[dict] = field(default_factory=list)
    """Per condition analysed with answers: ``{"participant", "condition", "position", "check",
    "why"}``, ``check`` one of ``verified``, ``unprotected`` and ``failed`` (left out)."""
    _analysis: Analysis | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def complete(self) -> list[str]:
        """Participants who completed every condition."""
        return [p for p in self.participants if len(self.values.get(p, {})) == len(self.conditions)]

    @property
    def left_out(self) -> dict[str, int]:
        """How many participants of each kind the selection leaves out."""
        out: dict[str, int] = {}
        for p, kind in self.kinds.items():
            if p not in self.participants:
                out[kind] = out.get(kind, 0) + 1
        return out

    def analysed(self) -> list[tuple[str, str, dict]]:
        """``(participant, condition, metric → value)`` of each session analysed, in order of arrival."""
        return [(p, c, self.values[p][c]) for p in self.participants for c in self.conditions
                if c in self.values.get(p, {})]

    def checks(self) -> dict[tuple[str, str], str]:
        """``(participant, condition) → check`` of the answers analysed (:attr:`answer_checks`)."""
        return {(a["participant"], a["condition"]): a["check"] for a in self.answer_checks}

    def metric_values(self, condition: str, metric: str) -> list:
        return [self.values[p][condition][metric] for p in self.participants if condition in self.values.get(p, {})]

    def measured(self) -> list[str]:
        """The metrics with a value in some session (response times need a person)."""
        return [m for m, _ in METRICS if any(c.get(m) is not None for p in self.participants
                                              for c in self.values.get(p, {}).values())]

    def analysis(self) -> Analysis:
        """The statistics, computed on first use (after the values are in) and kept."""
        if self._analysis is None:
            self._analysis = Analysis(self._per_condition(), self._pairs(), self._omnibus(), self._by_position(),
                                      self._order_tests(), self._questionnaire())
        return self._analysis

    def per_condition(self) -> dict[str, dict[str, Summary]]:
        return self.analysis().per_condition

    def pairs(self) -> list[Paired]:
        return self.analysis().pairs

    def omnibus(self) -> list[Test]:
        return self.analysis().omnibus

    def by_position(self) -> dict[str, dict[int, Summary]]:
        return self.analysis().order

    def order_tests(self) -> list[Test]:
        return self.analysis().order_tests

    def questionnaire(self) -> list[dict]:
        return self.analysis().questionnaire

    def _per_condition(self) -> dict[str, dict[str, Summary]]:
        return {c: {m: Summary.of(self.metric_values(c, m)) for m, _ in METRICS} for c in self.conditions}

    def _pairs(self) -> list[Paired]:
        out = []
        for a, b in itertools.combinations(self.conditions, 2):
            both = [p for p in self.participants if {a, b} <= set(self.values.get(p, {}))]
            for m, _ in METRICS:
                xs = [(self.values[p][a][m], self.values[p][b][m]) for p in both]
                xs = [(x, y) for x, y in xs if x is not None and y is not None]
                out.append(paired(a, b, m, [x for x, _ in xs], [y for _, y in xs]))
        for m, _ in METRICS:  # each metric's pairs are one family
            family = [i for i, p in enumerate(out) if p.metric == m]
            wp = inference.adjust([out[i].wilcoxon_p for i in family], self.correction)
            tp = inference.adjust([out[i].t_p for i in family], self.correction)
            for i, w, t in zip(family, wp, tp, strict=True):
                out[i] = replace(out[i], wilcoxon_p_adjusted=w, t_p_adjusted=t)
        return out

    def _table(self, columns, where) -> list[list[float]]:
        """A row per participant with a value ``where(p, column)`` in every column."""
        rows = []
        for p in self.participants:
            row = [where(p, col) for col in columns]
            if all(v is not None for v in row):
                rows.append(row)
        return rows

    def _omnibus(self) -> list[Test]:
        if len(self.conditions) < 3:
            return []
        return [friedman_of(m, self._table(self.conditions, lambda p, c, m=m: self.values.get(p, {}).get(c, {}).get(m)))
                for m, _ in METRICS]

    def _at(self, p: str, pos: int, metric: str):
        for c, at in self.positions.get(p, {}).items():
            if at == pos and c in self.values.get(p, {}):
                return self.values[p][c][metric]
        return None

    def _by_position(self) -> dict[str, dict[int, Summary]]:
        k = len(self.conditions)
        return {m: {pos: Summary.of([self._at(p, pos, m) for p in self.participants]) for pos in range(1, k + 1)}
                for m, _ in METRICS}

    def _order_tests(self) -> list[Test]:
        positions = range(1, len(self.conditions) + 1)
        return [friedman_of(m, self._table(positions, lambda p, pos, m=m: self._at(p, pos, m))) for m, _ in METRICS]

    def _questionnaire(self) -> list[dict]:
        out = []
        for i, q in enumerate(self.questions):
            per = {}
            for c in self.conditions:
                vals = [a[i] for p in self.participants for cond, a in self.answers.get(p, {}).items()
                        if cond == c and a is not None and i < len(a) and a[i] is not None]
                s = Summary.of(vals)
                per[c] = {**s.as_dict(), "median": float(np.median(vals)) if vals else None,
                          "counts": {str(v): vals.count(v) for v in range(q["low"], q["high"] + 1)}}
            out.append({**q, "per_condition": per})
        return out

    def first_positions(self) -> dict[str, int]:
        """How often each condition was assigned first, over the participants analysed."""
        counts = dict.fromkeys(self.conditions, 0)
        for p in self.participants:
            order = self.orders.get(p)
            if order and order[0] in counts:
                counts[order[0]] += 1
        return counts

    def balance(self) -> str | None:
        """What keeps the order of conditions from being balanced, or None."""
        k, n = len(self.conditions), len([p for p in self.participants if self.orders.get(p)])
        if k < 2 or n == 0:
            return None
        firsts = ", ".join(f"{c} {v}" for c, v in self.first_positions().items())
        if self.order_method == "latin":
            cycle = len(balanced_latin_square(k))
            if n % cycle:
                return (f"{who(self)} do not fill whole cycles of the balanced Latin square "
                        f"({cycle} orders for {k} conditions): first positions {firsts}; the order is not balanced")
        elif self.order_method == "fixed":
            return "the order is fixed: each condition always comes at the same position, so order effects and "\
                   "the conditions' differences cannot be told apart"
        elif len(set(self.first_positions().values())) > 1:
            return f"the random orders are not balanced: first positions {firsts}"
        return None


SELECTIONS = ("people", "simulated", "all")
"""Who ``build_report`` analyses: people only (the default), simulated participants only, or all."""


def _count(n: int, noun: str) -> str:
    plural = {"person": "people"}.get(noun, noun + "s")
    return f"{n} {noun if n == 1 else plural}"


def participant_kind(data: dict) -> str:
    """``simulated`` or ``person``, as the progress file records it.

    ``study run --headless`` sets ``simulated`` (a teacher decided every step); a participant in
    the app is a person.
    """
    return "simulated" if data.get("simulated") is True else "person"


def build_report(folder: str | Path, *, participants: str | None = None, correction: str = "holm") -> StudyReport:
    """Read the study in ``folder`` (the study's own folder, ``STUDIES_DIR/<study name>``) into a report.

    ``participants``: who is analysed — ``people``, ``simulated`` or ``all``; by default the
    people, or the simulated participants of a study without any person (every title says
    which). ``correction``: of the pairwise p-values, ``holm`` (the default), ``bonferroni`` or
    ``none``.

    Raises:
        UserError: if the folder is not a study folder or no participant selected completed a condition.
    """
    root = check_study_folder(folder)
    if participants is None:
        folder_kinds = _kinds(root)
        participants = "people" if "person" in folder_kinds.values() or not folder_kinds else "simulated"
    if participants not in SELECTIONS:
        raise UserError(f"participants must be one of {', '.join(SELECTIONS)}, not {participants!r}")
    if correction not in inference.CORRECTIONS:
        raise UserError(f"correction must be one of {', '.join(inference.CORRECTIONS)}, not {correction!r}")
    if not (root / STUDY_FILE).is_file():
        raise UserError(f"{root}: not a study folder (no {STUDY_FILE}; give STUDIES_DIR/<study name>)")
    registry = read_json(root / STUDY_FILE, STUDY_FORMAT)
    first = None
    rep = StudyReport(name=registry["name"], folder=root, conditions=list(registry["conditions"]), questions=[],
                      selection=participants, correction=correction)
    for path in participant_files(root):
        data = read_json(path, PROGRESS_FORMAT)
        pid = data["participant"]
        kind = participant_kind(data)
        rep.kinds[pid] = kind
        if participants != "all" and {"people": "person"}.get(participants, participants) != kind:
            continue
        if first is None:
            first = data
            rep.order_method = data.get("order_method")
        rep.participants.append(pid)
        rep.orders[pid] = list(data.get("order") or [])
        _read_participant(rep, path, data)
    if first is not None:
        rep.questions = [dict(q) for q in first.get("questions", [])]
    if not rep.values:
        left = rep.left_out
        hint = ", ".join(_count(v, "person" if k == "person" else "simulated participant") for k, v in left.items())
        if participants == "people":
            raise UserError(f"{root}: no person has completed a condition yet" +
                            (f" ({hint}: add --participants simulated or all)" if left else ""))
        raise UserError(f"{root}: no participant {'' if participants == 'all' else participants + ' '}"
                        f"has completed a condition yet" + (f" ({hint}: see --participants)" if left else ""))
    unbalanced = rep.balance()
    if unbalanced and rep.order_method == "latin":
        rep.warnings.append(f"{root}: {unbalanced}")
    return rep


def _kinds(root: Path) -> dict[str, str]:
    """Participant → kind, for every progress file of a study folder (empty if it is not one)."""
    if not (root / STUDY_FILE).is_file():
        return {}
    out = {}
    for path in participant_files(root):
        data = read_json(path, PROGRESS_FORMAT)
        out[data["participant"]] = participant_kind(data)
    return out


def _read_participant(rep: StudyReport, path: Path, data: dict) -> None:
    """Add one participant's completed conditions (and the sessions listed, not analysed) to ``rep``."""
    pid = data["participant"]
    known = {e["log"] for e in data["sessions"]} | {g["log"] for e in data["sessions"] for g in e["interrupted"]}
    for stray in sorted(path.parent.glob("*.jsonl")):  # cut off before the progress file named it
        if stray.name not in known:
            rep.interrupted.append({"participant": pid, "condition": None, "position": None,
                                    "log": f"{pid}/{stray.name}", "reason": "not in the progress file"})
    for entry in data["sessions"]:
        where = path.parent
        for gone in entry["interrupted"]:
            rep.interrupted.append({"participant": pid, "condition": entry["condition"],
                                    "position": entry["position"], "log": f"{pid}/{gone['log']}",
                                    "reason": gone["reason"]})
        if entry["status"] != DONE or not entry["log"]:
            continue
        log_path = where / entry["log"]
        if entry["condition"] == PRACTICE:
            rep.practice.append({"participant": pid, "log": f"{pid}/{entry['log']}"})
            continue
        short = cut_short(log_path)
        if short is not None:  # not a whole session: left out, listed as interrupted
            rep.warnings.append(f"{log_path}: {short}; left out")
            rep.interrupted.append({"participant": pid, "condition": entry["condition"],
                                    "position": entry["position"], "log": f"{pid}/{entry['log']}",
                                    "reason": short})
            continue
        try:
            log = read_log(log_path)
        except UserError as exc:
            rep.warnings.append(f"{exc}; left out")
            continue
        study = log.study or {}
        if study.get("participant") != pid or study.get("condition") != entry["condition"]:
            rep.warnings.append(f"{log_path}: its header is not {pid}'s {entry['condition']}; left out")
            continue
        m = session_metrics(log, with_policy=False)
        if m.episodes == 0:
            rep.warnings.append(f"{log_path}: no finished episode; left out")
            continue
        rep.values.setdefault(pid, {})[entry["condition"]] = {k: getattr(m, k) for k, _ in METRICS}
        rep.positions.setdefault(pid, {})[entry["condition"]] = entry["position"]
        rep.sessions.setdefault(pid, {})[entry["condition"]] = {"log": f"{pid}/{entry['log']}",
                                                                "config": log.config}
        if entry["answers"]:
            check, why = answers_check(data, entry, where)
            rep.answer_checks.append({"participant": pid, "condition": entry["condition"],
                                      "position": entry["position"], "check": check, "why": why})
            if check == FAILED:  # as a log whose chain breaks: said, and left out
                rep.warnings.append(f"{path}: the answers to {entry['condition']} fail their check ({why}); left out")
                continue
        if entry["answers"] is not None:
            rep.answers.setdefault(pid, {})[entry["condition"]] = entry["answers"]


# --- output ---------------------------------------------------------------------------------------
def _num(x: float | None, metric: str = "", *, diff: bool = False) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if metric in _SHARES:
        return f"{100 * x:+.1f} pp" if diff else f"{100 * x:.1f} %"
    return f"{x:.2f}" if abs(x) < 1000 else f"{x:,.0f}"


def _p(p: float | None) -> str:
    if p is None:
        return "—"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _ci(s: Summary, metric: str, *, diff: bool = False) -> str:
    if s.ci_low is None:
        return "—"
    return f"[{_num(s.ci_low, metric, diff=diff)}, {_num(s.ci_high, metric, diff=diff)}]"


def _cell(s: Summary, metric: str) -> str:
    if not s.n:
        return "—"
    if s.sd is None:
        return f"{_num(s.mean, metric)}  (n={s.n})"
    return f"{_num(s.mean, metric)} ± {_num(s.sd, metric)}  {_ci(s, metric)}  (n={s.n})"


def _label(metric: str) -> str:
    return dict(METRICS)[metric]


def who(rep: StudyReport) -> str:
    """Who the report analyses, as every table's title says it: ``12 people``, ``13 participants (…)``."""
    n = len(rep.participants)
    if rep.selection == "people":
        return _count(n, "person")
    if rep.selection == "simulated":
        return _count(n, "simulated participant")
    kinds = [rep.kinds.get(p) for p in rep.participants]
    people, simulated = kinds.count("person"), kinds.count("simulated")
    return f"{_count(n, 'participant')} ({_count(people, 'person')}, {simulated} simulated)"


CORRECTION_NAMES = {"holm": "Holm", "bonferroni": "Bonferroni"}


def correction_text(rep: StudyReport) -> str:
    """What was done to the pairwise p-values, for the paired table's title."""
    pairs = len(rep.conditions) * (len(rep.conditions) - 1) // 2
    if pairs <= 1:
        return "p-values uncorrected (one pair per metric)"
    if rep.correction == "none":
        return f"p-values uncorrected over the {pairs} pairs of each metric (--correction none)"
    return f"p-values {CORRECTION_NAMES[rep.correction]}-corrected over the {pairs} pairs of each metric"


Section = tuple[str, list[str], list[list[str]], list[str]]
"""``(title, headers, rows, notes)``."""


def _left_out_rows(what: str, labels: list[str]) -> list[str]:
    return [f"Left out, {what}: {'; '.join(labels)}."] if labels else []


def _per_condition_section(rep: StudyReport, measured: list[str]) -> Section:
    per = rep.per_condition()
    rows = [[_label(m), *[_cell(per[c][m], m) for c in rep.conditions]] for m in measured]
    notes = []
    gone = [_label(m) for m, _ in METRICS if m not in measured]
    if gone:
        notes.append(f"Not measured (no value in any session): {', '.join(gone)}.")
    for kind, n in rep.left_out.items():
        noun = "person" if kind == "person" else "simulated participant"
        notes.append(f"{_count(n, noun)} of the study left out (--participants all takes everyone).")
    if rep.selection == "simulated" and not rep.left_out:
        notes.append("The study has no person: its simulated participants (study run --headless) are analysed.")
    title = (f"Per condition — {who(rep)}, {len(rep.complete)} complete: mean ± sd [95 % t-interval] (n)")
    return title, ["metric", *rep.conditions], rows, notes


def _omnibus_section(rep: StudyReport, measured: list[str]) -> Section:
    rows, empty = [], []
    for t in rep.omnibus():
        if t.metric not in measured:
            continue
        if t.n == 0:
            empty.append(_label(t.metric))
            continue
        r = t.result
        rows.append([_label(t.metric), str(t.n), _num(r.chi2) if r else "—", str(r.df) if r else "—",
                     _p(r.p if r else None)])
    title = (f"Across the {len(rep.conditions)} conditions — {who(rep)}: {inference.FRIEDMAN_METHOD}, "
             "over the participants with every condition")
    return title, ["metric", "n", "chi²", "df", "p"], rows, _left_out_rows("no participant with every condition", empty)


def _paired_section(rep: StudyReport, measured: set[str]) -> Section:
    rows, empty = [], []
    for pr in rep.pairs():
        if pr.metric not in measured:
            continue
        if pr.diff.n == 0:
            empty.append(f"{pr.a} − {pr.b} {_label(pr.metric)}")
            continue
        dz_ci = "—" if pr.dz_low is None else f"[{_num(pr.dz_low)}, {_num(pr.dz_high)}]"
        rows.append([f"{pr.a} − {pr.b}", _label(pr.metric), str(pr.diff.n), _num(pr.diff.mean, pr.metric, diff=True),
                     _ci(pr.diff, pr.metric, diff=True), _p(pr.wilcoxon_p_adjusted), _p(pr.t_p_adjusted),
                     _num(pr.d_z), dz_ci])
    tag = f" ({CORRECTION_NAMES[rep.correction]})" if rep.correction in CORRECTION_NAMES and len(rep.conditions) > 2 \
        else ""
    notes = [f"Methods: {inference.WILCOXON_METHOD}; {inference.T_METHOD}; d_z = mean difference / sd of the "
             f"differences, its 95 % interval by the {inference.DZ_METHOD}. Differences are compared at "
             f"{inference.SIGNIFICANT_DIGITS} significant digits of the metric's largest value."]
    notes += _left_out_rows("no participant with both conditions", empty)
    title = f"Paired comparisons within participants — {who(rep)}: {correction_text(rep)}"
    return title, ["pair", "metric", "n", "mean diff", "95 % CI", f"Wilcoxon p{tag}", f"paired t p{tag}", "d_z",
                   "d_z 95 % CI"], rows, notes


def _order_section(rep: StudyReport, measured: list[str]) -> Section:
    order = rep.by_position()
    tests = {t.metric: t for t in rep.order_tests()}
    k = len(rep.conditions)
    rows = []
    for m in measured:
        t = tests[m]
        test = "—" if t.result is None else f"{_p(t.result.p)} (n={t.n})"
        rows.append([_label(m), *[f"{_num(order[m][pos].mean, m)} (n={order[m][pos].n})" for pos in range(1, k + 1)],
                     test])
    balance = rep.balance()
    notes = [f"Friedman p: {inference.FRIEDMAN_METHOD}, across the positions in place of the conditions, over "
             "the participants with a value at every position."]
    if balance:
        notes.append(f"Warning: {balance}.")
    title = f"Order effects — {who(rep)}: each metric by the position a condition was done at"
    return title, ["metric", *[f"position {pos}" for pos in range(1, k + 1)], "Friedman p"], rows, notes


def _questionnaire_section(rep: StudyReport) -> Section:
    rows, empty = [], []
    for q in rep.questionnaire():
        none = []
        for c in rep.conditions:
            s = q["per_condition"][c]
            if not s["n"]:
                none.append(c)
                continue
            counts = " ".join(f"{v}:{n}" for v, n in s["counts"].items())
            rows.append([q["text"], f"{q['low']}–{q['high']}", c, str(s["n"]), _num(s["mean"]), _num(s["sd"]),
                         _num(s["median"]), counts])
        if none:
            empty.append(f"{q['text']} ({', '.join(none)})")
    notes = _left_out_rows("no answers", empty)
    if empty and "simulated" in [rep.kinds.get(p) for p in rep.participants]:
        notes.append("Simulated participants answer no questions.")
    title = f"Questionnaire — {who(rep)}: each question on its own scale"
    return title, ["question", "scale", "condition", "n", "mean", "sd", "median", "answers"], rows, notes


def _answer_check_section(rep: StudyReport) -> Section:
    """The answers that are not verified against their digests, a row per participant and finding."""
    grouped: dict[tuple[str, str, str], list[str]] = {}
    for a in rep.answer_checks:
        if a["check"] != VERIFIED:
            grouped.setdefault((a["participant"], a["check"], a["why"]), []).append(a["condition"])
    rows = [[p, check, ", ".join(conditions), why] for (p, check, why), conditions in grouped.items()]
    counts = {k: sum(a["check"] == k for a in rep.answer_checks) for k in (VERIFIED, UNPROTECTED, FAILED)}
    notes = [f"Questionnaires: {len(rep.answer_checks)}; verified (they match their digest) {counts[VERIFIED]}, "
             f"unprotected (recorded before answer digests) {counts[UNPROTECTED]}, failed (left out of the "
             f"questionnaire's statistics) {counts[FAILED]}."]
    return (f"Questionnaire answers not verified — {who(rep)}: each condition's answers against their digest",
            ["participant", "check", "conditions", "why"], rows, notes)


def _per_participant_section(rep: StudyReport) -> Section:
    """Every session analysed, a row per participant and condition: its metrics and answers."""
    measured = rep.measured()
    checks = rep.checks()
    rows = []
    for p, c, values in rep.analysed():
        answers = rep.answers.get(p, {}).get(c)
        check = checks.get((p, c), "")
        shown_answers = ("left out" if check == FAILED else "—" if not answers
                         else " ".join("—" if a is None else str(a) for a in answers))
        config = rep.sessions.get(p, {}).get(c, {}).get("config")
        rows.append([p, rep.kinds.get(p, ""), c, str(rep.positions.get(p, {}).get(c, "—")),
                     "—" if config is None else str(config.seed), *[_num(values.get(m), m) for m in measured],
                     shown_answers, check or "—"])
    headers = ["participant", "kind", "condition", "position", "seed", *[_label(m) for m in measured], "answers",
               "answer check"]
    return f"Per participant — {who(rep)}: each session analysed", headers, rows, []


def sections(rep: StudyReport) -> list[Section]:
    """The report as titled tables of text, with notes: ``(title, headers, rows, notes)``."""
    measured = rep.measured()
    out = [_per_condition_section(rep, measured)]
    if len(rep.conditions) > 2:
        out.append(_omnibus_section(rep, measured))
    out += [_paired_section(rep, set(measured)), _order_section(rep, measured)]
    if rep.questions:
        out.append(_questionnaire_section(rep))
    if rep.answer_checks:
        out.append(_answer_check_section(rep))
    rows = [["interrupted", r["participant"], r["condition"] or "?", r["log"]] for r in rep.interrupted]
    rows += [["practice", r["participant"], PRACTICE, r["log"]] for r in rep.practice]
    out.append((f"Sessions listed, not analysed — {who(rep)} (logs in {rep.folder})",
                ["kind", "participant", "condition", "log"], rows, []))
    return out


def to_markdown(rep: StudyReport) -> str:
    """The report as Markdown."""
    lines = [f"# Study report: {shown(rep.name)}", ""]
    for title, headers, rows, notes in [*sections(rep), _per_participant_section(rep)]:
        headers = [shown(h) for h in headers]
        rows = [[shown(cell) for cell in row] for row in rows]
        lines += [f"## {shown(title)}", ""]
        if not rows:
            lines += ["none", ""]
        else:
            lines.append("| " + " | ".join(headers) + " |")
            lines.append("|" + "|".join("---" for _ in headers) + "|")
            lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
            lines.append("")
        lines += [line for note in notes for line in (shown(note), "")]
    return "\n".join(lines)


def methods(rep: StudyReport) -> dict:
    """The methods of the report's statistics, by name."""
    return {"interval": f"{LEVEL:.0%} t-interval of the mean", "wilcoxon": inference.WILCOXON_METHOD,
            "t": inference.T_METHOD, "d_z_interval": inference.DZ_METHOD, "omnibus": inference.FRIEDMAN_METHOD,
            "order": f"{inference.FRIEDMAN_METHOD}, across positions", "correction": rep.correction,
            "significant_digits": inference.SIGNIFICANT_DIGITS, "exact_max_n": inference.EXACT_MAX_N}


def to_dict(rep: StudyReport) -> dict:
    """The report as JSON-ready data (every number unrounded)."""
    return {
        "study": rep.name, "folder": str(rep.folder), "conditions": rep.conditions,
        "selection": rep.selection, "participants": rep.participants,
        "kinds": {p: rep.kinds[p] for p in rep.participants if p in rep.kinds}, "left_out": rep.left_out,
        "complete": rep.complete, "level": LEVEL, "interval": "t", "correction": rep.correction,
        "methods": methods(rep), "metrics": [m for m, _ in METRICS],
        "per_condition": {c: {m: s.as_dict() for m, s in v.items()} for c, v in rep.per_condition().items()},
        "omnibus": [t.as_dict() for t in rep.omnibus()],
        "paired": [p.as_dict() for p in rep.pairs()],
        "order": {m: {str(pos): s.as_dict() for pos, s in v.items()} for m, v in rep.by_position().items()},
        "order_tests": [t.as_dict() for t in rep.order_tests()],
        "order_method": rep.order_method, "first_positions": rep.first_positions(), "order_balance": rep.balance(),
        "questionnaire": rep.questionnaire(),
        "values": rep.values, "positions": rep.positions, "answer_checks": rep.answer_checks,
        "interrupted": rep.interrupted, "practice": rep.practice, "warnings": rep.warnings,
    }


def to_json(rep: StudyReport) -> str:
    """The report as JSON: texts as they are, every control or format character a JSON escape."""
    return shown_json(json.dumps(to_dict(rep), indent=2, ensure_ascii=False)) + "\n"


CSV_COLUMNS = ("section", "group", "metric", "n", "mean", "sd", "ci_low", "ci_high", "wilcoxon_p", "t_p", "d_z",
               "wilcoxon_p_adjusted", "t_p_adjusted", "d_z_ci_low", "d_z_ci_high", "chi2", "df", "p", "participants")


def to_csv(rep: StudyReport) -> str:
    """The report as one CSV table: a row per (section, group, metric); texts shown as text.

    Sections: ``condition``, ``paired``, ``omnibus`` (Friedman across the conditions),
    ``position``, ``position_test`` (Friedman across the positions), ``question``; the last
    column says who is analysed (``people``, ``simulated`` or ``all``).
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    empty = Summary(0, None, None, None, None)

    def row(section, group, metric, s: Summary, *rest):
        rest = rest + (None,) * (len(CSV_COLUMNS) - 9 - len(rest))
        w.writerow([shown(section), shown(group), shown(metric), s.n,
                    *("" if v is None else repr(v) for v in (s.mean, s.sd, s.ci_low, s.ci_high, *rest)),
                    rep.selection])

    for c, v in rep.per_condition().items():
        for m, s in v.items():
            row("condition", c, m, s)
    for p in rep.pairs():
        row("paired", f"{p.a}-{p.b}", p.metric, p.diff, p.wilcoxon_p, p.t_p, p.d_z, p.wilcoxon_p_adjusted,
            p.t_p_adjusted, p.dz_low, p.dz_high)
    for section, tests in (("omnibus", rep.omnibus()), ("position_test", rep.order_tests())):
        for t in tests:
            r = t.result
            row(section, "friedman", t.metric, replace(empty, n=t.n), *(None,) * 7,
                *((r.chi2, r.df, r.p) if r else (None, None, None)))
    for m, positions in rep.by_position().items():
        for pos, s in positions.items():
            row("position", str(pos), m, s)
    for q in rep.questionnaire():
        for c, given in q["per_condition"].items():
            row("question", c, q["text"],
                Summary(given["n"], given["mean"], given["sd"], given["ci_low"], given["ci_high"]))
    for check in (VERIFIED, UNPROTECTED, FAILED):
        for c in rep.conditions:
            n = sum(a["check"] == check and a["condition"] == c for a in rep.answer_checks)
            if n:
                row("answer_check", check, c, replace(empty, n=n))
    return buf.getvalue()


UNITS = {"success_rate": "per cent of episodes", "avg_total_reward": "reward per episode",
         "avg_steps": "steps per episode", "exploration_rate": "per cent of actions",
         "feedback": "decisions with feedback", "reject_share_of_decisions": "per cent of decisions",
         "reject_share_of_feedback": "per cent of feedback", "mean_response_ms": "ms"}
"""The y-axis label of each metric's panel (shares in per cent, as the tables give them)."""


def write_figures(rep: StudyReport, folder: str | Path, *, force: bool = False) -> list[Path]:
    """The figures ``study_metrics`` and ``order_effects`` as PNG and SVG (150 dpi, text as text) in ``folder``.

    ``study_metrics``: each participant's line across the conditions, and the mean with its
    interval; ``order_effects``: each metric by position. A panel per metric with a mean at two
    points or more; shares in per cent, as in the tables.
    """
    plt = _pyplot()
    written: list[Path] = []
    per = rep.per_condition()
    order = rep.by_position()
    x = np.arange(len(rep.conditions))
    for name in ("study_metrics", "order_effects"):
        columns = {m: [per[c][m] for c in rep.conditions] if name == "study_metrics" else list(order[m].values())
                   for m, _ in METRICS}
        shown_metrics = [m for m, _ in METRICS if sum(s.n > 0 for s in columns[m]) >= 2]
        gone = [_label(m) for m in rep.measured() if m not in shown_metrics]
        cols = min(4, max(1, len(shown_metrics)))
        rows = max(1, -(-len(shown_metrics) // cols))
        fig, axes = plt.subplots(rows, cols, figsize=(3.5 * cols, 3.0 * rows + 0.9), squeeze=False)
        for ax in list(axes.flat)[len(shown_metrics):]:
            ax.axis("off")
        for ax, m in zip(axes.flat, shown_metrics, strict=False):
            scale = 100.0 if m in _SHARES else 1.0
            if name == "study_metrics":
                for p in rep.participants:
                    ys = [rep.values.get(p, {}).get(c, {}).get(m) for c in rep.conditions]
                    ax.plot(x, [np.nan if y is None else y * scale for y in ys], color="0.75", lw=0.8, marker=".")
                ax.set_xticks(x, [shown(c) for c in rep.conditions], parse_math=False)
                ax.set_xlabel("condition")
            else:
                ax.set_xticks(x, [str(i + 1) for i in x])
                ax.set_xlabel("position")
            stats_ = columns[m]
            means = [np.nan if s.mean is None else s.mean * scale for s in stats_]
            lo = [0 if s.ci_low is None or s.mean is None else (s.mean - s.ci_low) * scale for s in stats_]
            hi = [0 if s.ci_high is None or s.mean is None else (s.ci_high - s.mean) * scale for s in stats_]
            ax.errorbar(x, means, yerr=[lo, hi], color="tab:blue", marker="o", capsize=4, lw=2)
            ax.set_title(_label(m), fontsize=10)
            ax.set_ylabel(UNITS[m])
            ax.set_xlim(-0.5, len(x) - 0.5)
            ax.grid(alpha=0.3)
        what = "per condition" if name == "study_metrics" else "by position"
        fig.suptitle(f"{shown(rep.name)}, {shown(who(rep))}: {what} (mean, 95 % t-interval)", parse_math=False)
        if gone:
            fig.text(0.5, 0.01, f"not drawn (a mean at one point or none): {', '.join(gone)}", ha="center",
                     fontsize=8)
        if not shown_metrics:
            axes.flat[0].text(0.5, 0.5, "no metric has a mean at two points", ha="center", va="center",
                              transform=axes.flat[0].transAxes)
        fig.tight_layout(rect=(0, 0.03 if gone else 0, 1, 1))
        for ext in ("png", "svg"):
            buf = io.BytesIO()
            with plt.rc_context({"svg.fonttype": "none"}):  # SVG text stays text, as compare's figures
                fig.savefig(buf, format=ext, dpi=150)
            path = Path(folder) / f"{name}.{ext}"
            write_atomic(path, buf.getvalue(), force=force)
            written.append(path)
        plt.close(fig)
    return written
