"""Tabular agents: hand-computed updates, epsilon-greedy choice, configuration and learning."""

from __future__ import annotations

from collections import Counter

import gymnasium as gym
import numpy as np
import pytest

from tui_irl.base.errors import UserError
from tui_irl.core.agents import AGENTS, AgentConfigError, QLearning, Sarsa


def make(cls=QLearning, *, seed=0, n_states=16, n_actions=4, **kw):
    params = dict(alpha=0.5, gamma=0.9, epsilon=0.0)
    params.update(kw)
    return cls(n_states=n_states, n_actions=n_actions, rng=np.random.default_rng(seed), **params)


def test_agent_registry():
    assert AGENTS == {"q": QLearning, "sarsa": Sarsa}


def test_q_starts_at_zero():
    agent = make(n_states=5, n_actions=3)
    assert agent.q.shape == (5, 3)
    assert agent.q.dtype == np.float64
    assert not agent.q.any()


# --- single updates, computed by hand -----------------------------------------------------------


def seeded(cls):
    """alpha 0.5, gamma 0.9; Q(3,1) = 2 and Q(4,.) = [1, 4, -2, 0.5]."""
    agent = make(cls)
    agent.q[3, 1] = 2.0
    agent.q[4] = [1.0, 4.0, -2.0, 0.5]
    return agent


def test_qlearning_update_non_terminal():
    agent = seeded(QLearning)
    delta = agent.update(3, 1, 1.0, 4, False)
    # target = 1 + 0.9 * max(1, 4, -2, 0.5) = 4.6; new = 2 + 0.5 * (4.6 - 2) = 3.3
    assert agent.q[3, 1] == pytest.approx(3.3)
    assert delta == pytest.approx(1.3)


def test_qlearning_update_terminal():
    agent = seeded(QLearning)
    delta = agent.update(3, 1, 10.0, 4, True)
    # no bootstrap: target = 10; new = 2 + 0.5 * (10 - 2) = 6
    assert agent.q[3, 1] == pytest.approx(6.0)
    assert delta == pytest.approx(4.0)


def test_qlearning_ignores_next_action():
    agent = seeded(QLearning)
    agent.update(3, 1, 1.0, 4, False, next_action=2)
    # still the max over Q(4,.): 1 + 0.9 * 4 = 4.6 -> 3.3 (Sarsa with a'=2 would give 0.6)
    assert agent.q[3, 1] == pytest.approx(3.3)


def test_sarsa_update_non_terminal():
    agent = seeded(Sarsa)
    delta = agent.update(3, 1, 1.0, 4, False, next_action=2)
    # target = 1 + 0.9 * Q(4,2) = 1 - 1.8 = -0.8; new = 2 + 0.5 * (-0.8 - 2) = 0.6
    assert agent.q[3, 1] == pytest.approx(0.6)
    assert delta == pytest.approx(-1.4)


def test_sarsa_update_terminal_needs_no_next_action():
    agent = seeded(Sarsa)
    delta = agent.update(3, 1, -10.0, 4, True)
    # target = -10; new = 2 + 0.5 * (-10 - 2) = -4
    assert agent.q[3, 1] == pytest.approx(-4.0)
    assert delta == pytest.approx(-6.0)


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_update_touches_only_one_entry(cls):
    agent = seeded(cls)
    before = agent.q.copy()
    agent.update(3, 1, 1.0, 4, False, next_action=1)
    changed = np.argwhere(agent.q != before)
    assert changed.tolist() == [[3, 1]]


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_update_with_gamma_zero_and_alpha_one(cls):
    agent = make(cls, alpha=1.0, gamma=0.0)
    agent.q[0, 0] = 7.0
    agent.q[1] = [100.0, 100.0, 100.0, 100.0]
    # alpha 1 replaces the value by the target; gamma 0 makes the target the reward: 2.5
    delta = agent.update(0, 0, 2.5, 1, False, next_action=0)
    assert agent.q[0, 0] == 2.5
    assert delta == pytest.approx(2.5 - 7.0)


def test_two_updates_accumulate():
    agent = make(QLearning, alpha=0.5, gamma=0.9)
    agent.update(0, 3, 10.0, 1, True)  # 0 + 0.5 * 10 = 5
    agent.update(0, 3, 10.0, 1, True)  # 5 + 0.5 * (10 - 5) = 7.5
    assert agent.q[0, 3] == pytest.approx(7.5)


