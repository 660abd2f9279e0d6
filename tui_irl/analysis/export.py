"""Writing a comparison: CSV, JSON and Markdown files, atomically and never over another file.

* **CSV** — tidy and self-contained: one row per run × metric, with the run's group and every
  field of its configuration: ``group, run, source``, the configuration's fields
  (:data:`CONFIG_COLUMNS`, from its declaration, :func:`~tui_irl.session.config.exported`:
  ``algo, mode, teacher, seed, preset``, the agent's numbers, ``max_steps, reward_size, layout,
  episodes`` (the budget), ``goal_reward, hazard_reward, step_reward, cell_size, name``), then
  ``finished_episodes, metric, unit, value`` (:data:`CSV_COLUMNS`). ``source`` is the log the
  run was read from, or ``sweep (no log)`` (:data:`NO_LOG`) for a sweep's run. ``layout`` is the
  built-in layout's name or ``custom-RxC-<hash>``; ``preset`` and ``name`` are empty when unset.
  ``unit`` says what ``value`` is measured in:
  ``fraction`` for every rate and share (0 to 1), ``reward``, ``steps``, ``decisions`` or ``ms``
  otherwise (:data:`~tui_irl.analysis.compare.UNITS`). ``value`` is empty where a metric does
  not apply, such as response time without a person. Then the group's 95 % interval of the
  metric's mean, the same on each of the group's rows: ``interval`` (its method: ``t`` below 30
  runs, ``bootstrap`` from 30, empty for one run and no interval), ``ci_low``, ``ci_high``.
  Other statistics are left to the reader's tools.
* **Per-episode CSV** (``--episodes-csv``) — long: one row per finished episode of every run, in
  the order of the CSV's runs: ``group, run, source`` as above (the three together name one
  run), the fields of the log's ``episode`` record (:data:`EPISODE_COLUMNS`): ``episode``
  (0-based), ``steps`` (executed), ``env_reward`` (the episode's return: its total environment
  reward, undiscounted), ``human_reward``, ``outcome`` (``goal``, ``hazard`` or ``timeout``),
  ``episode_epsilon`` (ε during the episode), ``explored`` (share of its steps that explored),
  ``feedback``, ``decisions``; then every configuration field as in the CSV. A runs × episodes
  matrix, what rliable's interval estimates and performance profiles take, is one pivot:
  ``df.pivot_table(index=["group", "run", "source"], columns="episode", values="env_reward")``.
* **JSON** — the tool and version, how runs were grouped (``group_by``, and ``pooled``: the
  settings in which the runs of a column still differ, empty for the default grouping), the
  interval rule and the bootstrap's seed and resamples, the row names and their units, and per
  group its label and key, the statistics of every metric (``n``, ``mean``, ``std``,
  ``interval``, ``ci_low``, ``ci_high``, ``iqm``; ``interval`` and the bounds null for one run),
  and its runs with their configurations and metrics.
* **Markdown** — the comparison table, one column per group, its header naming the interval's
  method: ``mean ± std [ci_low, ci_high]``, and the IQM from 5 runs.

In both CSVs numbers are written with ``repr`` (they read back as the same double) and texts
from a log or a file name as text (:func:`text_cell`: control characters escaped, a ``'``
before a first ``=``, ``+``, ``-`` or ``@``).
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import os
import stat as _stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from tui_irl.analysis.compare import ROWS, UNITS, Group, layout_name, metric_value, pooled_settings
from tui_irl.analysis.stats import BOOTSTRAP_MIN_RUNS, BOOTSTRAP_RESAMPLES, LEVEL, METHOD_LABELS, Stat, method
from tui_irl.base import atomic
from tui_irl.base.atomic import describe
from tui_irl.base.errors import UserError
from tui_irl.base.textsafe import shown
from tui_irl.base.version import __version__
from tui_irl.session.config import SessionConfig, exported
from tui_irl.session.records import RECORDS


def write_atomic(path: Path, data: bytes | Iterable[bytes], *, force: bool = False) -> None:
    """Write ``data`` (bytes, or chunks of them) to ``path`` all at once (:func:`tui_irl.base.atomic.write_atomic`).

    A reader sees the old file or the whole new one; the file gets the mode any new file of the
    user's gets, ``0o666`` less the umask. The folder is made if it is missing.

    Raises:
        UserError: if ``path`` exists and ``force`` is not set, or it cannot be written.
    """
    path = Path(path)
    check_writable(path, force=force)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic.write_atomic(path, data, replace=force)
    except FileExistsError:
        if path.parent.is_dir():  # the name was taken meanwhile: never overwrite
            raise UserError(f"{path} exists already; add --force to replace it") from None
        raise UserError(f"cannot write {path}: a file is in the way of its folder") from None
    except OSError as exc:
        raise UserError(f"cannot write {path}: {describe(exc)}") from None


def check_writable(path: Path, *, force: bool = False) -> None:
    """Refuse ``path`` as :func:`write_atomic` would if it is there now (a command checks before its work).

    Raises:
        UserError: if ``path`` is not a file, or is one and ``force`` is not set.
    """
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise UserError(f"cannot write {path}: {describe(exc)}") from None
    if not _stat.S_ISREG(mode):  # --force replaces files, never folders, FIFOs, devices or links
        raise UserError(f"{path} exists and is {_kind(mode)}, not a file; tui-irl replaces only files")
    if not force:
        raise UserError(f"{path} exists already; add --force to replace it")


def _kind(mode: int) -> str:
    if _stat.S_ISDIR(mode):
        return "a folder"
    if _stat.S_ISLNK(mode):
        return "a symbolic link"
    if _stat.S_ISFIFO(mode):
        return "a FIFO"
    if _stat.S_ISCHR(mode) or _stat.S_ISBLK(mode):
        return "a device"
    return "a special file"


INTERVALS = (f"{100 * LEVEL:.0f} % confidence interval of the mean: t-interval below {BOOTSTRAP_MIN_RUNS} runs, "
             f"percentile bootstrap from {BOOTSTRAP_MIN_RUNS}, none for one run")
"""What the tables' intervals are, in words."""


