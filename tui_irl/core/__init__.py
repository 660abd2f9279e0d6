"""The pure core: environment, agents, a training loop and value iteration — numpy and Gymnasium only.

:class:`WarehouseEnv` is registered with Gymnasium as ``tui_irl/Warehouse-v0`` (with
``max_episode_steps=120``) as soon as Gymnasium is imported in an environment tui-irl is installed
in (:mod:`tui_irl.core.registration`); importing this package registers it too (at once if Gymnasium is
loaded, else when it is).

The names below are loaded on first use (PEP 562): importing one module of the core — the
agents, say — imports neither Gymnasium nor the other modules.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tui_irl.base.lazy import lazy_exports

_WHERE = {
    "AGENTS": "agents", "QLearning": "agents", "Sarsa": "agents", "TabularAgent": "agents", "load_q": "agents",
    "ACTION_NAMES": "env", "ENV_ID": "env", "MAX_EPISODE_STEPS": "env", "Warehouse": "env", "register": "env",
    "WarehouseEnv": "gym_env",
    "Layout": "layout", "LayoutError": "layout", "load_layout": "layout",
    "Plan": "planning", "value_iteration": "planning",
    "greedy_path": "training", "train": "training",
}

__all__ = [
    "ACTION_NAMES",
    "AGENTS",
    "ENV_ID",
    "Layout",
    "LayoutError",
    "MAX_EPISODE_STEPS",
    "Plan",
    "QLearning",
    "Sarsa",
    "TabularAgent",
    "Warehouse",
    "WarehouseEnv",
    "greedy_path",
    "load_layout",
    "load_q",
    "register",
    "train",
    "value_iteration",
]


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from tui_irl.core.agents import AGENTS, QLearning, Sarsa, TabularAgent, load_q
    from tui_irl.core.env import ACTION_NAMES, ENV_ID, MAX_EPISODE_STEPS, Warehouse, register
    from tui_irl.core.gym_env import WarehouseEnv
    from tui_irl.core.layout import Layout, LayoutError, load_layout
    from tui_irl.core.planning import Plan, value_iteration
    from tui_irl.core.training import greedy_path, train
