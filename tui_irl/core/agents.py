"""Tabular agents, named and updated as in Sutton & Barto (2018), chapter 6.

Both agents work on any environment with Discrete observation and action spaces::

    agent = QLearning(n_states=16, n_actions=4, alpha=0.1, gamma=0.9, epsilon=0.1,
                      rng=np.random.default_rng(0))
    action, explored = agent.act(state)
    agent.update(state, action, reward, next_state, terminated)
    agent.end_episode()          # decays epsilon

The Q-table :attr:`TabularAgent.q` is a ``(n_states, n_actions)`` float64 numpy array. The rules
(ε-greedy with random ties, the TD targets, ε's decay) are those of :mod:`tui_irl.core.rules`,
which the vectorised many-seed engine applies too.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tui_irl.base.errors import UserError
from tui_irl.core.rules import decayed, egreedy, td_step, td_target


class AgentConfigError(UserError):
    """A hyperparameter outside its range."""


def _check(name: str, value: float, low: float, high: float, *, low_open: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise AgentConfigError(f"{name} must be a number, not {value!r}") from None
    ok = (low < x if low_open else low <= x) and x <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise AgentConfigError(f"{name} must be in {bracket}{low:g}, {high:g}], not {value!r}")
    return x


def _index(name: str, value: object, n: int) -> int:
    """``value`` as an index below ``n``, or a ValueError naming ``name`` and the range."""
    if type(value) is int and 0 <= value < n:  # the common case, first
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        i = int(value)
        if 0 <= i < n:
            return i
        raise ValueError(f"{name} {i} is out of range: this agent has {name}s 0 to {n - 1}")
    raise ValueError(f"{name} must be a whole number from 0 to {n - 1}, not {value!r}")


class TabularAgent:
    """ε-greedy action selection over a Q-table; subclasses define the learning target.

    Args:
        n_states: number of states (``observation_space.n``).
        n_actions: number of actions (``action_space.n``).
        alpha: learning rate α in (0, 1].
        gamma: discount factor γ in [0, 1].
        epsilon: initial exploration rate ε in [0, 1].
        epsilon_decay: factor applied to ε by :meth:`end_episode`, in (0, 1].
        epsilon_min: the floor ε never decays below, in [0, 1].
        rng: the ``numpy.random.Generator`` all of the agent's random choices come from.

    Attributes:
        uniform: the function the agent draws its uniform numbers from, ``rng.random`` unless a
            session replaces it with a :class:`~tui_irl.core.rng.UniformStream` of the same
            generator (the same numbers, drawn in blocks).

    The public methods check their ``state`` and ``action`` arguments (a ValueError naming the
    argument and its range).

    Raises:
        AgentConfigError: if a hyperparameter is out of range.
    """

    name = "tabular"

    def __init__(
        self,
        *,
        n_states: int,
        n_actions: int,
        alpha: float,
        gamma: float,
        epsilon: float,
        epsilon_decay: float = 1.0,
        epsilon_min: float = 0.0,
        rng: np.random.Generator,
    ) -> None:
        if int(n_states) < 1 or int(n_actions) < 1:
            raise AgentConfigError("an agent needs at least one state and one action")
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng must be a numpy.random.Generator")
        self.n_states = int(n_states)
        self.n_actions = int(n_actions)
        self.alpha = _check("alpha", alpha, 0.0, 1.0, low_open=True)
        self.gamma = _check("gamma", gamma, 0.0, 1.0)
        self.epsilon = _check("epsilon", epsilon, 0.0, 1.0)
        self.epsilon_decay = _check("epsilon_decay", epsilon_decay, 0.0, 1.0, low_open=True)
        self.epsilon_min = _check("epsilon_min", epsilon_min, 0.0, 1.0)
        self.rng = rng
        self.uniform: Callable[[], float] = rng.random
        self.q = np.zeros((self.n_states, self.n_actions), dtype=np.float64)

    @property
    def q(self) -> np.ndarray:
        """The Q-table, ``(n_states, n_actions)`` float64; writes to it are seen by the agent."""
        return self._q

    @q.setter
    def q(self, table: np.ndarray) -> None:
        arr = np.ascontiguousarray(table, dtype=np.float64)
        if arr.shape != (self.n_states, self.n_actions):
            raise ValueError(f"q must have shape {(self.n_states, self.n_actions)}, not {arr.shape}")
        if not arr.flags.writeable:
            arr = arr.copy()
        self._q = arr

    def act(self, state: int) -> tuple[int, bool]:
        """Choose an ε-greedy action.

        With probability ε a uniformly random action (``explored`` is True, even if it happens
        to be a greedy one); otherwise a greedy action, ties broken uniformly at random.

        Returns:
            ``(action, explored)``.

        Raises:
            ValueError: if ``state`` is not a state index of this agent.
        """
        row = self._q[_index("state", state, self.n_states)].tolist()
        return egreedy(row, self.epsilon, self.uniform)

    def greedy(self, state: int) -> int:
        """An action of highest Q-value in ``state``, ties broken uniformly at random."""
        row = self._q[_index("state", state, self.n_states)].tolist()
        best = max(row)
        if row.count(best) == 1:
            return row.index(best)
        ties = [a for a, v in enumerate(row) if v == best]
        return ties[int(self.uniform() * len(ties))]

    def update(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        terminated: bool,
        next_action: int | None = None,
    ) -> float:
        """Move ``Q(state, action)`` towards the learning target by α.

        No bootstrap when ``terminated``: the target is then ``reward`` alone.

        Returns:
            The change ΔQ applied to ``Q(state, action)``.

        Raises:
            ValueError: if a state or action is not an index of this agent (``next_action``
                is checked when given).
        """
        ns, na = self.n_states, self.n_actions
        if next_action is not None:
            next_action = _index("action", next_action, na)
        return self._update(_index("state", state, ns), _index("action", action, na), reward,
                            _index("state", next_state, ns), terminated, next_action)

    def _update(self, state: int, action: int, reward: float, next_state: int, terminated: bool,
                next_action: int | None = None) -> float:
        """:meth:`update` once its indices are checked: the learning target of the subclass."""
        raise NotImplementedError

    def end_episode(self) -> None:
        """Decay ε once: ``ε ← max(ε_min, ε · decay)``."""
        self.epsilon = decayed(self.epsilon, self.epsilon_decay, self.epsilon_min)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the Q-table to ``path`` as a ``.npy`` file (``np.save``; no pickle).

        Only the table is saved; the hyperparameters are the caller's to keep.

        Returns:
            The file written (``.npy`` is appended when ``path`` lacks it, as ``np.save`` does).
        """
        target = Path(path)
        if target.suffix != ".npy":
            target = target.with_name(target.name + ".npy")
        np.save(target, self._q, allow_pickle=False)
        return target

    @classmethod
    def load(cls, path: str | os.PathLike, **hyperparameters: Any) -> TabularAgent:
        """An agent of this class whose Q-table is read from a ``.npy`` file made by :meth:`save`.

        The table's shape gives ``n_states`` and ``n_actions``; ``hyperparameters`` are the
        rest of the constructor's arguments (``alpha``, ``gamma``, ``epsilon``, ``rng``, ...).

        Raises:
            AgentConfigError: if the file is missing or unreadable, holds pickled objects, or is
                not a finite 2-D table of numbers.
        """
        q = load_q(path)
        return cls(n_states=q.shape[0], n_actions=q.shape[1], **hyperparameters)._with_q(q)

    def _with_q(self, q: np.ndarray) -> TabularAgent:
        self.q = q
        return self

    def values(self) -> np.ndarray:
        """V(s) = max_a Q(s, a) for every state."""
        return self._q.max(axis=1)

    def greedy_policy(self) -> np.ndarray:
        """The first greedy action of every state (no random tie-breaking; for display)."""
        return self._q.argmax(axis=1)