def test_sarsa_needs_next_action_unless_terminated():
    agent = seeded(Sarsa)
    before = agent.q.copy()
    with pytest.raises(ValueError, match="next_action"):
        agent.update(3, 1, 1.0, 4, False)
    np.testing.assert_array_equal(agent.q, before)


# --- epsilon decay ------------------------------------------------------------------------------


def test_end_episode_decays_to_the_floor():
    agent = make(epsilon=1.0, epsilon_decay=0.5, epsilon_min=0.1)
    seen = []
    for _ in range(6):
        agent.end_episode()
        seen.append(agent.epsilon)
    # 1 -> 0.5 -> 0.25 -> 0.125 -> max(0.1, 0.0625) = 0.1 -> 0.1 -> 0.1
    assert seen == pytest.approx([0.5, 0.25, 0.125, 0.1, 0.1, 0.1])
    assert min(seen) >= 0.1


def test_end_episode_without_decay_keeps_epsilon():
    agent = make(epsilon=0.3)  # epsilon_decay defaults to 1
    for _ in range(10):
        agent.end_episode()
    assert agent.epsilon == 0.3


def test_end_episode_decay_factor():
    agent = make(epsilon=0.8, epsilon_decay=0.9, epsilon_min=0.0)
    agent.end_episode()
    agent.end_episode()
    assert agent.epsilon == pytest.approx(0.8 * 0.9 * 0.9)  # 0.648


# --- act() --------------------------------------------------------------------------------------


def test_act_greedy_unique_best():
    agent = make(epsilon=0.0)
    agent.q[2] = [0.0, 1.0, 7.0, 2.0]
    results = {agent.act(2) for _ in range(200)}
    assert results == {(2, False)}


def test_act_greedy_negative_values():
    agent = make(epsilon=0.0)
    agent.q[5] = [-3.0, -1.0, -2.0, -4.0]
    assert {agent.act(5) for _ in range(50)} == {(1, False)}


def test_act_greedy_breaks_ties_at_random():
    agent = make(epsilon=0.0, seed=3)
    agent.q[0] = [0.0, 5.0, 1.0, 5.0]
    draws = [agent.act(0) for _ in range(400)]
    assert all(explored is False for _, explored in draws)
    counts = Counter(a for a, _ in draws)
    assert set(counts) == {1, 3}  # both tied actions, never 0 or 2
    assert 120 <= counts[1] <= 280  # about half each (binomial sd 10)


def test_greedy_breaks_ties_at_random():
    agent = make(epsilon=0.0, seed=4)
    agent.q[7] = [2.0, 2.0, 2.0, 1.0]
    assert {agent.greedy(7) for _ in range(300)} == {0, 1, 2}


def test_act_all_equal_covers_all_actions():
    agent = make(epsilon=0.0, seed=5)
    assert {agent.act(9)[0] for _ in range(300)} == {0, 1, 2, 3}


def test_act_epsilon_one_is_uniform_and_explored():
    agent = make(epsilon=1.0, seed=11)
    agent.q[0] = [0.0, 0.0, 100.0, 0.0]  # a clear greedy action must not matter
    draws = [agent.act(0) for _ in range(2000)]
    assert all(explored for _, explored in draws)
    counts = Counter(a for a, _ in draws)
    assert set(counts) == {0, 1, 2, 3}
    for a in range(4):
        assert 0.2 <= counts[a] / 2000 <= 0.3  # 0.25 each; sd about 0.01


def test_act_explored_share_near_epsilon():
    agent = make(epsilon=0.3, seed=12)
    agent.q[0] = [0.0, 0.0, 1.0, 0.0]
    draws = [agent.act(0) for _ in range(2000)]
    share = sum(explored for _, explored in draws) / 2000
    assert 0.25 <= share <= 0.35  # sd sqrt(0.21/2000) ~ 0.01
    # non-explored choices are always the greedy action 2
    assert {a for a, explored in draws if not explored} == {2}


def test_act_is_reproducible_with_a_seed():
    a = make(epsilon=0.5, seed=21)
    b = make(epsilon=0.5, seed=21)
    assert [a.act(0) for _ in range(100)] == [b.act(0) for _ in range(100)]


