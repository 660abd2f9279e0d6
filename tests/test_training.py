"""train() on other Gymnasium environments, and Q-tables saved and loaded as .npy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from tui_irl.core import QLearning, Sarsa, greedy_path, load_q, train
from tui_irl.core.agents import AgentConfigError

CLIFF = "CliffWalking-v1" if "CliffWalking-v1" in gym.registry else "CliffWalking-v0"  # v0 in Gymnasium 1.0
COLS = 12  # CliffWalking: 4 x 12, start (3, 0), goal (3, 11), the cliff between them on row 3


def _cliff_agent(cls, seed=0):
    return cls(n_states=48, n_actions=4, alpha=0.5, gamma=1.0, epsilon=0.1, rng=np.random.default_rng(seed))


@pytest.fixture(scope="module")
def cliff_runs():
    """Sutton & Barto's Example 6.6: both agents, ε = 0.1, 500 episodes, seeded."""
    out = {}
    for cls in (QLearning, Sarsa):
        env = gym.make(CLIFF)
        agent = _cliff_agent(cls)
        returns = train(agent, env, 500, np.random.default_rng(100))
        out[cls.name] = (agent, returns, [divmod(s, COLS) for s in greedy_path(agent, env)])
    return out


def test_q_learning_learns_the_path_along_the_cliff(cliff_runs):
    _, _, path = cliff_runs["q"]
    assert path[0] == (3, 0) and path[-1] == (3, 11)
    assert len(path) == 14  # the shortest route: up, 11 steps right, down
    assert {r for r, _ in path[1:-1]} == {2}  # every cell between on the row next to the cliff


def test_sarsa_learns_the_safer_path_away_from_the_cliff(cliff_runs):
    _, _, path = cliff_runs["sarsa"]
    assert path[0] == (3, 0) and path[-1] == (3, 11)
    middle = [r for r, c in path if 2 <= c <= 9]
    assert max(middle) <= 1  # never on the row next to the cliff in the middle stretch
    assert len(path) > 14


def test_sarsa_earns_more_online_than_q_learning(cliff_runs):
    # Figure 6.4's shape: with ε = 0.1 Q-learning's route costs falls, SARSA's does not
    q_online = cliff_runs["q"][1][-100:].mean()
    sarsa_online = cliff_runs["sarsa"][1][-100:].mean()
    assert sarsa_online > q_online
    assert cliff_runs["q"][1].shape == (500,)


