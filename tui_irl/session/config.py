"""The one configuration of a session, its presets, and its validation.

:class:`SessionConfig` holds everything that defines a session — layout, rewards, agent
hyperparameters, feedback mode, teacher, seed — and is written whole into the header of every
session log, so a log alone is enough to rebuild (replay) its session.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field

from tui_irl.core.agents import AGENTS
from tui_irl.core.layout import Layout, LayoutError
from tui_irl.errors import UserError
from tui_irl.limits import BoundsError, check

MODES = ("replace", "shape", "veto")
"""Feedback modes: how an accept or reject enters learning (see the README's "Feedback modes")."""


_NUMBERS = ("episodes", "max_steps", "seed", "cell_size", "alpha", "gamma", "epsilon", "epsilon_decay",
            "epsilon_min", "reward_size", "goal_reward", "hazard_reward", "step_reward")
"""The numeric fields, checked against :data:`tui_irl.limits.BOUNDS`."""


class ConfigError(UserError):
    """An option or configuration value that cannot be used."""


@dataclass(frozen=True)
class SessionConfig:
    """Everything that defines one interactive training session."""

    algo: str = "q"
    """Learning rule: ``"q"`` (Q-learning, off-policy) or ``"sarsa"`` (SARSA, on-policy)."""
    episodes: int = 100
    """Training episodes in the session's budget."""
    max_steps: int = 120
    """Steps after which an episode is truncated (a timeout)."""
    alpha: float = 0.001
    """Learning rate α."""
    gamma: float = 0.89
    """Discount factor γ (also the discount the teachers' value iteration uses)."""
    epsilon: float = 0.97
    """Initial exploration rate ε of the ε-greedy proposals."""
    epsilon_decay: float = 0.99
    """Factor applied to ε at the end of every episode."""
    epsilon_min: float = 0.0
    """Floor below which ε never decays."""
    mode: str = "replace"
    """Feedback mode: ``replace``, ``shape`` or ``veto``."""
    teacher: str = "none"
    """Simulated teacher spec, ``NAME[:PARAM][@BUDGET]`` (for example ``noisy:0.2@500``)."""
    reward_size: float = 1.0
    """Size h of a human reward: accept gives +h, reject −h, unless the person sets another."""
    seed: int = 0
    """Seed of the session's single ``numpy.random.Generator``."""
    layout: Layout = field(default_factory=Layout)
    """The warehouse grid: size, goal, hazards, shelves, start."""
    goal_reward: float = 10.0
    """Environment reward for reaching the goal."""
    hazard_reward: float = -10.0
    """Environment reward for entering a hazard."""
    step_reward: float = 0.0
    """Environment reward for every other move."""
    cell_size: int = 100
    """Pixels per cell in the pygame window and in PNG pictures."""
    preset: str | None = None
    """The preset the values started from, if any (for the record only)."""
    name: str | None = None
    """An optional label for the session, also used in its log file name."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every field.

        Raises:
            ConfigError: naming the field and the allowed values.
        """
        if self.algo not in AGENTS:
            raise ConfigError(f"algorithm must be one of {', '.join(AGENTS)}, not {self.algo!r}")
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {', '.join(MODES)}, not {self.mode!r}")
        for name in _NUMBERS:  # the bounds every option is checked against, too
            try:
                check(name, getattr(self, name))
            except BoundsError as exc:
                raise ConfigError(str(exc)) from None
        if not isinstance(self.layout, Layout):
            raise ConfigError("layout must be a Layout")
        if self.name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}", self.name):
            raise ConfigError(
                f"name {self.name!r} must be 1-64 letters, digits, '.', '_' or '-', starting with a letter "
                "or digit (for file names)"
            )
        # Teacher specs are parsed by the teachers module; import here to keep one source.
        from tui_irl.session.teachers import parse_teacher

        parse_teacher(self.teacher)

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
