"""Many independent training sessions at once: one agent per seed, advanced together in numpy.

::

    result = run_batch(SessionConfig(teacher="oracle", episodes=100), seeds=range(1000))
    result.success_rate()        # (1000,): each agent's share of episodes that reached the goal
    result.q                     # (1000, n_states, 4): the final Q-tables

Agent ``i`` *is* the :class:`~tui_irl.session.loop.Session` of ``seeds[i]`` driven by
:meth:`~tui_irl.session.loop.Session.teacher_step` to the end (as ``train --headless --seed s``
runs it), number for number: the same episodes, the same figures, the same final Q-table.

* The rules are the loop's own: ε-greedy with random ties, the TD targets and ε's decay from
  :mod:`tui_irl.core.rules`; the feedback modes from :mod:`.modes`; the teacher's decision and
  budget from its :class:`~.teachers.Teacher` object (its :meth:`~.teachers.Teacher.judge`,
  :meth:`~.teachers.Teacher.chance` and :meth:`~.teachers.Teacher.speaks`, tabulated over every
  state and action); SARSA's deferred update under ``veto`` as the loop makes it.
* Random numbers: each agent has its seed's own generator, ``numpy.random.default_rng(seed)``
  as the session's, and a cursor into a block of its numbers; an agent draws its next number
  only where its session would (start cell, ε-greedy choice and tie-break, a noisy, probabilistic
  or fitted teacher), in the session's order.

A vector step makes one decision for every agent still training, with a fixed number of array
operations whatever the number of agents; an agent whose episodes are done drops out.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tui_irl.core.env import Warehouse
from tui_irl.core.planning import value_iteration
from tui_irl.core.rules import egreedy_many, epsilon_schedule, td_step, td_target
from tui_irl.session.config import SessionConfig
from tui_irl.session.modes import defers_update, executes, human_reward_used, learned_reward
from tui_irl.session.teachers import Teacher, make_teacher, needs_plan, parse_teacher

GOAL, HAZARD, TIMEOUT = 0, 1, 2
"""Outcome codes of :attr:`BatchResult.outcome`."""
OUTCOME_NAMES = ("goal", "hazard", "timeout")
"""The outcome names of the session log, by code."""

_PROGRESS_SECONDS = 0.1
_BLOCK = 512
"""Random numbers kept per agent; refilled from its generator as they run low."""
_TALLIES = {"env_reward": np.float64, "human_reward": np.float64, "explored": np.int64,
            "feedback": np.int64, "rejects": np.int64, "decisions": np.int64}
"""The figures of an episode added up step by step, as the loop adds them (:class:`BatchResult`)."""
_REFILL_EVERY = 8
"""Decisions between two looks for agents whose numbers run low."""
_MOST_DRAWS = 6
"""Numbers one decision draws at most: teacher 1, SARSA's next action 2, a new episode's start
cell 1 and first proposal 2."""


@dataclass(eq=False)
class BatchResult:
    """What :func:`run_batch` trained: per-episode figures and final Q-tables, one row per agent.

    The per-episode arrays have shape ``(n_agents, episodes)``; row ``i`` belongs to
    ``seeds[i]``.
    """

    config: SessionConfig
    """The configuration every agent ran with (its ``seed`` aside: agent ``i`` ran with ``seeds[i]``)."""
    seeds: np.ndarray
    """The agents' seeds, ``(n_agents,)``."""
    steps: np.ndarray
    """Executed steps of each episode (vetoed proposals are not steps)."""
    env_reward: np.ndarray
    """Total environment reward of each episode."""
    human_reward: np.ndarray
    """Total human reward of each episode that entered an update (as the log counts it)."""
    outcome: np.ndarray
    """How each episode ended: :data:`GOAL` 0, :data:`HAZARD` 1, :data:`TIMEOUT` 2 (int8)."""
    explored: np.ndarray
    """Executed steps of each episode whose action was exploratory."""
    feedback: np.ndarray
    """Decisions of each episode with feedback (the teacher's advice)."""
    rejects: np.ndarray
    """Decisions of each episode that rejected the proposal."""
    decisions: np.ndarray
    """All decisions of each episode, vetoed ones included."""
    epsilon: np.ndarray
    """ε in effect during each episode."""
    total_human_reward: np.ndarray
    """Each agent's human reward that entered an update, summed step by step as the metrics of
    its log sum it, ``(n_agents,)``."""
    q: np.ndarray
    """The final Q-tables, ``(n_agents, n_states, 4)``."""
    agent_steps: int
    """Decisions made, summed over the agents."""
    wall_time: float
    """Seconds the training took."""

    @property
    def n_agents(self) -> int:
        """Number of agents (seeds)."""
        return int(self.seeds.shape[0])

    @property
    def episodes(self) -> int:
        """Episodes per agent."""
        return int(self.steps.shape[1])

    def success_rate(self) -> np.ndarray:
        """Each agent's share of episodes that ended on the goal, ``(n_agents,)``."""
        return (self.outcome == GOAL).mean(axis=1)

    def hazard_rate(self) -> np.ndarray:
        """Each agent's share of episodes that ended on a hazard."""
        return (self.outcome == HAZARD).mean(axis=1)

    def timeout_rate(self) -> np.ndarray:
        """Each agent's share of episodes cut off at the step limit."""
        return (self.outcome == TIMEOUT).mean(axis=1)

    def avg_steps(self) -> np.ndarray:
        """Each agent's mean executed steps per episode."""
        return self.steps.mean(axis=1)

    def avg_total_reward(self) -> np.ndarray:
        """Each agent's mean total environment reward per episode."""
        return self.env_reward.mean(axis=1)

    def exploration_rate(self) -> np.ndarray:
        """Each agent's share of executed actions that were exploratory."""
        return self.explored.sum(axis=1) / self.steps.sum(axis=1)

    def agent_steps_per_second(self) -> float:
        """Decisions per second of wall time, summed over the agents."""
        return self.agent_steps / self.wall_time if self.wall_time > 0 else float("inf")

    def episode_records(self, i: int) -> list[dict]:
        """Agent ``i``'s episodes as the session log's ``episode`` records would give them."""
        rows = zip(self.steps[i].tolist(), self.env_reward[i].tolist(), self.human_reward[i].tolist(),
                   self.outcome[i].tolist(), self.epsilon[i].tolist(), self.explored[i].tolist(),
                   self.feedback[i].tolist(), self.decisions[i].tolist(), strict=True)
        return [
            {"type": "episode", "episode": e, "steps": st, "env_reward": er, "human_reward": hr,
             "outcome": OUTCOME_NAMES[oc], "epsilon": ep, "explored": ex / st if st else 0.0,
             "feedback": fb, "decisions": dc}
            for e, (st, er, hr, oc, ep, ex, fb, dc) in enumerate(rows)
        ]


