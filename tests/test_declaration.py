"""The configuration is declared once: the options, bounds, protocol keys, export and log checks follow it."""

from __future__ import annotations

import pytest

from tui_irl.core.agents import AGENTS
from tui_irl.session import config


def test_every_learning_rule_is_declared():
    assert set(config.ALGORITHMS) == set(AGENTS)


def test_a_preset_added_to_the_session_layer_is_an_option_of_the_command_line(monkeypatch):
    from tui_irl.cli import _parser

    monkeypatch.setitem(config.PRESETS, "slow", dict(config.PRESETS["paper-q"], alpha=0.0001))
    for command in ("train", "sweep", "serve"):
        args = _parser().parse_args([command, "--preset", "slow"])
        assert args.preset == "slow"


@pytest.mark.parametrize(("field", "value", "message"), [
    ("epsilon_min", 1.5, "epsilon_min must be in [0, 1], not 1.5"),
    ("cell_size", 2, "cell_size must be at least 4, not 2"),
    ("algo", "dqn", "algorithm must be one of q, sarsa, not 'dqn'"),
    ("mode", "ask", "mode must be one of replace, shape, veto, not 'ask'"),
    ("name", "a/b", "name 'a/b' must be 1-64 letters"),
])
def test_a_value_outside_its_declaration_is_refused_by_name(field, value, message):
    with pytest.raises(config.ConfigError, match="^" + message.replace("[", r"\[").replace("(", r"\(")):
        config.SessionConfig(**{field: value})