def test_act_draws_from_uniform():
    agent = make(epsilon=0.5)
    agent.q[0] = [0.0, 0.0, 0.0, 9.0]
    numbers = iter([0.4, 0.6])  # 0.4 < 0.5: explore, action int(0.6 * 4) = 2
    agent.uniform = lambda: next(numbers)
    assert agent.act(0) == (2, True)
    agent.uniform = lambda: 0.9  # 0.9 >= 0.5: greedy, the unique best 3
    assert agent.act(0) == (3, False)


# --- configuration ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, value",
    [
        ("alpha", 0.0),
        ("alpha", 1.5),
        ("alpha", -0.2),
        ("gamma", -0.1),
        ("gamma", 1.1),
        ("epsilon", 2.0),
        ("epsilon", -0.1),
        ("epsilon_decay", 0.0),
        ("epsilon_decay", 1.01),
        ("epsilon_min", -0.1),
        ("epsilon_min", 1.5),
        ("alpha", "fast"),
        ("gamma", None),
        ("alpha", float("nan")),
    ],
)
@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_bad_hyperparameters(cls, name, value):
    with pytest.raises(AgentConfigError) as info:
        make(cls, **{name: value})
    assert name in str(info.value)
    assert isinstance(info.value, UserError)


@pytest.mark.parametrize(
    "kw",
    [
        dict(alpha=1.0),
        dict(gamma=0.0),
        dict(gamma=1.0),
        dict(epsilon=0.0),
        dict(epsilon=1.0),
        dict(epsilon_decay=1.0),
        dict(epsilon_min=1.0),
        dict(alpha="0.25"),
    ],
)
def test_edge_hyperparameters_are_accepted(kw):
    agent = make(**kw)
    for name, value in kw.items():
        assert getattr(agent, name) == float(value)


def test_bad_sizes_and_rng():
    with pytest.raises(AgentConfigError):
        make(n_states=0)
    with pytest.raises(AgentConfigError):
        make(n_actions=0)
    with pytest.raises(TypeError):
        QLearning(n_states=2, n_actions=2, alpha=0.5, gamma=0.9, epsilon=0.1, rng=0)


# --- the q property -----------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(16,), (4, 16), (16, 3), (16, 4, 1)])
def test_q_setter_rejects_wrong_shape(shape):
    agent = make()
    with pytest.raises(ValueError, match="shape"):
        agent.q = np.zeros(shape)


def test_writes_through_q_are_seen_by_act():
    agent = make(epsilon=0.0)
    agent.q[6, 2] = 1.0
    assert agent.act(6) == (2, False)
    agent.q[6] = [0.0, 3.0, 1.0, 0.0]
    assert agent.act(6) == (1, False)
    assert agent.greedy(6) == 1


def test_assigned_table_is_used():
    agent = make(epsilon=0.0)
    table = np.zeros((16, 4))
    table[0, 3] = 2.0
    agent.q = table
    assert agent.act(0) == (3, False)
    agent.q[0, 0] = 5.0
    assert agent.act(0) == (0, False)


@pytest.mark.parametrize(
    "convert",
    [
        lambda t: np.asfortranarray(t),  # not C-contiguous
        lambda t: t.astype(np.int32),  # not float64
        lambda t: t.tolist(),  # a plain list
    ],
)
def test_assigned_table_in_other_forms(convert):
    table = np.zeros((16, 4))
    table[1] = [0, 0, 0, 4]
    table[2] = [0, 9, 0, 0]
    agent = make(epsilon=0.0)
    agent.q = convert(table)
    assert agent.act(1) == (3, False)
    assert agent.act(2) == (1, False)
    np.testing.assert_array_equal(agent.q, table)


def test_read_only_table_is_copied():
    table = np.zeros((16, 4))
    table.flags.writeable = False
    agent = make()
    agent.q = table
    agent.update(0, 0, 10.0, 1, True)  # must not fail on a read-only buffer
    assert agent.q[0, 0] == 5.0  # 0 + 0.5 * 10
    assert table[0, 0] == 0.0


def test_values_and_greedy_policy():
    agent = make()
    agent.q[0] = [1.0, 3.0, 3.0, 2.0]
    agent.q[1] = [-1.0, -2.0, -0.5, -3.0]
    assert agent.values()[:2].tolist() == [3.0, -0.5]
    assert agent.greedy_policy()[:2].tolist() == [1, 2]  # first of the tied 1 and 2