class _Streams:
    """Each agent's uniform numbers: its seed's generator, a block of numbers and a cursor.

    The numbers of agent ``i`` are those of successive ``default_rng(seeds[i]).random()`` calls
    (``random(n)`` gives the same doubles, in order): the session's stream of that seed.
    """

    def __init__(self, seeds: Sequence[int]) -> None:
        self.gens = [np.random.default_rng(seed) for seed in seeds]
        self.buf = np.stack([g.random(_BLOCK) for g in self.gens])
        self.flat = self.buf.reshape(-1)
        self.pos = np.arange(len(self.gens), dtype=np.int64) * _BLOCK
        """Where each agent's next number is in :attr:`flat`."""

    def take(self, agents: np.ndarray) -> np.ndarray:
        """The next number of each agent in ``agents`` (an int array), advancing their cursors."""
        p = self.pos[agents]
        self.pos[agents] = p + 1
        return self.flat.take(p)

    def peek(self, agents: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The next two numbers of each agent in ``agents``, and where they are (for :meth:`skip`)."""
        p = self.pos[agents]
        return self.flat.take(p), self.flat.take(p + 1), p

    def skip(self, agents: np.ndarray, at: np.ndarray, drawn: np.ndarray) -> None:
        """Advance the cursors of ``agents``, at ``at``, past ``drawn`` numbers each."""
        self.pos[agents] = at + drawn

    def refill(self, decisions: int) -> None:
        """Make sure every agent has the numbers of ``decisions`` more decisions waiting."""
        row = np.arange(len(self.gens), dtype=np.int64) * _BLOCK
        low = np.flatnonzero(self.pos - row > _BLOCK - decisions * _MOST_DRAWS)
        for i in low.tolist():
            p = int(self.pos[i] - row[i])
            rest = _BLOCK - p
            self.buf[i, :rest] = self.buf[i, p:]
            self.buf[i, rest:] = self.gens[i].random(p)
            self.pos[i] = row[i]


class _Tables:
    """The environment, teacher and mode rules of a configuration, by flat ``s * 4 + a``.

    Verdicts are coded ``v + 1`` with ``v`` = 0 a silent accept, +1 an advised accept, −1 a
    reject; the per-verdict tables are ``(n_states * 4, 3)``.
    """

    def __init__(self, config: SessionConfig) -> None:
        env = Warehouse(layout=config.layout, max_steps=config.max_steps, goal_reward=config.goal_reward,
                        hazard_reward=config.hazard_reward, step_reward=config.step_reward)
        self.env = env
        n = env.n_states * env.n_actions
        goal = env.layout.index(env.layout.goal)
        self.next = np.empty(n, np.int64)
        self.env_reward = np.empty(n)
        self.terminated = np.empty(n, bool)
        self.code = np.empty(n, np.int8)
        for i in range(n):
            s2, r, term = env.transition(i // 4, i % 4)
            self.next[i], self.env_reward[i], self.terminated[i] = s2, r, term
            self.code[i] = (GOAL if s2 == goal else HAZARD) if term else TIMEOUT
        spec = parse_teacher(config.teacher)
        plan = value_iteration(env, config.gamma) if needs_plan(spec) else None
        self.teacher: Teacher = make_teacher(spec, plan, np.random.default_rng(0), config.reward_size,
                                             layout=config.layout)
        self.silent = spec.name == "none"
        self.verdict = np.zeros((n, 2), np.int64)  # v + 1 by (entry, lucky)
        chance = np.full(n, np.nan)
        if not self.silent:
            code = {None: 1, True: 2, False: 0}
            for i in range(n):
                for lucky in (False, True):
                    self.verdict[i, int(lucky)] = code[self.teacher.judge(i // 4, i % 4, lucky)]
                c = self.teacher.chance(i // 4, i % 4)
                chance[i] = np.nan if c is None else c
        self.draws = not np.isnan(chance).all()
        self.chance = chance
        mode = config.mode
        self.executes = np.zeros(3, bool)
        self.human_counted = np.zeros(3)
        self.reward = np.empty((n, 3))
        """The reward the update uses, by ``(entry, v + 1)`` (flat: ``entry * 3 + v + 1``)."""
        for v in range(3):
            decision, human, advised = self.teacher.feedback({0: False, 1: None, 2: True}[v])
            self.executes[v] = executes(mode, decision)
            self.human_counted[v] = human if advised and human_reward_used(mode, decision) else 0.0
            for i in range(n):
                env_r = self.env_reward[i] if self.executes[v] else 0.0
                self.reward[i, v] = learned_reward(mode, decision, float(env_r), human)
        self.free = np.asarray(env.free_states, dtype=np.int64)
        self.start = None if env.start is None else env.layout.index(env.start)


def run_batch(
    config: SessionConfig,
    seeds: Sequence[int],
    *,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Train one agent per seed, all at once, each for ``config.episodes`` episodes.

    Agent ``i`` is the session of ``config.replace(seed=seeds[i])`` driven by its teacher.

    Args:
        config: what every agent trains on and how (teacher, mode, algorithm, budget).
        seeds: one per agent: the seed of its session.
        progress: called now and then (at most every 0.1 s, and at the end) with the number of
            episodes finished so far summed over the agents, out of ``len(seeds) * episodes``.

    Returns:
        The :class:`BatchResult`.

    Raises:
        ValueError: if there are no seeds, or a seed is not a whole number ≥ 0.
    """
    given = list(seeds)
    seed_list = [int(s) for s in given]
    if not seed_list:
        raise ValueError("run_batch needs at least one seed")
    if any(s < 0 or s != v for s, v in zip(seed_list, given, strict=True)):
        raise ValueError("seeds must be whole numbers >= 0")
    started = time.perf_counter()
    tab = _Tables(config)
    teacher = tab.teacher
    n_agents, n_eps, max_steps = len(seed_list), config.episodes, config.max_steps
    n_states = tab.env.n_states
    alpha, gamma = float(config.alpha), float(config.gamma)
    sarsa = config.algo == "sarsa"
    defer = defers_update(config.algo, config.mode)
    vetoes = config.mode == "veto" and not tab.silent  # else every action is executed
    budget = teacher.budget
    schedule = np.array(epsilon_schedule(*config.exploration(), n_eps + 1))
    streams = _Streams(seed_list)
    rows = n_agents * n_states
    q = np.zeros((4, rows))  # action-major: Q(agent's state g, a) is q[a, g]
    qflat = q.reshape(-1)

    shape = (n_agents, n_eps)
    out = {name: np.zeros(shape, kind) for name, kind in _TALLIES.items()}
    out_steps = np.zeros(shape, np.int64)
    out_code = np.zeros(shape, np.int8)

    # The agents still training (every array of these names has one entry each).
    aid = np.arange(n_agents, dtype=np.int64)
    base = aid * n_states  # the first row of the agent's Q-table
    episode = np.zeros(n_agents, np.int64)
    eps = np.full(n_agents, schedule[0])
    t = np.zeros(n_agents, np.int64)
    tally = {name: np.zeros(n_agents, kind) for name, kind in _TALLIES.items()}  # the episode's
    used = np.zeros(n_agents, np.int64)
    total_human = np.zeros(n_agents)
    waits = np.zeros(n_agents, bool)  # SARSA under veto: an executed step's update waits
    wait_qi = np.zeros(n_agents, np.int64)
    wait_reward = np.zeros(n_agents)

    def start_states(lanes: np.ndarray) -> np.ndarray:
        if tab.start is not None:
            return np.full(lanes.shape[0], tab.start, np.int64)
        u = streams.take(aid[lanes])
        return tab.free[(u * len(tab.free)).astype(np.int64)]

    def propose(lanes: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        agents = aid[lanes]
        first, second, at = streams.peek(agents)
        action, explored, drawn = egreedy_many(q.take(base[lanes] + states, axis=1), eps[lanes], first, second)
        streams.skip(agents, at, drawn)
        return action, explored

    everyone = np.arange(n_agents)
    s = start_states(everyone)
    action, explored = propose(everyone, s)
    decision_number = 0
    finished = 0
    last_report = started
    agent_steps = 0
    while aid.shape[0]:
        n = aid.shape[0]
        if decision_number % _REFILL_EVERY == 0:
            streams.refill(_REFILL_EVERY)
        si = s * 4 + action  # the proposal's entry in the tables
        qi = action * rows + base + s  # and in the Q-tables
        # The teacher's decision (teacher.decide's rule, tabulated).
        if tab.silent:
            v = np.ones(n, np.int64)
        else:
            speaks = teacher.speaks(decision_number)
            can = np.full(n, speaks) if budget is None else (used < budget) & speaks
            lucky = np.zeros(n, np.int64)
            if tab.draws:
                asked = np.flatnonzero(can)
                lucky[asked] = streams.take(aid[asked]) < tab.chance[si[asked]]
            v = np.where(can, tab.verdict[si, lucky], 1)
            used += v != 1
        ran = tab.executes[v] if vetoes else np.True_
        rejected = v == 0
        # SARSA under veto: an executed action completes the update waiting before it (a' = a).
        if defer:
            made = np.flatnonzero(waits & ran)
            if made.size:
                w = wait_qi[made]
                qflat[w] = td_step(qflat[w], td_target(wait_reward[made], gamma, qflat[qi[made]]), alpha)
                waits[made] = False
        if vetoes:
            ns = np.where(ran, tab.next.take(si), s)
            env_r = np.where(ran, tab.env_reward.take(si), 0.0)
            term = ran & tab.terminated.take(si)
        else:
            ns, env_r, term = tab.next.take(si), tab.env_reward.take(si), tab.terminated.take(si)
        t += ran
        trunc = ran & ~term & (t >= max_steps)
        reward = tab.reward.reshape(-1).take(si * 3 + v)
        old = qflat.take(qi)
        goes_on = ran & ~term  # vetoed and terminated steps learn r alone
        if sarsa:  # a' is drawn before the update (only where the episode goes on)
            chosen = np.zeros(n, np.int64)
            explored_next = np.zeros(n, bool)
            later = np.flatnonzero(goes_on)
            if later.size:
                chosen[later], explored_next[later] = propose(later, ns[later])
            next_value = qflat.take(chosen * rows + base + ns)
        else:
            next_value = q.take(base + ns, axis=1).max(axis=0)
        target = np.where(goes_on, td_target(reward, gamma, next_value), reward)
        new = td_step(old, target, alpha)
        if defer:  # executed, the episode goes on: the update waits for the next action taken
            later = ran & ~term & ~trunc
            new = np.where(later, old, new)
            waits |= later
            wait_qi = np.where(later, qi, wait_qi)
            wait_reward = np.where(later, reward, wait_reward)
        qflat[qi] = new
        # The episode's tallies, as the loop keeps them.
        tally["decisions"] += 1
        if not tab.silent:
            tally["feedback"] += v != 1
            tally["rejects"] += rejected
            human = tab.human_counted[v]
            tally["human_reward"] += human
            total_human[aid] += human
        tally["env_reward"] += env_r
        tally["explored"] += explored & ran
        agent_steps += n
        decision_number += 1
        over = term | trunc
        ended = np.flatnonzero(over)
        # A new proposal where the episode goes on, except where SARSA chose it already.
        need = np.flatnonzero(~over & ~ran if sarsa else ~over)
        if sarsa:
            keep_chosen = np.flatnonzero(ran & ~term & ~trunc)
            action[keep_chosen] = chosen[keep_chosen]
            explored[keep_chosen] = explored_next[keep_chosen]
        s = ns
        if ended.size:
            who, e = aid[ended], episode[ended]
            steps = t[ended]
            out_steps[who, e] = steps
            out_code[who, e] = np.where(term[ended], tab.code[si[ended]], TIMEOUT)
            for name, figure in tally.items():
                out[name][who, e] = figure[ended]
                figure[ended] = 0
            episode[ended] += 1
            eps[ended] = schedule[episode[ended]]
            t[ended] = 0
            going = ended[episode[ended] < n_eps]
            if going.size:
                s[going] = start_states(going)
            need = np.concatenate([need, going])
            done = ended[episode[ended] >= n_eps]
        else:
            done = ended
        if need.size:
            action[need], explored[need] = propose(need, s[need])
        if done.size:
            finished += done.size
            keep = np.flatnonzero(episode < n_eps)
            aid, base, episode, eps, t = aid[keep], base[keep], episode[keep], eps[keep], t[keep]
            tally = {name: figure[keep] for name, figure in tally.items()}
            used, waits, wait_qi, wait_reward = used[keep], waits[keep], wait_qi[keep], wait_reward[keep]
            s, action, explored = s[keep], action[keep], explored[keep]
        if progress is not None and time.perf_counter() - last_report >= _PROGRESS_SECONDS:
            last_report = time.perf_counter()
            progress(int(episode.sum()) + finished * n_eps)
    if progress is not None:
        progress(n_agents * n_eps)
    return BatchResult(
        config=config,
        seeds=np.array(seed_list, dtype=np.int64),
        steps=out_steps,
        outcome=out_code,
        **out,
        epsilon=np.broadcast_to(schedule[:n_eps], shape).copy(),
        total_human_reward=total_human,
        q=np.ascontiguousarray(q.reshape(4, n_agents, n_states).transpose(1, 2, 0)),
        agent_steps=agent_steps,
        wall_time=time.perf_counter() - started,
    )
