"""The pure core: environment, agents, a training loop and value iteration — numpy and Gymnasium only.

:class:`WarehouseEnv` is registered with Gymnasium as ``tui_irl/Warehouse-v0`` (with
``max_episode_steps=120``) as soon as Gymnasium is imported in an environment tui-irl is installed
in (:mod:`tui_irl.gym_plugin`); importing this package registers it too.
"""

from tui_irl.core.agents import AGENTS, QLearning, Sarsa, TabularAgent, load_q
from tui_irl.core.env import ACTION_NAMES, ENV_ID, MAX_EPISODE_STEPS, WarehouseEnv, register
from tui_irl.core.layout import Layout, LayoutError, load_layout
from tui_irl.core.planning import Plan, value_iteration
from tui_irl.core.training import greedy_path, train

register()

__all__ = [
    "ACTION_NAMES",
    "AGENTS",
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "Layout",
    "LayoutError",
    "Plan",
    "QLearning",
    "Sarsa",
    "TabularAgent",
    "WarehouseEnv",
    "greedy_path",
    "load_layout",
    "load_q",
    "register",
    "train",
    "value_iteration",
]
