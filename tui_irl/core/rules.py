"""The learning rules of the tabular agents, each written once.

The one-session loop (through :mod:`tui_irl.core.agents`) and the vectorised many-seed engine
(:mod:`tui_irl.session.batch`) both call these functions, so an agent of the engine learns
number for number what the session of its seed learns.

* :func:`td_target` and :func:`td_step` are plain arithmetic: they take Python floats (the
  loop) or numpy arrays (the engine) alike, and give the same IEEE doubles for the same inputs.
* :func:`decayed` is ε's decay after an episode; :func:`epsilon_schedule` applies it episode by
  episode.
* ε-greedy with random ties (:func:`egreedy` for one Q-row, :func:`egreedy_many` for many) is one
  rule in two forms, kept side by side: with probability ε (the first uniform number u₁ < ε)
  every action is a candidate, otherwise the greedy ones are; a second number u₂ is drawn when
  exploring or when greedy actions tie, and the candidate ``⌊u₂ · m⌋`` of the ``m`` candidates
  (in action order) is taken.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import TypeVar

import numpy as np

Number = TypeVar("Number", float, np.ndarray)


def td_target(reward: Number, gamma: float, next_value: Number) -> Number:
    """The one-step target ``r + γ · v(s′)`` of a step that did not end the episode."""
    return reward + gamma * next_value


def td_step(old: Number, target: Number, alpha: float) -> Number:
    """``Q(s, a)`` moved towards ``target`` by α: ``Q + α (target − Q)``."""
    return old + alpha * (target - old)


def decayed(epsilon: float, decay: float, floor: float) -> float:
    """ε after an episode: ``max(ε_min, ε · decay)``."""
    return max(floor, epsilon * decay)


def epsilon_schedule(epsilon: float, decay: float, floor: float, episodes: int) -> list[float]:
    """ε in effect in each of ``episodes`` episodes, from ``epsilon`` decayed after each."""
    out = []
    for _ in range(episodes):
        out.append(epsilon)
        epsilon = decayed(epsilon, decay, floor)
    return out


def egreedy(row: list[float], epsilon: float, uniform: Callable[[], float]) -> tuple[int, bool]:
    """ε-greedy over one Q-row, ``uniform`` giving the numbers: ``(action, explored)``."""
    n = len(row)
    if uniform() < epsilon:
        return int(uniform() * n), True
    best = max(row)
    if row.count(best) == 1:
        return row.index(best), False
    ties = [a for a, v in enumerate(row) if v == best]
    return ties[int(uniform() * len(ties))], False


@lru_cache(maxsize=8)
def _subsets(n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """For each set of candidate actions as a bit mask: its size, and its ``j``-th action.

    Returns:
        ``(count, pick)``: ``count[mask]`` and ``pick[mask * n_actions + j]``.
    """
    masks = np.arange(2**n_actions)
    member = (masks[:, None] >> np.arange(n_actions)) & 1
    pick = np.zeros((2**n_actions, n_actions), np.int64)
    for mask in masks.tolist():
        chosen = np.flatnonzero(member[mask])
        pick[mask, : chosen.size] = chosen
    return member.sum(axis=1), pick.reshape(-1)


def egreedy_many(values: np.ndarray, epsilon: np.ndarray, first: np.ndarray,
                 second: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`egreedy` for many Q-rows at once, ε per row (up to 8 actions).

    Args:
        values: the rows as columns, ``(n_actions, n)`` (action-major: numpy reduces over the
            short first axis fastest).
        epsilon: ε of each row, ``(n,)``.
        first: the next number of each row's own stream, ``(n,)``.
        second: the number after it.

    Returns:
        ``(action, explored, drawn)``, ``(n,)`` each: ``drawn`` is how many of the two numbers
        :func:`egreedy` draws (1, or 2 when exploring or breaking a tie); the caller advances
        each row's stream by that many.
    """
    n_actions = values.shape[0]
    if n_actions > 8:
        raise ValueError(f"egreedy_many takes up to 8 actions, not {n_actions}")
    explored = first < epsilon
    greedy = (values == values.max(axis=0)).view(np.uint8)
    mask = greedy[0].copy()  # the candidates as bits, action a the bit 1 << a
    for a in range(1, n_actions):
        mask |= greedy[a] << a
    mask[explored] = 2**n_actions - 1
    count, pick = _subsets(n_actions)
    m = count.take(mask)
    drawn = 1 + (explored | (m > 1))
    # int() of a number ≥ 0; where only one candidate remains it is 0 whatever the number.
    k = (second * m).astype(np.int64)
    return pick.take(mask.astype(np.int64) * n_actions + k), explored, drawn
