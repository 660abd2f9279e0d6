"""The one configuration of a session, declared once: its fields, presets and validation.

:class:`SessionConfig` holds everything that defines a session — layout, rewards, agent
hyperparameters, feedback mode, teacher, seed — and is written whole into the header of every
session log, so a log alone is enough to rebuild (replay) its session.

Each field is declared here once, with its type, default, bounds or choices and help text
(:class:`Setting`, in the field's metadata). Everything else is derived from that declaration:
the command line's options (:mod:`tui_irl.cli.main`), the bounds every option and value is checked
against (:func:`bounds`), the keys of a study protocol's condition, the columns of the CSV export,
the log reader's check of a header's configuration and the published JSON Schema of the log
(:mod:`tui_irl.session.records`). Adding a hyperparameter is one field below (and the code that
uses it).

Standard library only (numpy is not imported): the command line builds its options from it.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from tui_irl.base.errors import UserError
from tui_irl.base.limits import (
    MAX_CELL_SIZE,
    MAX_COUNT,
    MAX_REWARD,
    MAX_SEED,
    MIN_CELL_SIZE,
    BoundsError,
    Number,
    Whole,
)
from tui_irl.core.layout import Layout, LayoutError
from tui_irl.session.teacher import parse_teacher

ALGORITHMS = ("q", "sarsa")
"""Learning rules (:data:`tui_irl.core.agents.AGENTS` implements each)."""
MODES = ("replace", "shape", "veto")
"""Feedback modes: how an accept or reject enters learning (see docs/explanation/feedback-modes.md)."""
TEACHER_HELP = (
    "simulated teacher NAME[:PARAM][@BUDGET]: none (plain RL), oracle, noisy:P, probabilistic:P, "
    "early:N, importance:T, mistake:T, model:PATH (a person fitted to the logs PATH names); @BUDGET caps "
    "the feedback it gives (default: none): a whole number after the last @ (a PATH may hold @)"
)
NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}"
"""A session's name (it becomes part of a file name)."""

UNIT = Number(0.0, 1.0)
REWARD = Number(-MAX_REWARD, MAX_REWARD)
SEED = Whole(0, MAX_SEED)


class ConfigError(UserError):
    """An option or configuration value that cannot be used."""


@dataclass(frozen=True)
class Setting:
    """The declaration of one configuration field, kept in its ``metadata["setting"]``.

    ``tunable`` fields are the hyperparameters: each is an option of ``train``, ``sweep`` and
    ``serve`` (``--`` and the name with ``-`` for ``_``, and ``aliases``, in the option ``group``)
    and a key of a study protocol's condition. ``many``: ``sweep`` takes several values. ``column``
    orders the field among the configuration columns of the CSV exports, which hold every field
    (fields of one ``column`` number in the order they are declared).
    """

    help: str
    bounds: Whole | Number | None = None
    choices: tuple[str, ...] | None = None
    pattern: str | None = None
    nullable: bool = False
    tunable: bool = True
    group: str = "agent"
    aliases: tuple[str, ...] = ()
    metavar: str | None = None
    many: bool = False
    column: int = 100


