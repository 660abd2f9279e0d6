"""The pure core: environment, agents and value iteration — numpy and Gymnasium only.

Importing this package registers :class:`WarehouseEnv` with Gymnasium as
``tui_irl/Warehouse-v0``.
"""

from tui_irl.core.agents import AGENTS, QLearning, Sarsa, TabularAgent
from tui_irl.core.env import ACTION_NAMES, ENV_ID, WarehouseEnv, register
from tui_irl.core.layout import Layout, LayoutError, load_layout
from tui_irl.core.planning import Plan, value_iteration

register()

__all__ = [
    "ACTION_NAMES",
    "AGENTS",
    "ENV_ID",
    "Layout",
    "LayoutError",
    "Plan",
    "QLearning",
    "Sarsa",
    "TabularAgent",
    "WarehouseEnv",
    "load_layout",
    "register",
    "value_iteration",
]
