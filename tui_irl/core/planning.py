"""Value iteration on a known model: Q*, V* and the optimal actions of every state.

Works on any environment that exposes the Gymnasium toy-text model ``P[s][a] == [(prob,
next_state, reward, terminated), ...]`` — :class:`~tui_irl.core.env.WarehouseEnv` and
``FrozenLake-v1`` among them. Teachers use the plan to judge actions; the analysis uses it to
grade a learned greedy policy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class Plan:
    """The result of :func:`value_iteration`."""

    q: np.ndarray
    """Q*(s, a), shape ``(n_states, n_actions)``."""
    v: np.ndarray
    """V*(s) = max_a Q*(s, a), shape ``(n_states,)``."""
    optimal: np.ndarray
    """Boolean ``(n_states, n_actions)``: True where ``a`` is an optimal action in ``s``."""
    gamma: float
    """The discount factor the plan was made with."""
    iterations: int
    """Sweeps until the largest change fell below the tolerance."""

    def optimal_actions(self, state: int) -> tuple[int, ...]:
        """The optimal actions of ``state``."""
        return tuple(int(a) for a in np.flatnonzero(self.optimal[state]))

    def spread(self, state: int) -> float:
        """``max_a Q*(s, a) − min_a Q*(s, a)``: how much the choice matters in ``state``."""
        row = self.q[state]
        return float(row.max() - row.min())


def model_arrays(P: dict, n_states: int, n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """Dense arrays of a toy-text model.

    Returns:
        ``(reward, cont)``: the expected reward ``R[s, a]`` and the discount-free continuation
        ``C[s, a, s'] = P(s' | s, a) · (1 − terminated)``.
    """
    reward = np.zeros((n_states, n_actions))
    cont = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            for prob, nxt, r, done in P[s][a]:
                reward[s, a] += prob * r
                if not done:
                    cont[s, a, nxt] += prob
    return reward, cont


def value_iteration(
    env: Any,
    gamma: float,
    *,
    tol: float = 1e-12,
    max_iterations: int = 100_000,
) -> Plan:
    """Solve the environment's model for Q* by value iteration.

    Args:
        env: an environment (wrapped or not) whose ``unwrapped`` has the toy-text ``P`` and
            Discrete spaces.
        gamma: the discount factor, in [0, 1].
        tol: stop once no value changes by more than this.
        max_iterations: a bound on the sweeps (reached only for γ = 1 on models that loop).

    Returns:
        The :class:`Plan`; actions within ``1e-9`` (relative) of the best are all optimal.
    """
    base = env.unwrapped
    if hasattr(base, "observation_space"):
        n_states, n_actions = int(base.observation_space.n), int(base.action_space.n)
    else:  # the gymnasium-free Warehouse model
        n_states, n_actions = int(base.n_states), int(base.n_actions)
    reward, cont = model_arrays(base.P, n_states, n_actions)
    v = np.zeros(n_states)
    q = reward.copy()
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        q = reward + gamma * (cont @ v)
        new_v = q.max(axis=1)
        delta = float(np.max(np.abs(new_v - v))) if n_states else 0.0
        v = new_v
        if delta <= tol:
            break
    atol = 1e-9 * max(1.0, float(np.max(np.abs(v))) if n_states else 1.0)
    optimal = q >= v[:, None] - atol
    return Plan(q=q, v=v, optimal=optimal, gamma=float(gamma), iterations=iterations)

