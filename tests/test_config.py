"""SessionConfig: validation, the dict round trip, presets and the defaults."""

from __future__ import annotations

import json
import math

import pytest

from tui_irl.base.errors import UserError
from tui_irl.core.layout import Layout, load_layout
from tui_irl.session.config import PRESETS, ConfigError, SessionConfig, default_preset, preset_values

BAD = [
    ("algo", "dqn", "algo"),        # the message says "algorithm must be one of q, sarsa"
    ("mode", "mix", "mode"),
    ("episodes", 0, "episodes"),
    ("episodes", 2.5, "episodes"),
    ("episodes", True, "episodes"),
    ("max_steps", 0, "max_steps"),
    ("alpha", 0, "alpha"),
    ("alpha", 1.5, "alpha"),
    ("gamma", 1.5, "gamma"),
    ("gamma", -0.1, "gamma"),
    ("epsilon", -0.1, "epsilon"),
    ("epsilon_decay", 0, "epsilon_decay"),
    ("epsilon_min", 2, "epsilon_min"),
    ("reward_size", -1, "reward_size"),
    ("goal_reward", math.nan, "goal_reward"),
    ("hazard_reward", math.inf, "hazard_reward"),
    ("step_reward", "x", "step_reward"),
    ("seed", -1, "seed"),
    ("cell_size", 2, "cell_size"),
    ("name", "a b", "name"),
    ("name", "", "name"),
    ("name", "..", "starting with a letter or digit"),  # a name is part of a file name: no way out
    ("name", "../x", "name"),
    ("name", ".hidden", "starting with a letter or digit"),
    ("layout", "paper", "layout"),
    ("teacher", "bogus", "teacher"),
    ("teacher", "noisy:1.5", "teacher"),
    # An infinite count must be refused like any other bad count, not crash with OverflowError.
    ("teacher", "early:inf", "teacher"),
    # The bounds every option shares: nothing that passes can overflow later.
    ("episodes", 10**18, "episodes must be at most 1000000000"),
    ("max_steps", 10**9 + 1, "max_steps must be at most 1000000000"),
    ("seed", 2**63, "seed must be at most 9223372036854775807"),
    ("cell_size", 100_000, "cell_size must be at most 1000"),
    ("reward_size", 1e308, "reward_size must be in [0, 1000000]"),
    ("goal_reward", 1e308, "goal_reward must be in [-1000000, 1000000]"),
    ("step_reward", -1e7, "step_reward"),
]


@pytest.mark.parametrize("field, value, word", BAD, ids=[f"{f}={v!r}" for f, v, _ in BAD])
def test_bad_values_raise_a_user_error_naming_the_field(field, value, word):
    with pytest.raises(UserError) as info:
        SessionConfig(**{field: value})
    assert word in str(info.value)


@pytest.mark.parametrize("field, value", [("algo", "dqn"), ("mode", "mix"), ("episodes", 0),
                                          ("alpha", 0), ("gamma", 1.5), ("goal_reward", math.nan)])
def test_bad_values_are_config_errors(field, value):
    with pytest.raises(ConfigError):
        SessionConfig(**{field: value})


def test_messages_say_what_is_allowed():
    with pytest.raises(ConfigError, match=r"mode must be one of replace, shape, veto, not 'mix'"):
        SessionConfig(mode="mix")
    with pytest.raises(ConfigError, match=r"alpha must be in \(0, 1\], not 0"):
        SessionConfig(alpha=0)
    with pytest.raises(ConfigError, match=r"episodes must be at least 1, not 0"):
        SessionConfig(episodes=0)


def test_replace_validates_again():
    config = SessionConfig()
    with pytest.raises(ConfigError):
        config.replace(gamma=2.0)
    assert config.replace(gamma=0.5).gamma == 0.5


