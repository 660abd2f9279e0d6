"""Comparing sessions: runs, groups of runs, and the rows of the comparison table.

A *run* is one session's metrics with its configuration (from a log, or one agent of a sweep).
Runs that share the values of the ``group_by`` fields — by default algorithm, feedback mode,
teacher and every other setting in which runs alike in those three differ (:func:`default_group_by`:
runs of α = 0.001 and α = 0.5 are two columns, labelled ``… · alpha 0.001`` and ``… · alpha 0.5``)
— form a *group*; each group is a column of the comparison, with the mean, standard
deviation, 95 % confidence interval of the mean (none for one run, the t-interval below 30 runs,
a seeded percentile bootstrap from 30: :func:`~tui_irl.analysis.stats.interval`) and (from 5
runs) interquartile mean of every metric. Grouping by ``session`` gives one column per run,
labelled with what the run is (:func:`run_name`: algorithm, mode, teacher, seed), plus its file
name where two are alike.

A branch (a log whose header names a parent log) begins with its parent's records up to the
branch point: compared with its parent, those episodes count twice. :func:`branch_warnings` says
so for every branch whose parent is among the runs.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from tui_irl.analysis.metrics import SessionMetrics, session_metrics
from tui_irl.analysis.stats import Stat, describe
from tui_irl.base.errors import UserError
from tui_irl.core.layout import Layout, LayoutError, builtin_layouts, load_layout
from tui_irl.session.config import SessionConfig
from tui_irl.session.log import SessionLog

DEFAULT_GROUP_BY = ("algo", "mode", "teacher")
GROUP_FIELDS = tuple(f.name for f in dataclasses.fields(SessionConfig) if f.name not in ("seed", "cell_size"))
"""Configuration fields a comparison can group by (``session`` gives one column per run)."""
_FLOAT_FIELDS = frozenset(f.name for f in dataclasses.fields(SessionConfig) if isinstance(f.default, float))
LABEL_FIELDS = ("preset", "name")
"""Fields that name a run rather than set it up: the default grouping does not split on them."""

ROWS: tuple[tuple[str, str, str], ...] = (
    ("avg_total_reward", "Average total reward per episode", "number"),
    ("success_rate", "Success rate", "share"),
    ("avg_steps", "Average steps per episode", "number"),
    ("exploration_rate", "Exploration rate", "share"),
    ("hazard_rate", "Hazard rate", "share"),
    ("timeout_rate", "Timeout rate", "share"),
    ("feedback", "Feedback given (decisions)", "number"),
    ("reject_share_of_decisions", "Rejected, of all decisions", "share"),
    ("reject_share_of_feedback", "Rejected, of feedback given", "share"),
    ("mean_response_ms", "Mean response time (ms)", "number"),
    ("total_human_reward", "Human reward given", "number"),
    ("policy_expected_success", "Greedy: success, ties at random", "share"),
    ("policy_optimal", "Greedy: optimal cells", "share"),
)
"""The comparison's rows: metric name, label, and whether it is a share (shown as %)."""
TABLE2_ROWS = ROWS[:4]

UNITS: dict[str, str] = {
    "avg_total_reward": "reward",
    "success_rate": "fraction",
    "avg_steps": "steps",
    "exploration_rate": "fraction",
    "hazard_rate": "fraction",
    "timeout_rate": "fraction",
    "feedback": "decisions",
    "reject_share_of_decisions": "fraction",
    "reject_share_of_feedback": "fraction",
    "mean_response_ms": "ms",
    "total_human_reward": "reward",
    "policy_expected_success": "fraction",
    "policy_optimal": "fraction",
}
"""The unit of every row's value in the files: ``fraction`` for rates and shares (0 to 1, not
per cent), else what is counted or measured."""


def layout_name(layout: Layout) -> str:
    """The built-in name of a layout (``paper``, ``shelves-6x6``, …), else ``custom-RxC-<hash>``.

    The hash (the first 8 hex digits of the SHA-256 of the layout's JSON) tells different custom
    layouts of the same size apart.
    """
    return _layout_dict_name(layout.to_dict())


def _layout_dict_name(data: dict) -> str:
    """:func:`layout_name` of a layout's ``to_dict()``."""
    for name, known in _builtin_layouts().items():
        if known == data:
            return name
    digest = hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:8]
    return f"custom-{data['rows']}x{data['cols']}-{digest}"


