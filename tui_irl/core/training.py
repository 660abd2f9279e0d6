"""Train a tabular agent on any Gymnasium environment with Discrete spaces.

The session loop (:mod:`tui_irl.session`) is the warehouse's interactive loop; :func:`train` is
the plain one for everything else — FrozenLake, Taxi, CliffWalking — written once, with the two
details a hand-written loop gets wrong::

    import gymnasium as gym
    import numpy as np
    from tui_irl.core import Sarsa, train

    env = gym.make("CliffWalking-v1")
    agent = Sarsa(n_states=48, n_actions=4, alpha=0.5, gamma=1.0, epsilon=0.1,
                  rng=np.random.default_rng(0))
    returns = train(agent, env, episodes=500, rng=np.random.default_rng(1))
    agent.save("cliff-sarsa.npy")

1. SARSA's ordering: the next action ``a'`` is chosen from ``s'`` *before* the update (it is
   part of the target) and is then the action taken; Q-learning chooses its next action after
   the update, from the updated table.
2. Terminated versus truncated: only a terminal state ends the return (no bootstrap); a
   truncated episode (a ``TimeLimit``) bootstraps from ``s'`` as any other step does, since the
   state after a time-out still has a value.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tui_irl.core.agents import Sarsa, TabularAgent


def _discrete_size(space: Any, what: str) -> tuple[int, int]:
    n, start = getattr(space, "n", None), getattr(space, "start", 0)
    if n is None or not isinstance(getattr(space, "shape", None), tuple) or space.shape != ():
        raise ValueError(f"train needs a Discrete {what} space, not {space!r}")
    return int(n), int(start)


def train(
    agent: TabularAgent,
    env: Any,
    episodes: int,
    rng: np.random.Generator | None = None,
    *,
    max_steps: int | None = None,
) -> np.ndarray:
    """Run ``episodes`` episodes of ε-greedy TD control on ``env``, updating ``agent`` in place.

    Args:
        agent: a :class:`~tui_irl.core.agents.QLearning` or :class:`~tui_irl.core.agents.Sarsa`
            sized for the environment (``n_states == observation_space.n``, ``n_actions ==
            action_space.n``). Its own generator draws the actions; ε decays once per episode
            (:meth:`~tui_irl.core.agents.TabularAgent.end_episode`).
        env: a Gymnasium environment (or wrapper) with Discrete observation and action spaces.
        episodes: how many episodes to run (0 or more).
        rng: seeds the environment's first ``reset`` (so a run repeats exactly); None leaves the
            environment's own seeding alone.
        max_steps: an upper bound on the steps of one episode, for environments without a
            ``TimeLimit`` (the episode is then treated as truncated); None: no bound.

    Returns:
        The undiscounted return (sum of rewards) of every episode, float64, shape
        ``(episodes,)``.

    Raises:
        ValueError: if a space is not Discrete, its size does not match the agent, or
            ``episodes``/``max_steps`` are not whole numbers in range.
    """
    n_states, obs_start = _discrete_size(env.observation_space, "observation")
    n_actions, act_start = _discrete_size(env.action_space, "action")
    if (n_states, n_actions) != (agent.n_states, agent.n_actions):
        raise ValueError(f"the agent is sized for {agent.n_states} states and {agent.n_actions} actions, "
                         f"the environment has {n_states} and {n_actions}")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 0:
        raise ValueError(f"episodes must be a whole number of at least 0, not {episodes!r}")
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer))
                                  or max_steps < 1):
        raise ValueError(f"max_steps must be a whole number of at least 1 or None, not {max_steps!r}")
    on_policy = isinstance(agent, Sarsa)
    limit = max_steps if max_steps is not None else -1
    returns = np.zeros(int(episodes), dtype=np.float64)
    for ep in range(int(episodes)):
        seed = int(rng.integers(2**31)) if (rng is not None and ep == 0) else None
        obs, _ = env.reset(seed=seed)
        s = int(obs) - obs_start
        a, _ = agent.act(s)
        total, t = 0.0, 0
        while True:
            obs, reward, terminated, truncated, _ = env.step(a + act_start)
            s2 = int(obs) - obs_start
            total += float(reward)
            t += 1
            truncated = bool(truncated) or t == limit
            if on_policy:
                a2 = None if terminated else agent.act(s2)[0]
                agent.update(s, a, float(reward), s2, bool(terminated), a2)
            else:
                agent.update(s, a, float(reward), s2, bool(terminated))
                a2 = None if (terminated or truncated) else agent.act(s2)[0]
            if terminated or truncated or a2 is None:  # a2 is None only then
                break
            s, a = s2, a2
        returns[ep] = total
        agent.end_episode()
    return returns


def greedy_path(agent: TabularAgent, env: Any, *, max_steps: int = 1000, seed: int | None = None) -> list[int]:
    """The states the greedy policy (first best action, no exploration) visits from a reset.

    Useful to look at what was learned (for example the route on CliffWalking). Stops at a
    terminal state, a truncation, a revisited state (a loop) or after ``max_steps``.

    Returns:
        The visited states, the start state first.
    """
    _, obs_start = _discrete_size(env.observation_space, "observation")
    _, act_start = _discrete_size(env.action_space, "action")
    policy = agent.greedy_policy()
    obs, _ = env.reset(seed=seed)
    path = [int(obs) - obs_start]
    for _ in range(max_steps):
        obs, _, terminated, truncated, _ = env.step(int(policy[path[-1]]) + act_start)
        s = int(obs) - obs_start
        if s in path:
            break
        path.append(s)
        if terminated or truncated:
            break
    return path
