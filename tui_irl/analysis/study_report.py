"""The report of a study: conditions compared within participants, at small n.

:func:`build_report` reads a study folder (see :mod:`tui_irl.session.study`): each participant's
progress file names the log of every condition they completed; those logs are measured as
``compare`` measures a session (the reference study's Table 2 and the human effort). Practice
sessions and interrupted sessions are listed, never analysed.

Statistics (scipy):

* per condition, across participants: n, mean, sd and the 95 % **t-interval** of the mean
  (``mean ± t₀.₉₇₅,ₙ₋₁ · sd / √n``), which keeps its coverage at small n far better than the
  percentile bootstrap (``benchmarks/bench_study_coverage.py`` measures both; the README has
  the figures);
* every pair of conditions, within participants (those who completed both): the mean
  difference with its paired t-interval, the Wilcoxon signed-rank p-value
  (``scipy.stats.wilcoxon``, two-sided, zero differences dropped), the paired t-test p-value
  (``scipy.stats.ttest_rel``) and Cohen's d_z (mean difference / sd of the differences). The
  p-values are not corrected for multiple comparisons;
* order effects: each metric by the position at which a condition was done;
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
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

from tui_irl.analysis.export import write_atomic
from tui_irl.analysis.metrics import session_metrics
from tui_irl.errors import UserError
from tui_irl.session.log import read_log
from tui_irl.session.study import (
    DONE,
    PRACTICE,
    PROGRESS_FORMAT,
    STUDY_FILE,
    STUDY_FORMAT,
    cut_short,
    participant_files,
    read_json,
)
from tui_irl.textsafe import shown, shown_json

LEVEL = 0.95
METRICS: tuple[tuple[str, str], ...] = (
    ("success_rate", "success rate"),
    ("avg_total_reward", "avg total reward"),
    ("avg_steps", "avg steps / episode"),
    ("exploration_rate", "exploration rate"),
    ("feedback", "feedback given"),
    ("reject_share", "reject share"),
    ("mean_response_ms", "mean response (ms)"),
)
"""The Table 2 metrics, then the human effort, as (SessionMetrics field, label)."""
_SHARES = {"success_rate", "exploration_rate", "reject_share"}


def t_interval(values, level: float = LEVEL) -> tuple[float, float] | None:
    """The t-interval of the mean of ``values`` (None for fewer than two values)."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return None
    mean, sd = float(x.mean()), float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1)) * sd / math.sqrt(x.size)
    return mean - half, mean + half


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
    """Condition ``a`` minus condition ``b`` within participants, for one metric."""

    a: str
    b: str
    metric: str
    diff: Summary
    wilcoxon_p: float | None
    t_p: float | None
    d_z: float | None

    def as_dict(self) -> dict:
        diff = {f"diff_{k}": v for k, v in self.diff.as_dict().items()}
        return {"a": self.a, "b": self.b, "metric": self.metric, **diff,
                "wilcoxon_p": self.wilcoxon_p, "t_p": self.t_p, "d_z": self.d_z}