@functools.cache
def _builtin_layouts() -> dict[str, dict]:
    out = {}
    for name in builtin_layouts():
        try:
            out[name] = load_layout(name).to_dict()
        except LayoutError:
            continue
    return out


def run_name(config: SessionConfig) -> str:
    """What a run is, in words: algorithm, mode, teacher, seed, and its name if it has one."""
    parts = [_key_label("algo", config.algo), config.mode, config.teacher, f"seed {config.seed}"]
    if config.name:
        parts.append(config.name)
    return " · ".join(parts)


def metric_value(m: SessionMetrics, name: str) -> float | None:
    """The value of row ``name`` for one run (None where it does not apply)."""
    if name == "policy_expected_success":
        return None if m.policy is None else m.policy.expected_success
    if name == "policy_optimal":
        return None if m.policy is None else m.policy.optimal_share
    value = getattr(m, name)
    return None if value is None else float(value)


@dataclass
class Run:
    """One run: a session's configuration and metrics."""

    label: str
    config: SessionConfig
    metrics: SessionMetrics
    source: str | None = None
    """The log it was read from, or None (a sweep's run)."""
    parent: dict | None = None
    """For a branch, its log header's ``parent``: ``{"log": path, "step": n, "frame": f}``."""
    episode_records: Callable[[], list[dict]] = list
    """Its finished episodes as the log's ``episode`` records, made when asked (a sweep's from its arrays)."""


@dataclass
class Group:
    """A column of the comparison."""

    label: str
    key: dict
    """The grouped configuration values (empty when grouping by session)."""
    runs: list[Run]
    stats: dict[str, Stat | None] = field(default_factory=dict)
    """Per row: the statistics over the runs that have a value (None if none has)."""

    @property
    def n(self) -> int:
        return len(self.runs)


def run_from_log(log: SessionLog) -> Run:
    """A run from a session log: its configuration and :func:`~tui_irl.analysis.metrics.session_metrics`.

    The label is the log's file name without ``.jsonl``; ``source`` its path.
    """
    episodes = log.episodes
    return Run(label=log.path.stem, config=log.config, metrics=session_metrics(log), source=str(log.path),
               parent=log.parent, episode_records=lambda: episodes)


def as_run(run: Run | SessionLog) -> Run:
    """``run`` itself, or the run of a session log (:func:`run_from_log`).

    Raises:
        TypeError: for anything else (a path: read it with ``read_log`` first).
    """
    if isinstance(run, Run):
        return run
    if isinstance(run, SessionLog):
        return run_from_log(run)
    raise TypeError(f"compare takes runs or session logs (read_log(path)), not {type(run).__name__}")


def _key_value(config: SessionConfig, name: str):
    value = getattr(config, name)
    if name == "layout":
        return value.to_dict()
    if name in _FLOAT_FIELDS and isinstance(value, (int, float)):
        return float(value) + 0.0  # 1 and 1.0, -0.0 and 0.0: one setting, one label
    return value


def default_group_by(runs: list[Run]) -> tuple[str, ...]:
    """Algorithm, mode and teacher, then every setting that differs among runs alike in those three.

    Runs pooled into a column share every setting but the seed (and the names of
    :data:`LABEL_FIELDS`, and the window's cell size, which no metric depends on). A setting that
    follows from the three (the ε of the algorithm's preset in a sweep of Q-learning and SARSA)
    splits no column and is left out of the columns' labels.
    """
    alike: dict[str, list[Run]] = {}
    for r in runs:
        alike.setdefault(repr([_key_value(r.config, name) for name in DEFAULT_GROUP_BY]), []).append(r)
    return DEFAULT_GROUP_BY + tuple(
        name for name in GROUP_FIELDS
        if name not in DEFAULT_GROUP_BY and name not in LABEL_FIELDS and _differs(alike.values(), name)
    )


def _differs(run_sets, name: str) -> bool:
    """Whether setting ``name`` takes two values among the runs of one of ``run_sets``."""
    return any(len({repr(_key_value(r.config, name)) for r in runs}) > 1 for runs in run_sets)


def pooled_settings(groups: list[Group], group_by: tuple[str, ...]) -> list[str]:
    """The settings (seed, names and cell size aside) in which the runs of one of ``groups`` differ."""
    return [name for name in GROUP_FIELDS
            if name not in group_by and name not in LABEL_FIELDS and _differs([g.runs for g in groups], name)]


