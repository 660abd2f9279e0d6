"""The warehouse as a Gymnasium environment: :class:`Warehouse` plus ``gymnasium.Env``.

Kept apart from :mod:`tui_irl.core.env` so that only Gymnasium users import Gymnasium; the
session loop uses the :class:`~tui_irl.core.env.Warehouse` model directly.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from tui_irl.core.env import Warehouse


class WarehouseEnv(Warehouse, gym.Env):
    __doc__ = Warehouse.__doc__

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__(render_mode, **kwargs)
        self.observation_space = spaces.Discrete(self.n_states)
        self.action_space = spaces.Discrete(self.n_actions)

    def _seed(self, seed: int | None) -> np.random.Generator:
        rng, self._np_random_seed = seeding.np_random(seed)  # Gymnasium's, with its checks
        self._np_random = rng
        return rng

    @property
    def unwrapped(self) -> WarehouseEnv:
        """The environment itself (it wraps nothing)."""
        return self