class QLearning(TabularAgent):
    """Off-policy TD control: target ``r + γ max_a' Q(s', a')``."""

    name = "q"

    def _update(self, state, action, reward, next_state, terminated, next_action=None):
        q = self._q
        old = q.item(state, action)
        if terminated:
            target = reward
        else:
            target = td_target(reward, self.gamma, max(q[next_state].tolist()))
        new = td_step(old, target, self.alpha)
        q[state, action] = new
        return new - old


class Sarsa(TabularAgent):
    """On-policy TD control: target ``r + γ Q(s', a')`` with ``a'`` the next action taken.

    :meth:`update` needs ``next_action`` unless ``terminated``. "Taken" means executed: where a
    person or teacher can veto a proposal (the session's ``veto`` mode), ``a'`` is the action
    executed after the vetoes, so the session makes the update only once that action is known
    (see :mod:`tui_irl.session.loop`).
    """

    name = "sarsa"

    def _update(self, state, action, reward, next_state, terminated, next_action=None):
        q = self._q
        old = q.item(state, action)
        if terminated:
            target = reward
        else:
            if next_action is None:
                raise ValueError("SARSA's update needs next_action unless the step terminated")
            target = td_target(reward, self.gamma, q.item(next_state, next_action))
        new = td_step(old, target, self.alpha)
        q[state, action] = new
        return new - old


def load_q(path: str | os.PathLike) -> np.ndarray:
    """Read a Q-table from a ``.npy`` file (``np.load(allow_pickle=False)``), checked.

    Raises:
        AgentConfigError: if the file is missing or unreadable, holds pickled objects, or is not
            a finite 2-D table of real numbers with at least one row and column.
    """
    name = os.fspath(path)
    try:
        q = np.load(name, allow_pickle=False)
    except FileNotFoundError:
        raise AgentConfigError(f"no Q-table file {name!r}") from None
    except (OSError, ValueError, EOFError) as exc:
        raise AgentConfigError(f"{name!r} is not a .npy Q-table ({exc})") from None
    if not isinstance(q, np.ndarray) or q.ndim != 2 or 0 in q.shape:
        raise AgentConfigError(f"{name!r} holds no 2-D Q-table (states x actions)")
    if q.dtype.kind not in "iuf":
        raise AgentConfigError(f"{name!r} holds {q.dtype} values, not real numbers")
    q = q.astype(np.float64)
    if not np.isfinite(q).all():
        raise AgentConfigError(f"{name!r} holds values that are not finite")
    return q


AGENTS: dict[str, type[TabularAgent]] = {"q": QLearning, "sarsa": Sarsa}
"""Agent classes by the name the configuration and the CLI use."""
