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


def egreedy_many(values: np.ndarray, epsilon: np.ndarray,
                 uniform: Callable[[np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`egreedy` for many Q-rows at once, ε per row.

    Args:
        values: the rows as columns, ``(n_actions, n)`` (action-major: numpy reduces over the
            short first axis fastest).
        epsilon: ε of each row, ``(n,)``.
        uniform: ``uniform(rows)`` gives one number for each row index in ``rows`` (an int
            array), the next of that row's own stream: each row draws exactly the numbers
            :func:`egreedy` would, in its order.

    Returns:
        ``(action, explored)``, ``(n,)`` each.
    """
    n = values.shape[1]
    explored = uniform(np.arange(n)) < epsilon
    cand = values == values.max(axis=0)
    cand |= explored
    m = cand.sum(axis=0)
    second = np.flatnonzero(explored | (m > 1))
    k = np.zeros(n, np.int64)
    k[second] = (uniform(second) * m[second]).astype(np.int64)  # int() of a number ≥ 0
    action = (np.cumsum(cand, axis=0) > k).argmax(axis=0)
    return action, explored