def method_label(n: int) -> str:
    """The interval's method for ``n`` runs, as a table names it (``no interval`` for one)."""
    name = method(n)
    return "no interval" if name is None else METHOD_LABELS[name]


def column_header(label: str, n: int, sep: str = " ") -> str:
    """A group's column header: its label, its runs and its intervals' method."""
    return f"{label}{sep}(n={n}, {method_label(n)})"


def cell(stat: Stat | None, kind: str, sep: str = " ", n: int | None = None) -> str:
    """``mean ± std [lo, hi]`` in the row's unit (a share as %); one run: just the value.

    ``n`` is the column's number of runs: a cell over fewer (a metric some runs lack) names its
    own number and method.
    """
    if stat is None:
        return "—"
    f = (lambda v: f"{100 * v:.1f}") if kind == "share" else (lambda v: f"{v:.2f}")
    unit = " %" if kind == "share" else ""
    own = "" if n is None or stat.n == n else f" (n={stat.n}, {method_label(stat.n)})"
    if stat.ci_low is None or stat.ci_high is None:
        return f"{f(stat.mean)}{unit}{own}"
    return f"{f(stat.mean)} ± {f(stat.std)}{unit}{sep}[{f(stat.ci_low)}, {f(stat.ci_high)}]{own}"


def iqm_cell(stat: Stat | None, kind: str) -> str:
    if stat is None or stat.iqm is None:
        return ""
    return f"{100 * stat.iqm:.1f} %" if kind == "share" else f"{stat.iqm:.2f}"


CONFIG_COLUMNS = exported()
"""The configuration's columns: the fields its declaration exports (:func:`~tui_irl.session.config.exported`)."""
CSV_COLUMNS = ("group", "run", "source", *CONFIG_COLUMNS, "finished_episodes", "metric", "unit", "value",
               "interval", "ci_low", "ci_high")
"""The CSV's header (see the module docstring)."""
EPISODE_FIELDS = tuple(name for name in RECORDS["episode"].fields if name != "type")
"""The fields of the log's ``episode`` record (:data:`~tui_irl.session.records.RECORDS`)."""
EPISODE_COLUMNS = tuple(f"episode_{name}" if name in CONFIG_COLUMNS else name for name in EPISODE_FIELDS)
"""Their columns: each field's name, ``episode_`` before one a configuration column has (``episode_epsilon``)."""
EPISODES_CSV_COLUMNS = ("group", "run", "source", *EPISODE_COLUMNS, *CONFIG_COLUMNS)
"""The per-episode CSV's header (see the module docstring)."""
NO_LOG = "sweep (no log)"
"""The ``source`` of a run that was not read from a log (a sweep's without ``--logs``)."""
_FORMULA_STARTS = ("=", "+", "-", "@")


def text_cell(value: object) -> str:
    """A text from a log or a file name as a CSV cell, shown as text.

    Control characters are escaped (:func:`~tui_irl.base.textsafe.shown`), and a ``'`` goes before a
    first ``=``, ``+``, ``-`` or ``@``, so that a spreadsheet never reads the cell as a formula.
    """
    text = shown(value)
    return "'" + text if text.startswith(_FORMULA_STARTS) else text