def grouping_note(groups: list[Group], group_by: tuple[str, ...]) -> str:
    """What the columns are, in words: the settings that split them, and any other in which a column's runs differ."""
    if not group_by:
        return "Columns: one per session."
    pooled = pooled_settings(groups, group_by)
    rest = (f"the runs of a column differ in {', '.join(pooled)} too" if pooled
            else "the runs of a column share every other setting (seed, preset, name and cell_size aside)")
    return f"Columns: runs grouped by {', '.join(group_by)}; {rest}."


def branch_warnings(runs: list[Run]) -> list[str]:
    """One sentence per run that is a branch of another of ``runs``.

    A branch's header names its parent's log as it was given when the branch was made (perhaps
    relative to another folder): the parent is the run read from that path, or else from a file
    of that name.
    """
    def resolved(path: str) -> Path:
        try:
            return Path(path).resolve()
        except (OSError, RuntimeError, ValueError):
            return Path(path)

    sources = [(r, resolved(r.source)) for r in runs if r.source]
    out = []
    for branch in runs:
        if not branch.parent:
            continue
        named = branch.parent["log"]
        target = resolved(named)
        parent = (next((r for r, path in sources if path == target), None)
                  or next((r for r, path in sources if path.name == Path(named).name), None))
        if parent is None or parent is branch:
            continue
        out.append(f"{branch.label} is a branch of {parent.label} from its step {branch.parent['step']}: "
                   "the episodes before that are in both logs and count twice")
    return out


def setting_label(config: SessionConfig, name: str) -> str:
    """How a column's title names setting ``name`` of ``config`` (``alpha 0.5``, ``SARSA``)."""
    return _key_label(name, _key_value(config, name))


def _key_label(name: str, value) -> str:
    if name == "layout":
        return f"layout {_layout_dict_name(value)}"
    if name in ("algo", "mode", "teacher"):
        return {"q": "Q-learning", "sarsa": "SARSA"}.get(value, str(value))
    return f"{name} {value}"


def parse_group_by(text: str | None) -> tuple[str, ...]:
    """``--group-by``: comma-separated configuration fields, or ``session``.

    Raises:
        UserError: for an unknown field.
    """
    if text is None:
        return DEFAULT_GROUP_BY
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if names == ("session",):
        return ()
    for name in names:
        if name not in GROUP_FIELDS:
            raise UserError(f"cannot group by {name!r} (choose from session, {', '.join(GROUP_FIELDS)})")
    if not names:
        raise UserError("--group-by needs at least one field, or 'session'")
    return names


def compare(runs: Iterable[Run | SessionLog], group_by: tuple[str, ...] | None = None, *,
            seed: int = 0) -> list[Group]:
    """Group ``runs`` and compute every row's statistics for each group.

    Args:
        runs: in the order their groups' columns should appear: each a :class:`Run` or a
            session log as :func:`~tui_irl.session.log.read_log` returns it (made a run by
            :func:`run_from_log`).
        group_by: configuration fields that define a group; ``()`` makes each run a group; None
            (the default), as ``tui-irl compare`` does: :func:`default_group_by` of the runs.
        seed: seed of the bootstrap (groups of 30 runs or more).

    Raises:
        TypeError: for a run that is neither a :class:`Run` nor a session log.
    """
    given = [as_run(r) for r in runs]
    if group_by is None:
        group_by = default_group_by(given)
    groups: list[Group] = []
    if not group_by:
        names = [run_name(r.config) for r in given]
        twice = {n for n in names if names.count(n) > 1}
        groups = [Group(label=f"{n} ({r.label})" if n in twice else n, key={}, runs=[r])
                  for n, r in zip(names, given, strict=True)]
    else:
        by_key: dict[str, Group] = {}
        for r in given:
            key = {name: _key_value(r.config, name) for name in group_by}
            ident = repr(sorted(key.items()))
            if ident not in by_key:
                label = " · ".join(_key_label(n, key[n]) for n in group_by)
                by_key[ident] = Group(label=label, key=key, runs=[])
                groups.append(by_key[ident])
            by_key[ident].runs.append(r)
    for g in groups:
        for name, _, _ in ROWS:
            values = [v for v in (metric_value(r.metrics, name) for r in g.runs) if v is not None]
            g.stats[name] = describe(values, seed=seed) if values else None
    return groups
