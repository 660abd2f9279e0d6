"""Many independent training sessions at once: one agent per seed, advanced together in numpy.

::

    result = run_batch(SessionConfig(teacher="oracle", episodes=100), seeds=range(1000))
    result.success_rate()        # (1000,): each agent's share of episodes that reached the goal
    result.q                     # (1000, n_states, 4): the final Q-tables

Each agent is what a :class:`~tui_irl.session.loop.Session` driven by
:meth:`~tui_irl.session.loop.Session.teacher_step` would be with the same configuration: it runs
exactly ``config.episodes`` episodes, its teacher decides every step, and the feedback modes
``replace``, ``shape`` and ``veto``, Q-learning and SARSA, ε-greedy with random tie-breaking,
ε's decay and the episode ends (terminated, or truncated after ``max_steps`` executed steps) are
those of the loop. A vector step makes one decision for every active agent, with a fixed
number of array operations whatever the number of agents; an agent whose budget is used up
drops out (it is parked on a scratch Q-table until the next compaction removes it).

Random numbers: everything random comes from one generator (``rng``, or by default an SFC64
generator seeded with ``SeedSequence([config.seed, len(seeds), *seeds])``), whose raw 64-bit
output is drawn in bulk, once per vector step. A batch is therefore reproducible — the same
seeds and configuration give the same arrays — but an agent does not replay the session of its
seed number by number: the batch is *statistically* equivalent to the one-session loop run with
those seeds, not bit for bit. (Uniform draws have 32 bits of resolution and the random keys that
break ties 29: the effect on any probability is below 1e-8.) Start cells are drawn for all
episodes up front.

The per-episode totals are kept as running sums written at every step; the environment reward
of an episode follows from its steps and outcome (every move that does not end an episode earns
the step reward, entering the goal or a hazard its reward), and a teacher's human reward from its
advice counts as the log counts it, only where it entered an update: −h per reject, and +h per
advised accept in ``shape`` (an accept in ``replace`` or ``veto`` learns the environment reward).

Memory: the transition table is tiled once per agent (a few times the size of the Q-tables), and
start cells and ε per (agent, episode) are tables the size of one result array.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tui_irl.core.env import Warehouse
from tui_irl.core.planning import value_iteration
from tui_irl.session.config import SessionConfig
from tui_irl.session.loop import human_reward_used
from tui_irl.session.teachers import parse_teacher

GOAL, HAZARD, TIMEOUT = 0, 1, 2
"""Outcome codes of :attr:`BatchResult.outcome`."""
OUTCOME_NAMES = ("goal", "hazard", "timeout")
"""The outcome names of the session log, by code."""

_CHECK_EVERY = 16
"""Vector steps between looks for agents that have finished (and calls to ``progress``)."""
_PROGRESS_SECONDS = 0.1
_COMPACT_SHARE = 8
"""Compact the active set once at least 1/8 of it has finished."""
_NEVER = np.iinfo(np.int64).max
_KEY_MASK = np.uint32(0xFFFFFFF8)
_TWO32 = 2.0**32


@dataclass(eq=False)
class BatchResult:
    """What :func:`run_batch` trained: per-episode figures and final Q-tables, one row per agent.

    The per-episode arrays have shape ``(n_agents, episodes)``; row ``i`` belongs to
    ``seeds[i]``.
    """

    config: SessionConfig
    """The configuration every agent ran with (its ``seed`` is only mixed into the batch's)."""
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


def default_rng(config: SessionConfig, seeds: Sequence[int]) -> np.random.Generator:
    """The generator :func:`run_batch` uses when none is given (every seed counts)."""
    return np.random.Generator(np.random.SFC64(np.random.SeedSequence([config.seed, len(seeds), *seeds])))


def _epsilon_schedule(config: SessionConfig) -> list[float]:
    """ε in effect in each episode, decayed as :meth:`TabularAgent.end_episode` does."""
    eps, out = float(config.epsilon), []
    for _ in range(config.episodes):
        out.append(eps)
        eps = max(float(config.epsilon_min), eps * float(config.epsilon_decay))
    return out


def _model(config: SessionConfig) -> tuple[Warehouse, np.ndarray, np.ndarray, np.ndarray]:
    """The environment and its transitions as flat ``s * 4 + a`` arrays.

    Returns:
        ``(env, next_state, reward, outcome)``; the outcome code of a move that does not end the
        episode is ``TIMEOUT``.
    """
    env = Warehouse(layout=config.layout, max_steps=config.max_steps, goal_reward=config.goal_reward,
                       hazard_reward=config.hazard_reward, step_reward=config.step_reward)
    goal = env.layout.index(env.layout.goal)
    n = env.n_states * env.n_actions
    nxt, rew, code = np.empty(n, np.int64), np.empty(n), np.empty(n, np.int8)
    for i in range(n):
        s2, r, term = env.transition(i // 4, i % 4)
        nxt[i], rew[i] = s2, r
        code[i] = (GOAL if s2 == goal else HAZARD) if term else TIMEOUT
    # The totals rely on each reward following from the outcome (terminal cells, where moves
    # absorb with no reward, are never stood on: every episode starts on a free cell).
    implied = np.array([config.goal_reward, config.hazard_reward, config.step_reward])[code]
    live = ~np.repeat(env.terminal, 4)
    if not np.array_equal(rew[live], implied[live]):
        raise ValueError("the environment's rewards do not follow from the outcomes of its moves")
    return env, nxt, rew, code


def _accept_table(config: SessionConfig, env: Warehouse) -> np.ndarray:
    """``model``'s accept probability of every ``s * 4 + a`` (see :mod:`.model_teacher`)."""
    from tui_irl.session.model_teacher import fit_model

    spec = parse_teacher(config.teacher)
    plan = value_iteration(env, config.gamma)
    return fit_model(spec.path).accept_table(plan.optimal, config.layout).ravel()


def _teacher_table(config: SessionConfig, env: Warehouse) -> np.ndarray | None:
    """The teacher's verdict on every ``s * 4 + a``: +1 accept, −1 reject, 0 silent.

    This is before noise, chance, the ``early`` limit and the budget; None for ``none``.
    ``model`` judges every proposal (its +1 is turned into a reject by chance, as
    :func:`_accept_table` says).
    """
    spec = parse_teacher(config.teacher)
    if spec.name == "none":
        return None
    if spec.name == "model":
        return np.ones(env.n_states * env.n_actions, np.int8)
    plan = value_iteration(env, config.gamma)
    optimal = plan.optimal.ravel()
    verdict = np.where(optimal, 1, -1).astype(np.int8)
    if spec.name in ("importance", "mistake"):
        spread = plan.q.max(axis=1) - plan.q.min(axis=1)
        important = np.repeat(spread > spec.param, 4)
        if spec.name == "importance":
            return verdict * important
        return -(important & ~optimal).astype(np.int8)
    return verdict


def _egreedy(q: np.ndarray, bits: np.ndarray, eps32: np.ndarray, ar4: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ε-greedy choices for a ``(4, n)`` block of Q-rows.

    ``bits`` is ``(5, n)`` uint32 (overwritten): row 4 decides exploration (``bits < ε·2³²``),
    rows 0-3 become the actions' random keys: 29 random bits, then a set bit (so a candidate's
    key is never 0), then the action in the two low bits. Every greedy action (and every action
    when exploring) is a candidate; the candidate with the highest key wins.

    Returns:
        ``(action, explored)``: uint32 actions and the exploration flags, ``(n,)`` each.
    """
    explore = bits[4] < eps32
    cand = q == q.max(axis=0)
    cand |= explore
    keys = bits[:4]
    keys &= _KEY_MASK
    keys |= ar4
    keys *= cand
    best = keys.max(axis=0)
    best &= 3
    return best, explore


class _Tables:
    """Everything a batch looks up, laid out for flat ``take``.

    Agent ``i`` owns the Q-rows ``i*S … i*S+S-1`` (a global state ``g``); the block after the
    last agent's is a scratch table that finished agents are parked on, where every move stays
    put and nothing ends. Q and the tiled transition tables are action-major: entry ``(g, a)``
    is at ``a * n_rows + g``. Slot ``e`` of agent ``i``, ``i*(E+1)+e``, indexes its per-episode
    tables and snapshots; its slot ``E`` is where it lands when it has finished, and that slot's
    start cell is on the scratch table.
    """

    def __init__(self, config: SessionConfig, n_agents: int, rng: np.random.Generator) -> None:
        env, nxt, rew, code = _model(config)
        verdict = _teacher_table(config, env)
        s, e = env.n_states, config.episodes
        self.n_states, self.stride = s, e + 1
        self.n_rows = np.int64((n_agents + 1) * s)
        self.q = np.zeros((4, int(self.n_rows)))
        self.qflat = self.q.reshape(-1)
        blocks = np.arange(n_agents + 1, dtype=np.int64)[:, None] * s

        def tile(table: np.ndarray, parked: float) -> np.ndarray:
            t = np.empty((4, n_agents + 1, s), table.dtype)
            t[:] = table.reshape(s, 4).T[:, None, :]
            t[:, n_agents] = parked
            return t

        nxt_t = tile(nxt, 0) + blocks
        nxt_t[:, n_agents] = blocks[n_agents] + np.arange(s)
        self.next = nxt_t.reshape(-1)
        self.reward = tile(rew, 0.0).reshape(-1)
        self.code = tile(code, TIMEOUT).reshape(-1)
        self.discount = tile(config.gamma * (code == TIMEOUT), config.gamma).reshape(-1)
        """γ where a move bootstraps, 0 where it ends the episode."""
        self.sign = None if verdict is None else tile(verdict, 0).reshape(-1)
        self.accept32 = None
        """``model``: the accept probability · 2³² by flat ``(a, g)`` entry."""
        if parse_teacher(config.teacher).name == "model":
            self.accept32 = tile(_accept_table(config, env) * _TWO32, 0.0).reshape(-1)
        free = np.asarray(env.free_states, dtype=np.int64)
        if env.layout.start is not None:
            starts = np.full((n_agents, e + 1), env.layout.index(env.layout.start), dtype=np.int64)
        else:
            starts = free[rng.integers(len(free), size=(n_agents, e + 1))]
        starts += blocks[:n_agents]
        starts[:, e] = blocks[n_agents, 0] + free[0]
        self.start = starts.reshape(-1)
        eps = np.empty((n_agents, e + 1))
        eps[:] = [*_epsilon_schedule(config), 0.0]
        self.eps32 = (eps * _TWO32).reshape(-1)
        """ε · 2³² by slot: an exploration threshold for 32 random bits."""


def run_batch(
    config: SessionConfig,
    seeds: Sequence[int],
    *,
    rng: np.random.Generator | None = None,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Train one independent agent per seed, all at once, each for ``config.episodes`` episodes.

    Args:
        config: what every agent trains on and how (teacher, mode, algorithm, budget).
        seeds: one per agent; they label the rows of the result and, with ``config.seed``, seed
            the default generator.
        rng: the generator everything random comes from; by default :func:`default_rng`.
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
    if rng is None:
        rng = default_rng(config, seed_list)
    raw = rng.bit_generator.random_raw
    n_agents, n_eps, max_steps = len(seed_list), config.episodes, config.max_steps
    tab = _Tables(config, n_agents, rng)
    q4, qflat, n_rows, stride = tab.q, tab.qflat, tab.n_rows, tab.stride
    next_t, reward_t, code_t, discount_t, sign_t, start_t, eps_t = (
        tab.next, tab.reward, tab.code, tab.discount, tab.sign, tab.start, tab.eps32)
    spec = parse_teacher(config.teacher)
    teacher = sign_t is not None
    name, param, budget = spec.name, spec.param, spec.budget
    sarsa, shape = config.algo == "sarsa", config.mode == "shape"
    veto = config.mode == "veto" and teacher  # without a teacher nothing is ever rejected
    alpha, h = float(config.alpha), float(config.reward_size)
    chance = name in ("noisy", "probabilistic", "model")
    p32 = float(param) * _TWO32 if chance and param is not None else 0.0
    rows = 5 + 5 * sarsa + chance  # random rows per step: proposal, SARSA's next action, teacher

    # Running sums, snapshot at every step into the agent's current slot: after an episode's
    # last step its slot holds the totals up to the episode's end.
    n_slots = n_agents * stride
    out_time = np.zeros(n_slots, np.int64)
    out_code = np.zeros(n_slots, np.int8)
    out_explored = np.zeros(n_slots, np.int64)
    out_feedback = np.zeros(n_slots, np.int64)
    out_rejects = np.zeros(n_slots, np.int64)

    # The active agents, compacted now and then (all arrays of these names, one entry each).
    aid = np.arange(n_agents, dtype=np.int64)
    slot = aid * stride
    fin = slot + n_eps
    g = start_t.take(slot)
    deadline = np.full(n_agents, max_steps, dtype=np.int64)  # decision count that truncates
    cum_explored = np.zeros(n_agents, np.int64)
    cum_feedback = np.zeros(n_agents, np.int64)
    cum_rejects = np.zeros(n_agents, np.int64)
    used = np.zeros(n_agents, np.int64)
    need = np.ones(n_agents, bool)  # SARSA: the proposal must be drawn afresh (else pa, pexp)
    # SARSA under veto: an executed step's update waits for the next executed action (the
    # loop's rule): whether one waits, its Q index and its reward. A lane with none waiting
    # points at the scratch table, where rewriting a value read in the same step is harmless.
    defer = sarsa and veto
    waits = np.zeros(n_agents, bool)
    wqi = np.full(n_agents, int(tab.n_rows) - tab.n_states, np.int64)
    wr = np.zeros(n_agents)
    pa = np.zeros(n_agents, np.uint32)
    pexp = np.zeros(n_agents, bool)
    n = n_agents
    lanes = np.arange(n)
    ar4 = np.arange(4, 8, dtype=np.uint32)[:, None]  # the keys' low bits: 1 and the action
    # A parked agent must be caught before it could end an episode on the scratch table.
    check_every = min(_CHECK_EVERY, max_steps)
    last_report = started
    k1 = 0  # decisions made by every active agent so far (all started together)
    while True:
        k1 += 1
        bits = raw((rows * n + 1) // 2).view(np.uint32)[: rows * n].reshape(rows, n)
        eps32 = eps_t.take(slot)
        a, explore = _egreedy(q4.take(g, axis=1), bits[:5], eps32, ar4)
        if sarsa:
            a = np.where(need, a, pa)
            explore = np.where(need, explore, pexp)
        qi = np.multiply(a, n_rows, dtype=np.int64)  # (numpy 1 would keep uint32)
        qi += g
        g2 = next_t.take(qi)
        oc = code_t.take(qi)
        r = reward_t.take(qi)
        discount = discount_t.take(qi)
        end = oc < TIMEOUT
        if teacher:
            sign = sign_t.take(qi)
            if name == "noisy":
                sign = np.where(bits[-1] < p32, -sign, sign)
            elif name == "probabilistic":
                sign = np.where(bits[-1] < p32, sign, 0)
            elif name == "model":
                sign = np.where(bits[-1] < tab.accept32.take(qi), sign, -sign)
            elif name == "early" and k1 > param:  # this decision's index, k1 - 1, is >= N
                sign = np.zeros_like(sign)
            if budget is not None:
                sign *= used < budget
            advised = sign != 0
            rejected = sign < 0
            used += advised
            cum_feedback += advised
            cum_rejects += rejected
            out_feedback[slot] = cum_feedback
            out_rejects[slot] = cum_rejects
            if shape:
                r = r + h * sign
            else:  # replace and veto: a rejection's human reward, -h, is the reward
                r = np.where(rejected, -h, r)
            if veto:  # not executed: the robot stays, Q(s, a) moves towards -h alone
                g2 = np.where(rejected, g, g2)
                discount = np.where(rejected, 0.0, discount)
                end &= ~rejected
                deadline += rejected
                explore = explore & ~rejected
        if defer:  # an executed action completes the update waiting before it: a' = a
            made = waits & ~rejected
            wold = qflat.take(wqi)
            wnew = qflat.take(qi)
            wnew *= config.gamma
            wnew += wr
            wnew -= wold
            wnew *= alpha
            wnew += wold
            qflat[wqi] = np.where(made, wnew, wold)
            waits &= ~made
        if sarsa:  # the next action, drawn before the update; it stands if the episode goes on
            qn = q4.take(g2, axis=1)
            pa, pexp = _egreedy(qn, bits[5:10], eps32, ar4)
            target = qn.reshape(-1).take(pa * n + lanes)
        else:
            target = q4.take(g2, axis=1).max(axis=0)
        target *= discount
        target += r
        old = qflat.take(qi)
        target -= old
        target *= alpha
        target += old
        if defer:  # executed, and the episode goes on: the update waits for the next action
            later = ~rejected & ~end & (deadline != k1)
            qflat[qi] = np.where(later, old, target)
            waits |= later
            wqi = np.where(later, qi, wqi)
            wr = np.where(later, r, wr)
        else:
            qflat[qi] = target  # (indexed assignment is faster than put)
        cum_explored += explore
        out_explored[slot] = cum_explored
        out_time[slot] = k1
        out_code[slot] = oc
        end |= deadline == k1
        np.putmask(deadline, end, k1 + max_steps)
        slot += end
        g = np.where(end, start_t.take(slot), g2)
        if sarsa:
            need = end | rejected if veto else end
        if k1 % check_every == 0:
            done = slot == fin
            n_done = int(np.count_nonzero(done))
            if progress is not None and time.perf_counter() - last_report >= _PROGRESS_SECONDS:
                last_report = time.perf_counter()
                progress(int(n_agents * n_eps + (slot - fin).sum()))
            if n_done == n:
                break
            if n_done * _COMPACT_SHARE >= n:
                keep = ~done
                aid, slot, fin, g, deadline = aid[keep], slot[keep], fin[keep], g[keep], deadline[keep]
                cum_explored, cum_feedback, cum_rejects = cum_explored[keep], cum_feedback[keep], cum_rejects[keep]
                used, need, pa, pexp = used[keep], need[keep], pa[keep], pexp[keep]
                waits, wqi, wr = waits[keep], wqi[keep], wr[keep]
                n = int(aid.shape[0])
                lanes = np.arange(n)
            elif n_done:
                np.putmask(deadline, done, _NEVER)
    if progress is not None:
        progress(n_agents * n_eps)

    def per_slot(snapshots: np.ndarray) -> np.ndarray:
        return snapshots.reshape(n_agents, stride)[:, :n_eps]

    def per_episode(snapshots: np.ndarray) -> np.ndarray:
        return np.diff(per_slot(snapshots), axis=1, prepend=0)

    decisions, feedback, rejects = per_episode(out_time), per_episode(out_feedback), per_episode(out_rejects)
    outcome = per_slot(out_code).copy()
    steps = decisions - rejects if veto else decisions.copy()
    terminal_reward = np.array([config.goal_reward, config.hazard_reward, 0.0])
    n_states = tab.n_states
    return BatchResult(
        config=config,
        seeds=np.array(seed_list, dtype=np.int64),
        steps=steps,
        env_reward=config.step_reward * (steps - (outcome != TIMEOUT)) + terminal_reward[outcome],
        human_reward=h * (feedback - 2 * rejects) if human_reward_used(config.mode, "accept") else 0.0 - h * rejects,
        outcome=outcome,
        explored=per_episode(out_explored),
        feedback=feedback,
        rejects=rejects,
        decisions=decisions,
        epsilon=per_slot(eps_t) / _TWO32,
        q=np.ascontiguousarray(q4[:, : n_agents * n_states].reshape(4, n_agents, n_states).transpose(1, 2, 0)),
        agent_steps=int(per_slot(out_time)[:, -1].sum()),
        wall_time=time.perf_counter() - started,
    )