def config_cell(config: SessionConfig, name: str) -> object:
    """A configuration field as its CSV cell: numbers as Python writes them, the layout by name, texts as text."""
    value = getattr(config, name)
    if name == "layout":
        return layout_name(value)
    return _cell(value)


def _cell(value: object) -> object:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return text_cell(value) if isinstance(value, str) else value


def _run_cells(g: Group, r) -> list[object]:
    """The cells that say which run a row is of: its group, label and source."""
    return [text_cell(g.label), text_cell(r.label), NO_LOG if r.source is None else text_cell(r.source)]


def to_csv(groups: list[Group]) -> str:
    """The tidy CSV (see the module docstring)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for g in groups:
        for r in g.runs:
            run = [*_run_cells(g, r), *(config_cell(r.config, name) for name in CONFIG_COLUMNS),
                   r.metrics.episodes]
            for name, _, _ in ROWS:
                value = metric_value(r.metrics, name)
                st = g.stats.get(name)
                ci = ["", "", ""] if st is None or st.interval is None else [st.interval, repr(st.ci_low),
                                                                             repr(st.ci_high)]
                writer.writerow([*run, name, UNITS[name], "" if value is None else repr(value), *ci])
    return out.getvalue()


def episodes_csv(groups: list[Group]) -> Iterator[str]:
    """The per-episode CSV (see the module docstring), a run's rows at a time."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(EPISODES_CSV_COLUMNS)
    for g in groups:
        for r in g.runs:
            run = _run_cells(g, r)
            config = [config_cell(r.config, name) for name in CONFIG_COLUMNS]
            for rec in r.episode_records():
                writer.writerow([*run, *(_cell(rec.get(name)) for name in EPISODE_FIELDS), *config])
            yield out.getvalue()
            out.seek(0)
            out.truncate()
    yield out.getvalue()


def to_json(groups: list[Group], *, group_by: tuple[str, ...], seed: int) -> str:
    """The JSON document (see the module docstring)."""
    doc = {
        "tool": "tui-irl",
        "version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z"),
        "group_by": list(group_by) or ["session"],
        "pooled": pooled_settings(groups, group_by) if group_by else [],
        "intervals": {"level": LEVEL, "t": f"2 to {BOOTSTRAP_MIN_RUNS - 1} runs: mean ± t(0.975, n − 1) · sd / √n",
                      "bootstrap": f"from {BOOTSTRAP_MIN_RUNS} runs: percentile bootstrap of the mean",
                      "none": "one run: no interval"},
        "bootstrap": {"seed": seed, "resamples": BOOTSTRAP_RESAMPLES, "level": LEVEL},
        "metrics": [name for name, _, _ in ROWS],
        "units": {name: UNITS[name] for name, _, _ in ROWS},
        "groups": [
            {
                "label": g.label,
                "key": g.key,
                "n": g.n,
                "stats": {name: (None if st is None else st.as_dict()) for name, st in g.stats.items()},
                "runs": [
                    {"label": r.label, "source": r.source, "config": r.config.to_dict(),
                     "metrics": {name: metric_value(r.metrics, name) for name, _, _ in ROWS},
                     "steps_per_episode": r.metrics.steps_per_episode,
                     "reward_per_episode": r.metrics.reward_per_episode,
                     "mean_q": r.metrics.mean_q}
                    for r in g.runs
                ],
            }
            for g in groups
        ],
    }
    return json.dumps(doc, indent=1) + "\n"


def to_markdown(groups: list[Group], *, note: str | None = None) -> str:
    """The comparison table in Markdown; ``note`` (what the columns are) goes under it."""
    labels = [shown(g.label) for g in groups]  # a run's label is its log's file name
    head = "| Metric | " + " | ".join(column_header(label, g.n) for label, g in zip(labels, groups, strict=True)) + " |"
    rule = "|---|" + "---|" * len(groups)
    lines = [head, rule]
    for name, label, kind in ROWS:
        lines.append(f"| {label} | " + " | ".join(cell(g.stats[name], kind, n=g.n) for g in groups) + " |")
    if any(g.n >= 5 for g in groups):
        lines.append("")
        lines.append("| IQM | " + " | ".join(labels) + " |")
        lines.append(rule)
        for name, label, kind in ROWS:
            lines.append(f"| {label} | " + " | ".join(iqm_cell(g.stats[name], kind) for g in groups) + " |")
    lines.append("")
    if note:
        lines.append(shown(note))
        lines.append("")
    lines.append(f"Cells: mean ± standard deviation [{INTERVALS}].")
    return "\n".join(lines) + "\n"