def paired(a: str, b: str, metric: str, x, y) -> Paired:
    """The paired comparison of ``x`` (condition ``a``) and ``y`` (``b``), participant by participant."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    d = x - y
    summary = Summary.of(d)
    wp = tp = dz = None
    if d.size >= 2:
        sd = float(d.std(ddof=1))
        if np.any(d != 0):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                wp = float(stats.wilcoxon(x, y).pvalue)
        if sd > 0:
            tp = float(stats.ttest_rel(x, y).pvalue)
            dz = float(d.mean()) / sd
    return Paired(a, b, metric, summary, wp, tp, dz)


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
    interrupted: list[dict] = field(default_factory=list)
    practice: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def complete(self) -> list[str]:
        """Participants who completed every condition."""
        return [p for p in self.participants if len(self.values.get(p, {})) == len(self.conditions)]

    def metric_values(self, condition: str, metric: str) -> list:
        return [self.values[p][condition][metric] for p in self.participants if condition in self.values.get(p, {})]

    def measured(self) -> list[str]:
        """The metrics with a value in some session (response times need a person)."""
        return [m for m, _ in METRICS if any(v is not None for p in self.values.values() for c in p.values()
                                              for k, v in c.items() if k == m)]

    def per_condition(self) -> dict[str, dict[str, Summary]]:
        return {c: {m: Summary.of(self.metric_values(c, m)) for m, _ in METRICS} for c in self.conditions}

    def pairs(self) -> list[Paired]:
        out = []
        for a, b in itertools.combinations(self.conditions, 2):
            both = [p for p in self.participants if {a, b} <= set(self.values.get(p, {}))]
            for m, _ in METRICS:
                xs = [(self.values[p][a][m], self.values[p][b][m]) for p in both]
                xs = [(x, y) for x, y in xs if x is not None and y is not None]
                out.append(paired(a, b, m, [x for x, _ in xs], [y for _, y in xs]))
        return out

    def by_position(self) -> dict[str, dict[int, Summary]]:
        k = len(self.conditions)
        out: dict[str, dict[int, Summary]] = {}
        for m, _ in METRICS:
            out[m] = {}
            for pos in range(1, k + 1):
                vals = [self.values[p][c][m] for p in self.participants for c, at in self.positions.get(p, {}).items()
                        if at == pos and c in self.values.get(p, {})]
                out[m][pos] = Summary.of(vals)
        return out

    def questionnaire(self) -> list[dict]:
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


def build_report(folder: str | Path) -> StudyReport:
    """Read a study folder into a :class:`StudyReport`.

    Raises:
        UserError: if the folder is not a study folder or holds no completed condition.
    """
    root = Path(folder)
    if not (root / STUDY_FILE).is_file():
        raise UserError(f"{root}: not a study folder (no {STUDY_FILE}; give STUDIES_DIR/<study name>)")
    registry = read_json(root / STUDY_FILE, STUDY_FORMAT)
    first = None
    rep = StudyReport(name=registry["name"], folder=root, conditions=list(registry["conditions"]), questions=[])
    for path in participant_files(root):
        data = read_json(path, PROGRESS_FORMAT)
        pid = data["participant"]
        if first is None:
            first = data
        rep.participants.append(pid)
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
            m = session_metrics(log)
            if m.episodes == 0:
                rep.warnings.append(f"{log_path}: no finished episode; left out")
                continue
            rep.values.setdefault(pid, {})[entry["condition"]] = {k: getattr(m, k) for k, _ in METRICS}
            rep.positions.setdefault(pid, {})[entry["condition"]] = entry["position"]
            if entry["answers"] is not None:
                rep.answers.setdefault(pid, {})[entry["condition"]] = entry["answers"]
    if first is not None:
        rep.questions = [dict(q) for q in first.get("questions", [])]
    if not rep.values:
        raise UserError(f"{root}: no participant has completed a condition yet")
    return rep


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
        return _num(s.mean, metric)
    return f"{_num(s.mean, metric)} ± {_num(s.sd, metric)}  {_ci(s, metric)}"


def _label(metric: str) -> str:
    return dict(METRICS)[metric]


def sections(rep: StudyReport) -> list[tuple[str, list[str], list[list[str]]]]:
    """The report as titled tables of text: ``(title, headers, rows)``."""
    out = []
    per = rep.per_condition()
    measured = set(rep.measured())
    headers = ["metric", *[f"{c} (n={per[c]['success_rate'].n})" for c in rep.conditions]]
    rows = []
    for m, label in METRICS:
        if m not in measured:
            continue
        rows.append([label, *[_cell(per[c][m], m) for c in rep.conditions]])
    n = len(rep.participants)
    out.append((f"Per condition: mean ± sd [95 % t-interval], {n} participant{'s' if n != 1 else ''}, "
                f"{len(rep.complete)} complete", headers, rows))
    rows = []
    for pr in rep.pairs():
        if pr.metric not in measured:
            continue
        rows.append([f"{pr.a} − {pr.b}", _label(pr.metric), str(pr.diff.n), _num(pr.diff.mean, pr.metric, diff=True),
                     _ci(pr.diff, pr.metric, diff=True), _p(pr.wilcoxon_p), _p(pr.t_p), _num(pr.d_z)])
    out.append(("Paired comparisons within participants (uncorrected p-values)",
                ["pair", "metric", "n", "mean diff", "95 % CI", "Wilcoxon p", "paired t p", "d_z"], rows))
    order = rep.by_position()
    k = len(rep.conditions)
    rows = [[label, *[f"{_num(order[m][pos].mean, m)} (n={order[m][pos].n})" for pos in range(1, k + 1)]]
            for m, label in METRICS if m in measured]
    out.append(("Order effects: each metric by the position a condition was done at", ["metric",
                *[f"position {pos}" for pos in range(1, k + 1)]], rows))
    if rep.questions:
        rows = []
        for q in rep.questionnaire():
            for c in rep.conditions:
                s = q["per_condition"][c]
                counts = " ".join(f"{v}:{n}" for v, n in s["counts"].items())
                rows.append([q["text"], c, str(s["n"]), _num(s["mean"]), _num(s["sd"]), _num(s["median"]),
                             counts if s["n"] else "—"])
        out.append((f"Questionnaire (scale {rep.questions[0]['low']}–{rep.questions[0]['high']})",
                    ["question", "condition", "n", "mean", "sd", "median", "answers"], rows))
    rows = [["interrupted", r["participant"], r["condition"] or "?", r["log"]] for r in rep.interrupted]
    rows += [["practice", r["participant"], PRACTICE, r["log"]] for r in rep.practice]
    out.append((f"Sessions listed, not analysed (logs in {rep.folder})", ["kind", "participant", "condition", "log"],
                rows))
    return out


def to_markdown(rep: StudyReport) -> str:
    """The report as Markdown."""
    lines = [f"# Study report: {shown(rep.name)}", ""]
    for title, headers, rows in sections(rep):
        headers = [shown(h) for h in headers]
        rows = [[shown(cell) for cell in row] for row in rows]
        lines += [f"## {shown(title)}", ""]
        if not rows:
            lines += ["none", ""]
            continue
        lines.append("| " + " | ".join(headers) + " |")
        lines.append("|" + "|".join("---" for _ in headers) + "|")
        lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
        lines.append("")
    return "\n".join(lines)


def to_dict(rep: StudyReport) -> dict:
    """The report as JSON-ready data (every number unrounded)."""
    return {
        "study": rep.name, "folder": str(rep.folder), "conditions": rep.conditions,
        "participants": rep.participants, "complete": rep.complete, "level": LEVEL,
        "interval": "t", "metrics": [m for m, _ in METRICS],
        "per_condition": {c: {m: s.as_dict() for m, s in v.items()} for c, v in rep.per_condition().items()},
        "paired": [p.as_dict() for p in rep.pairs()],
        "order": {m: {str(pos): s.as_dict() for pos, s in v.items()} for m, v in rep.by_position().items()},
        "questionnaire": rep.questionnaire(),
        "values": rep.values, "positions": rep.positions,
        "interrupted": rep.interrupted, "practice": rep.practice, "warnings": rep.warnings,
    }


def to_json(rep: StudyReport) -> str:
    """The report as JSON: texts as they are, every control or format character a JSON escape."""
    return shown_json(json.dumps(to_dict(rep), indent=2, ensure_ascii=False)) + "\n"


def to_csv(rep: StudyReport) -> str:
    """The report as one CSV table: a row per (section, group, metric); texts shown as text."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["section", "group", "metric", "n", "mean", "sd", "ci_low", "ci_high", "wilcoxon_p", "t_p", "d_z"])

    def row(section, group, metric, s: Summary, *rest):
        w.writerow([shown(section), shown(group), shown(metric), s.n, *("" if v is None else repr(v) for v in
                                                    (s.mean, s.sd, s.ci_low, s.ci_high, *rest))])

    for c, v in rep.per_condition().items():
        for m, s in v.items():
            row("condition", c, m, s, None, None, None)
    for p in rep.pairs():
        row("paired", f"{p.a}-{p.b}", p.metric, p.diff, p.wilcoxon_p, p.t_p, p.d_z)
    for m, v in rep.by_position().items():
        for pos, s in v.items():
            row("position", str(pos), m, s, None, None, None)
    for q in rep.questionnaire():
        for c, s in q["per_condition"].items():
            row("question", c, q["text"], Summary(s["n"], s["mean"], s["sd"], s["ci_low"], s["ci_high"]),
                None, None, None)
    return buf.getvalue()


