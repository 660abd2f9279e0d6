"""Terminal renderings (rich) of metrics and comparisons, shared by the command line and the app."""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

from rich.console import Console
from rich.table import Table
from rich.text import Text

from tui_irl.base.textsafe import shown

if TYPE_CHECKING:  # annotations only: the app's first screen does without the metrics
    from rich.progress import Progress, ProgressColumn, TaskID

    from tui_irl.analysis.metrics import SessionMetrics


def plain(value: object) -> Text:
    """Text from outside (a log, a layout, a file name) for rich: controls escaped, no markup."""
    return Text(shown(value))


def pct(x: float) -> str:
    """A share as a percentage with one decimal."""
    return f"{100 * x:.1f} %"


def metric_rows(m: SessionMetrics) -> list[tuple[str, str]]:
    """Label and value of every figure in the summary, Table 2 first."""
    rows = [
        ("Average total reward per episode", f"{m.avg_total_reward:.2f}"),
        ("Success rate", pct(m.success_rate)),
        ("Average steps per episode", f"{m.avg_steps:.2f}"),
        ("Exploration rate", pct(m.exploration_rate)),
        ("Episodes (goal / hazard / timeout)",
         f"{m.episodes} ({pct(m.success_rate)} / {pct(m.hazard_rate)} / {pct(m.timeout_rate)})"),
        ("Feedback given", f"{m.feedback} of {m.decisions} decisions"),
        ("Rejected, of all decisions", f"{m.rejects} ({pct(m.reject_share_of_decisions)})"),
        ("Rejected, of feedback given", "—" if m.reject_share_of_feedback is None
         else pct(m.reject_share_of_feedback)),
        ("Human reward given", f"{m.total_human_reward:+.1f}"),
        ("Decisions by a person", str(m.human_decisions)),
        ("Mean response time", "—" if m.mean_response_ms is None else f"{m.mean_response_ms:.0f} ms"),
        ("Undone steps", str(m.undos)),
        mean_q_row(m.mean_q),
    ]
    if m.policy is not None:
        rows.append(("Greedy: success, ties at random", pct(m.policy.expected_success)))
        rows.append(("Greedy: optimal cells", pct(m.policy.optimal_share)))
    return rows


def mean_q_row(means) -> tuple[str, str]:
    """The summary's mean Q per action, with one factor named in the label (``×10⁻³``).

    As the app's table and charts write Q: at α = 0.001 four fixed decimals read ``-0.0001`` or
    ``-0.0000``. Two decimals of the factor keep the row within 80 columns.
    """
    # start-up time: the command line's tables load the app's numbers only when used
    from tui_irl.app.numbers import scale_for

    scale = scale_for(means)
    label = "Mean Q (up, down, left, right)" + (f", {scale.note}" if scale.note else "")
    return label, ", ".join(scale.text(v, 0, 2).strip() for v in means)


def summary_table(m: SessionMetrics, title: str) -> Table:
    """The session summary: the study's Table 2 metrics, then human effort and policy quality.

    ``title`` is shown as text (it names a log and its configuration), never read as markup.
    """
    table = Table(title=plain(title), title_justify="left", show_header=True, header_style="bold")
    table.add_column("Metric")
    table.add_column("Value", justify="right")
    rows = metric_rows(m)
    for i, (label, value) in enumerate(rows):
        table.add_row(label, value, end_section=i == 3)
    return table


def session_title(config) -> str:
    """A one-line description of a session's configuration."""
    algo = "Q-learning" if config.algo == "q" else "SARSA"
    text = f"{algo}, mode {config.mode}, teacher {config.teacher}, seed {config.seed}"
    if config.preset:
        text += f", preset {config.preset}"
    return text


class _Console(Console):
    """rich's console, but a reader that went away is an error for the command line to handle."""

    def on_broken_pipe(self) -> None:  # rich's own exits with status 1
        self.quiet = True
        raise BrokenPipeError


class _NoBar:
    """A progress bar that draws nothing (rich before 13.4 writes a blank line even when disabled)."""

    def __enter__(self) -> _NoBar:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def add_task(self, *args, **kwargs) -> TaskID:
        from rich.progress import TaskID  # start-up time: the first screen loads rich's tables only

        return TaskID(0)

    def update(self, *args, **kwargs) -> None:
        return None


def progress_bar(*columns: str | ProgressColumn, console: Console, enabled: bool = True) -> Progress | _NoBar:
    """A transient rich progress bar on ``console``, drawn only on a terminal and when enabled.

    Off a terminal (a script's log, a pipe) there is no bar: nothing to animate, and no blank
    line left where it would have been.
    """
    if not enabled or not console.is_terminal:
        return _NoBar()
    from rich.progress import Progress  # start-up time: the first screen loads rich's tables only

    return Progress(*columns, console=console, transient=True)


def spinner(message: str, *, enabled: bool = True):
    """A spinner with ``message`` (shown as text) on stderr while long work runs, on a terminal only."""
    err = console(stderr=True)
    if not enabled or not err.is_terminal:
        return contextlib.nullcontext()
    return err.status(plain(message))


def natural_width(out: Console, renderable) -> int:
    """The width ``renderable`` takes on ``out`` when nothing in it wraps or folds."""
    from rich.measure import Measurement  # start-up time: the first screen loads rich's tables only

    unbounded = out.options.update_width(1 << 20)  # within the console's width, the measure stops at it
    return Measurement.get(out, unbounded, renderable).maximum


def console(stderr: bool = False) -> Console:
    """A rich console that respects NO_COLOR and a non-terminal output.

    A closed pipe (``| head``) raises :class:`BrokenPipeError`, which ``tui-irl`` ends with
    status 141 and no message, as ``cat`` does.
    """
    return _Console(stderr=stderr, highlight=False)


def comparison_table(groups, title: str = "Comparison") -> Table:
    """The comparison, one column per group: mean ± std [95 % CI], and the IQM from 5 runs.

    Each column's header names its intervals' method (t-interval below 30 runs, percentile
    bootstrap from 30, none for one run).

    Group labels come from the logs: they are shown as text, never read as markup.
    """
    from tui_irl.analysis.compare import ROWS  # start-up time: the app's first screen does without the analysis

    # start-up time: the app's first screen does without the analysis
    from tui_irl.analysis.export import INTERVALS, cell, column_header, iqm_cell

    table = Table(title=plain(title), title_justify="left", header_style="bold")
    table.add_column("Metric")
    for g in groups:
        table.add_column(Text(column_header(shown(g.label), g.n, "\n")), justify="right")
    for i, (name, label, kind) in enumerate(ROWS):
        table.add_row(label, *(cell(g.stats[name], kind, "\n", g.n) for g in groups), end_section=i == 3)
    if any(g.n >= 5 for g in groups):
        table.add_section()
        for name, label, kind in ROWS[:4]:
            table.add_row(f"IQM: {label.lower()}", *(iqm_cell(g.stats[name], kind) for g in groups))
    table.caption = f"mean ± standard deviation [{INTERVALS}]"
    return table