class _Log(gym.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.steps = []  # per episode: [(s, a, r, s2, terminated, truncated)]

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self.steps.append([])
        self.s = obs
        return obs, info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        self.steps[-1].append((int(self.s), int(action), float(r), int(obs), term, trunc))
        self.s = obs
        return obs, r, term, trunc, info


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_updates_follow_the_learning_rule_with_the_action_actually_taken(cls):
    env = _Log(gym.make(CLIFF))
    agent = _cliff_agent(cls, seed=3)
    train(agent, env, 30, np.random.default_rng(4))
    q = np.zeros((48, 4))
    alpha, gamma = 0.5, 1.0
    for episode in env.steps:
        assert episode[-1][4]  # CliffWalking episodes end at the goal
        for i, (s, a, r, s2, term, _) in enumerate(episode):
            if term:
                target = r
            elif cls is Sarsa:
                target = r + gamma * q[s2, episode[i + 1][1]]  # a' = the next action executed
            else:
                target = r + gamma * q[s2].max()
            q[s, a] += alpha * (target - q[s, a])
    np.testing.assert_array_equal(agent.q, q)


class _Chain(gym.Env):
    """Two states; every step goes to state 1 with reward 1; state 1 is terminal only if asked."""

    observation_space = spaces.Discrete(2)
    action_space = spaces.Discrete(1)

    def __init__(self, terminal):
        self.terminal = terminal

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 1, 1.0, self.terminal, False, {}


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
@pytest.mark.parametrize("terminal, expected", [(True, 0.5 * 1.0), (False, 0.5 * (1.0 + 0.9 * 4.0))])
def test_truncation_bootstraps_termination_does_not(cls, terminal, expected):
    env = TimeLimit(_Chain(terminal), max_episode_steps=1)
    agent = cls(n_states=2, n_actions=1, alpha=0.5, gamma=0.9, epsilon=0.0, rng=np.random.default_rng(0))
    agent.q = np.array([[0.0], [4.0]])
    returns = train(agent, env, 1)
    assert agent.q[0, 0] == pytest.approx(expected)
    assert returns.tolist() == [1.0]


def test_max_steps_bounds_episodes_of_an_env_without_time_limit():
    env = gym.make(CLIFF)
    agent = _cliff_agent(QLearning)
    agent.epsilon = 1.0
    lengths = []

    class Count(gym.Wrapper):
        def reset(self, **kw):
            lengths.append(0)
            return self.env.reset(**kw)

        def step(self, a):
            lengths[-1] += 1
            return self.env.step(a)

    train(agent, Count(env), 5, max_steps=7)
    assert max(lengths) <= 7 and 7 in lengths


def test_train_epsilon_decays_once_per_episode():
    agent = QLearning(n_states=16, n_actions=4, alpha=0.5, gamma=0.9, epsilon=1.0, epsilon_decay=0.5,
                      rng=np.random.default_rng(0))
    train(agent, gym.make("FrozenLake-v1"), 3, np.random.default_rng(0))
    assert agent.epsilon == 0.125


def test_train_is_repeatable_with_the_same_seeds():
    runs = []
    for _ in range(2):
        agent = QLearning(n_states=16, n_actions=4, alpha=0.5, gamma=0.9, epsilon=0.1, rng=np.random.default_rng(5))
        runs.append((train(agent, gym.make("FrozenLake-v1"), 50, np.random.default_rng(6)), agent.q.copy()))  # slippery
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_train_refuses_mismatched_or_continuous_spaces():
    agent = QLearning(n_states=16, n_actions=4, alpha=0.5, gamma=0.9, epsilon=0.1, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="sized for 16 states"):
        train(agent, gym.make(CLIFF), 1)
    with pytest.raises(ValueError, match="Discrete observation"):
        train(agent, gym.make("CartPole-v1"), 1)
    with pytest.raises(ValueError, match="episodes"):
        train(agent, gym.make("FrozenLake-v1"), -1)


# --- save / load --------------------------------------------------------------------------------


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_save_and_load_round_trip(tmp_path, cls, cliff_runs):
    agent = cliff_runs[cls.name][0]
    written = agent.save(tmp_path / "cliff")
    assert written == tmp_path / "cliff.npy" and written.exists()
    loaded = cls.load(written, alpha=0.5, gamma=1.0, epsilon=0.0, rng=np.random.default_rng(0))
    assert type(loaded) is cls
    np.testing.assert_array_equal(loaded.q, agent.q)
    env = gym.make(CLIFF)
    assert greedy_path(loaded, env) == greedy_path(agent, env)
    # a plain numpy file any tool reads, no pickle
    np.testing.assert_array_equal(np.load(written, allow_pickle=False), agent.q)


def test_load_refuses_pickles_and_wrong_files(tmp_path):
    objects = tmp_path / "objects.npy"
    np.save(objects, np.array([[{"a": 1}]], dtype=object), allow_pickle=True)
    flat = tmp_path / "flat.npy"
    np.save(flat, np.zeros(4))
    bad = tmp_path / "bad.npy"
    np.save(bad, np.array([[1.0, np.nan]]))
    text = tmp_path / "text.npy"
    text.write_text("not numpy")
    for path, words in [(objects, "not a .npy Q-table"), (flat, "no 2-D"), (bad, "not finite"),
                        (text, "not a .npy Q-table"), (tmp_path / "missing.npy", "no Q-table file")]:
        with pytest.raises(AgentConfigError, match=words):
            load_q(path)