def write_figures(rep: StudyReport, folder: str | Path, *, force: bool = False) -> list[Path]:
    """The figures ``study_metrics`` and ``order_effects`` as PNG and SVG in ``folder``.

    ``study_metrics``: each participant's line across the conditions, and the mean with its
    interval; ``order_effects``: each metric by position.
    """
    from tui_irl.analysis.figures import _pyplot

    plt = _pyplot()
    written: list[Path] = []
    per = rep.per_condition()
    order = rep.by_position()
    x = np.arange(len(rep.conditions))
    for name in ("study_metrics", "order_effects"):
        fig, axes = plt.subplots(2, 4, figsize=(14, 6.5))
        for ax, (m, label) in zip(axes.flat, METRICS, strict=False):
            if name == "study_metrics":
                for p in rep.participants:
                    ys = [rep.values.get(p, {}).get(c, {}).get(m) for c in rep.conditions]
                    ys = [np.nan if y is None else y for y in ys]
                    ax.plot(x, ys, color="0.75", lw=0.8, marker=".")
                stats_ = [per[c][m] for c in rep.conditions]
                ax.set_xticks(x, [shown(c) for c in rep.conditions], parse_math=False)
            else:
                stats_ = list(order[m].values())
                ax.set_xticks(x, [f"pos {i + 1}" for i in x])
            means = [np.nan if s.mean is None else s.mean for s in stats_]
            lo = [0 if s.ci_low is None else s.mean - s.ci_low for s in stats_]
            hi = [0 if s.ci_high is None else s.ci_high - s.mean for s in stats_]
            ax.errorbar(x, means, yerr=[lo, hi], color="tab:blue", marker="o", capsize=4, lw=2)
            ax.set_title(label, fontsize=10)
            if all(s.n == 0 for s in stats_):
                ax.text(0.5, 0.5, "no values (no person decided)", ha="center", va="center", transform=ax.transAxes)
            ax.set_xlim(-0.5, len(x) - 0.5)
        axes.flat[-1].axis("off")
        fig.suptitle(f"{shown(rep.name)}: {'per condition' if name == 'study_metrics' else 'by position'} "
                     "(mean, 95 % t-interval)", parse_math=False)
        fig.tight_layout()
        for ext in ("png", "svg"):
            buf = io.BytesIO()
            fig.savefig(buf, format=ext, dpi=110)
            path = Path(folder) / f"{name}.{ext}"
            write_atomic(path, buf.getvalue(), force=force)
            written.append(path)
        plt.close(fig)
    return written