def odd_config() -> SessionConfig:
    layout = Layout(rows=5, cols=6, goal=(4, 5), hazards=((1, 1), (2, 3)), shelves=((0, 3),),
                    start=(0, 0))
    return SessionConfig(algo="sarsa", episodes=7, max_steps=33, alpha=0.25, gamma=0.5,
                         epsilon=0.3, epsilon_decay=0.9, epsilon_min=0.05, mode="veto",
                         teacher="noisy:0.2@50", reward_size=2.5, seed=42, layout=layout,
                         goal_reward=5.0, hazard_reward=-3.0, step_reward=-0.1, cell_size=40,
                         preset="fast", name="run-1.b")


@pytest.mark.parametrize("config", [SessionConfig(), odd_config()], ids=["default", "odd"])
def test_dict_round_trip(config):
    assert SessionConfig.from_dict(config.to_dict()) == config
    # and through JSON, as in a log header (tuples come back as lists)
    assert SessionConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config


def test_to_dict_holds_every_field():
    data = odd_config().to_dict()
    assert data["layout"]["shelves"] == [[0, 3]] and data["layout"]["start"] == [0, 0]
    assert data["teacher"] == "noisy:0.2@50" and data["name"] == "run-1.b"
    assert json.loads(json.dumps(data)) == data


def test_from_dict_rejects_unknown_keys():
    data = SessionConfig().to_dict()
    data["colour"] = "red"
    with pytest.raises(ConfigError, match="colour"):
        SessionConfig.from_dict(data)


def test_from_dict_rejects_bad_values_and_layouts():
    data = SessionConfig().to_dict()
    with pytest.raises(ConfigError, match="gamma"):
        SessionConfig.from_dict({**data, "gamma": 3})
    with pytest.raises(ConfigError):
        SessionConfig.from_dict({**data, "layout": {**data["layout"], "goal": [9, 9]}})
    with pytest.raises(ConfigError):
        SessionConfig.from_dict([1, 2])


def test_from_dict_fills_missing_keys_with_defaults():
    assert SessionConfig.from_dict({"seed": 5}) == SessionConfig(seed=5)


# Table 1 of the reference study.
TABLE_1 = {
    "paper-q": dict(algo="q", alpha=0.001, gamma=0.89, epsilon=0.97, epsilon_decay=0.99,
                    episodes=100, max_steps=120),
    "paper-sarsa": dict(algo="sarsa", alpha=0.001, gamma=0.89, epsilon=0.99, epsilon_decay=0.98,
                        episodes=100, max_steps=120),
}


@pytest.mark.parametrize("name", list(TABLE_1))
def test_paper_presets_hold_table_1(name):
    values = preset_values(name)
    assert values["preset"] == name
    expected = dict(TABLE_1[name], epsilon_min=0.0)
    assert {k: v for k, v in values.items() if k != "preset"} == expected
    assert PRESETS[name] == expected
    config = SessionConfig(**values)
    for key, value in expected.items():
        assert getattr(config, key) == value


def test_default_preset_is_the_papers_for_the_algorithm():
    assert default_preset("sarsa") == "paper-sarsa"
    assert default_preset("q") == "paper-q"
    assert default_preset(None) == "paper-q"


def test_unknown_preset_raises():
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        preset_values("nope")


def test_default_config_is_paper_q_on_the_studys_warehouse():
    config = SessionConfig()
    for key, value in TABLE_1["paper-q"].items():
        assert getattr(config, key) == value, key
    assert config.epsilon_min == 0.0
    lay = config.layout
    assert (lay.rows, lay.cols, lay.goal) == (4, 4, (2, 2))
    assert set(lay.hazards) == {(1, 2), (3, 2)}
    assert lay.shelves == () and lay.start is None
    assert (config.goal_reward, config.hazard_reward, config.step_reward) == (10.0, -10.0, 0.0)
    assert config.layout == load_layout("paper")
    assert config.teacher == "none" and config.mode == "replace"


def test_every_bound_is_accepted_at_its_limit():
    config = SessionConfig(episodes=10**9, max_steps=10**9, seed=2**63 - 1, cell_size=1000, reward_size=1e6,
                           goal_reward=1e6, hazard_reward=-1e6, step_reward=-1e6, alpha=1, epsilon_decay=1,
                           gamma=0, epsilon=0, epsilon_min=1)
    assert SessionConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