def setting(default: Any, help: str, **declared: Any) -> Any:
    """A dataclass field with its :class:`Setting` (``default_factory`` for a mutable default)."""
    meta = {"setting": Setting(help, **declared)}
    if callable(default) and isinstance(default, type):
        return field(default_factory=default, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class SessionConfig:
    """Everything that defines one interactive training session."""

    algo: str = setting("q", "learning rule: q (Q-learning, off-policy) or sarsa (SARSA, on-policy)",
                        choices=ALGORITHMS, many=True, column=1)
    episodes: int = setting(100, "training episodes in the session's budget", bounds=Whole(1, MAX_COUNT),
                            metavar="N", column=14)
    max_steps: int = setting(120, "steps before an episode times out (is truncated)", bounds=Whole(1, MAX_COUNT),
                             metavar="N", column=11)
    alpha: float = setting(0.001, "learning rate α", bounds=Number(0.0, 1.0, low_open=True),
                           aliases=("--learning-rate",), metavar="A", column=6)
    gamma: float = setting(0.89, "discount factor γ (also the teachers' value iteration's)", bounds=UNIT,
                           aliases=("--discount",), metavar="G", column=7)
    epsilon: float = setting(0.97, "initial exploration rate ε of the ε-greedy proposals", bounds=UNIT,
                             metavar="E", column=8)
    epsilon_decay: float = setting(0.99, "factor applied to ε at the end of every episode",
                                   bounds=Number(0.0, 1.0, low_open=True), metavar="D", column=9)
    epsilon_min: float = setting(0.0, "floor below which ε never decays", bounds=UNIT, metavar="E", column=10)
    mode: str = setting("replace", "feedback mode: how a decision enters learning (replace, shape or veto)",
                        choices=MODES, group="feedback", many=True, column=2)
    teacher: str = setting("none", TEACHER_HELP, group="feedback", metavar="SPEC", many=True, column=3)
    reward_size: float = setting(1.0, "size h of a human reward: accept +h, reject -h",
                                 bounds=Number(0.0, MAX_REWARD), group="feedback", metavar="H", column=12)
    seed: int = setting(0, "seed of the session's single numpy.random.Generator", bounds=SEED, tunable=False,
                        metavar="N", column=4)
    layout: Layout = setting(Layout, "the warehouse grid: size, goal, hazards, shelves, start", tunable=False,
                             column=13)
    goal_reward: float = setting(10.0, "environment reward for reaching the goal", bounds=REWARD,
                                 group="warehouse", metavar="R", column=15)
    hazard_reward: float = setting(-10.0, "environment reward for entering a hazard", bounds=REWARD,
                                   group="warehouse", metavar="R", column=16)
    step_reward: float = setting(0.0, "environment reward for every other move", bounds=REWARD,
                                 group="warehouse", metavar="R", column=17)
    cell_size: int = setting(100, "pixels per cell in the pygame window and in pictures",
                             bounds=Whole(MIN_CELL_SIZE, MAX_CELL_SIZE), group="warehouse", metavar="PX",
                             column=18)
    preset: str | None = setting(None, "the preset the values started from, if any (for the record only)",
                                 nullable=True, tunable=False, column=5)
    name: str | None = setting(None, "a label for the session, also used in its log file name",
                               pattern=NAME_PATTERN, nullable=True, tunable=False, column=19)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every field against its declaration.

        Raises:
            ConfigError: naming the field and the allowed values.
        """
        for f, s in declared():
            value = getattr(self, f.name)
            if value is None and s.nullable:
                continue
            if s.choices is not None and value not in s.choices:
                raise ConfigError(f"{_label(f.name)} must be one of {', '.join(s.choices)}, not {value!r}")
            if s.bounds is not None:
                try:
                    s.bounds.check(value)
                except BoundsError as exc:
                    raise ConfigError(f"{f.name} {exc}") from None
            if s.pattern is not None and not (isinstance(value, str) and re.fullmatch(s.pattern, value)):
                raise ConfigError(
                    f"{f.name} {value!r} must be 1-64 letters, digits, '.', '_' or '-', starting with a letter "
                    "or digit (for file names)"
                )
        if not isinstance(self.layout, Layout):
            raise ConfigError("layout must be a Layout")
        # Teacher specs are parsed by the teachers module (numpy): imported when first needed.
        parse_teacher(self.teacher)

    def exploration(self) -> tuple[float, float, float]:
        """ε's schedule: the initial ε, its decay after each episode and its floor."""
        return float(self.epsilon), float(self.epsilon_decay), float(self.epsilon_min)

    def agent_settings(self) -> dict[str, float]:
        """The keywords this configuration gives the agent's constructor (:mod:`tui_irl.core.agents`)."""
        epsilon, decay, floor = self.exploration()
        return {"alpha": float(self.alpha), "gamma": float(self.gamma), "epsilon": epsilon,
                "epsilon_decay": decay, "epsilon_min": floor}

    def replace(self, **changes) -> SessionConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """A JSON-ready dict of every field; :meth:`from_dict` reads it back."""
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        data["layout"] = self.layout.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict) -> SessionConfig:
        """Rebuild a configuration from :meth:`to_dict` output.

        Raises:
            ConfigError: on unknown keys or bad values.
        """
        if not isinstance(data, dict):
            raise ConfigError("configuration must be an object")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(f"unknown configuration key {unknown[0]!r}")
        values = dict(data)
        if "layout" in values:
            try:
                values["layout"] = Layout.from_dict(values["layout"])
            except LayoutError as exc:
                raise ConfigError(str(exc)) from None
        try:
            return cls(**values)
        except TypeError as exc:  # a wrong type that validation's comparisons tripped over
            raise ConfigError(str(exc)) from None


def _label(name: str) -> str:
    return {"algo": "algorithm"}.get(name, name)


def declared(cls: type = SessionConfig) -> Iterator[tuple[dataclasses.Field, Setting]]:
    """Each field of the configuration with its :class:`Setting`, in the order of the log's header."""
    for f in dataclasses.fields(cls):
        yield f, f.metadata["setting"]


def tunable() -> tuple[str, ...]:
    """The hyperparameters: the options of ``train``/``sweep``/``serve`` and a condition's keys."""
    return tuple(f.name for f, s in declared() if s.tunable)


def bounds() -> dict[str, Whole | Number]:
    """The bounds of every numeric field, by name."""
    return {f.name: s.bounds for f, s in declared() if s.bounds is not None}


def exported() -> tuple[str, ...]:
    """Every field, in the column order of the CSV exports (each of their rows holds them all)."""
    fields = [(s.column, i, f.name) for i, (f, s) in enumerate(declared())]
    return tuple(name for _, _, name in sorted(fields))


def value_type(f: dataclasses.Field) -> type:
    """The Python type of a field's values (``int``, ``float``, ``str``, or ``Layout``)."""
    return {"int": int, "float": float, "str": str, "str | None": str, "Layout": Layout}[str(f.type)]


PRESETS: dict[str, dict] = {
    "paper-q": dict(
        algo="q", episodes=100, max_steps=120, alpha=0.001, gamma=0.89,
        epsilon=0.97, epsilon_decay=0.99, epsilon_min=0.0,
    ),
    "paper-sarsa": dict(
        algo="sarsa", episodes=100, max_steps=120, alpha=0.001, gamma=0.89,
        epsilon=0.99, epsilon_decay=0.98, epsilon_min=0.0,
    ),
    "fast": dict(
        algo="q", episodes=100, max_steps=120, alpha=0.5, gamma=0.9,
        epsilon=0.5, epsilon_decay=0.95, epsilon_min=0.02,
    ),
}
"""Named starting points. ``paper-q`` and ``paper-sarsa`` are the reference study's Table 1
(4×4 grid, goal (2,2), hazards (1,2) and (3,2), ±10); ``fast`` learns the same task in a few
dozen episodes."""


def preset_values(name: str) -> dict:
    """The field values of preset ``name``.

    Raises:
        ConfigError: for an unknown preset.
    """
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (choose from {', '.join(PRESETS)})")
    return dict(PRESETS[name], preset=name)


def default_preset(algo: str | None) -> str:
    """The preset used when none is named: the paper's preset for the algorithm."""
    return "paper-sarsa" if algo == "sarsa" else "paper-q"