# --- numpy integer states -----------------------------------------------------------------------


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_numpy_integer_states(cls):
    ints = make(cls, epsilon=0.5, seed=9)
    nps = make(cls, epsilon=0.5, seed=9)
    for agent in (ints, nps):
        agent.q[4] = [1.0, 4.0, -2.0, 0.5]
        agent.q[3, 1] = 2.0
    a_int = ints.act(3)
    a_np = nps.act(np.int64(3))
    assert a_int == a_np
    assert type(a_np[0]) is int
    d_int = ints.update(3, 1, 1.0, 4, False, next_action=2)
    d_np = nps.update(np.int64(3), np.int64(1), 1.0, np.int64(4), False, next_action=np.int64(2))
    assert d_np == d_int
    np.testing.assert_array_equal(nps.q, ints.q)
    assert nps.greedy(np.int64(4)) == 1


# --- learning FrozenLake ------------------------------------------------------------------------


def greedy_reaches_goal(env, q) -> bool:
    s, _ = env.reset(seed=0)
    for _ in range(100):
        s, r, term, trunc, _ = env.step(int(np.argmax(q[s])))
        if term or trunc:
            return term and r == 1.0
    return False


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_learns_frozenlake_deterministic(cls):
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=False)
    agent = cls(
        n_states=env.observation_space.n,
        n_actions=env.action_space.n,
        alpha=0.5,
        gamma=0.95,
        epsilon=1.0,
        epsilon_decay=0.995,
        epsilon_min=0.05,
        rng=np.random.default_rng(2024),
    )
    env.reset(seed=1)
    for _ in range(2000):
        s, _ = env.reset()
        a, _ = agent.act(s)
        while True:
            s2, r, term, trunc, _ = env.step(a)
            a2, _ = agent.act(s2)
            agent.update(s, a, r, s2, term, next_action=a2)
            s, a = s2, a2
            if term or trunc:
                break
        agent.end_episode()
    assert agent.epsilon == pytest.approx(0.05)
    assert greedy_reaches_goal(env, agent.q)
    # The shortest path from (0,0) to the goal (3,3) is six moves with reward 1 on the last, so
    # Q*(start) = 0.95**5 = 0.7738; both agents start at 0 and move by convex steps towards
    # targets bounded by Q*, so the learned value is positive and never above it.
    assert 0.0 < agent.q[0].max() <= 0.95**5 + 1e-12


# --- impossible input is refused ------------------------------------------------------------------


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
@pytest.mark.parametrize("call, message", [
    (lambda a: a.act(16), "state 16 is out of range: this agent has states 0 to 15"),
    (lambda a: a.act(-1), "state -1 is out of range"),
    (lambda a: a.act(2.0), "state must be a whole number from 0 to 15, not 2.0"),
    (lambda a: a.act(True), "state must be a whole number"),
    (lambda a: a.greedy(16), "state 16 is out of range"),
    (lambda a: a.update(0, 4, 1.0, 1, False, 0), "action 4 is out of range: this agent has actions 0 to 3"),
    (lambda a: a.update(0, -1, 1.0, 1, True), "action -1 is out of range"),
    (lambda a: a.update(16, 0, 1.0, 1, True), "state 16 is out of range"),
    (lambda a: a.update(0, 0, 1.0, 16, False, 0), "state 16 is out of range"),
    (lambda a: a.update(0, 0, 1.0, 1, False, 4), "action 4 is out of range"),
    (lambda a: a.update(0, "1", 1.0, 1, True), "action must be a whole number from 0 to 3, not '1'"),
])
def test_out_of_range_states_and_actions_are_refused(cls, call, message):
    agent = make(cls)
    agent.q[:] = np.arange(64.0).reshape(16, 4)  # a table a stray write would show up in
    before = agent.q.copy()
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call(agent)
    np.testing.assert_array_equal(agent.q, before)


@pytest.mark.parametrize("cls", [QLearning, Sarsa])
def test_the_last_state_and_action_are_accepted(cls):
    agent = make(cls, n_states=3, n_actions=2)
    agent.update(2, 1, 1.0, 2, False, next_action=1)
    assert agent.q[2, 1] != 0.0 and np.count_nonzero(agent.q) == 1
    assert agent.act(np.int32(2))[0] in (0, 1)
