"""Per-session metrics, computed from a session log alone.

The reference study's Table 2 defines four, all over the session's finished episodes:

* **average total reward per episode** — the mean of each episode's total *environment* reward
  (+10 goal, −10 hazard, 0 timeout with the default rewards);
* **success rate** — the share of episodes that ended on the goal;
* **average steps per episode** — executed steps (vetoed proposals are not steps);
* **exploration rate** — the share of executed actions that ε-greedy drew at random.

Added here: outcome shares, human effort (decisions with feedback, the rejects as a share of all
decisions and as a share of the feedback given, the mean response time of a person, the human
reward that entered learning), learning curves, mean Q per action (the study's Fig. 7, the mean
of each action's column over all states), and the quality of the greedy policy the final Q-table
gives, judged by value iteration on the session's environment. An episode still running when the
log ends is left out of every per-episode figure.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from tui_irl.core.env import Warehouse
from tui_irl.core.planning import Plan, value_iteration
from tui_irl.session.config import SessionConfig
from tui_irl.session.log import SessionLog
from tui_irl.session.loop import human_reward_used

RUNNING_MEAN_WINDOW = 10
"""Episodes in the window of the learning curves' running mean."""


@dataclass
class PolicyQuality:
    """How good the greedy policy of a Q-table is, judged against value iteration."""

    expected_success: float
    """Share of free start cells from which the greedy policy reaches the goal within the step
    limit, ties between greedy actions broken uniformly at random as the agent breaks them: the
    mean over the starts of each start's chance (:func:`greedy_success`)."""
    optimal_share: float
    """Share of free cells whose greedy actions are all optimal by Q* (ties count against)."""


@dataclass
class SessionMetrics:
    """Every figure :func:`session_metrics` computes for one session."""

    episodes: int
    """Finished episodes."""
    avg_total_reward: float
    """Mean total environment reward per episode (Table 2)."""
    success_rate: float
    """Share of episodes ending on the goal (Table 2)."""
    avg_steps: float
    """Mean executed steps per episode (Table 2)."""
    exploration_rate: float
    """Share of executed actions that were exploratory (Table 2)."""
    hazard_rate: float
    """Share of episodes ending on a hazard."""
    timeout_rate: float
    """Share of episodes cut off at the step limit."""
    decisions: int
    """Decisions in the finished episodes, vetoed ones included."""
    feedback: int
    """Decisions with feedback (a person's, or a teacher's advice)."""
    rejects: int
    """Decisions that rejected the proposal."""
    reject_share_of_decisions: float
    """Rejected decisions over all decisions, silent ones included (0 with no decision)."""
    reject_share_of_feedback: float | None
    """Rejects among the decisions with feedback, over those decisions: what share of the
    feedback given was a rejection (None when no feedback was given)."""
    human_decisions: int
    """Decisions made by a person rather than a teacher."""
    mean_response_ms: float | None
    """Mean time a person took to decide, or None when no person decided."""
    total_human_reward: float
    """Sum of the human rewards that entered an update: a reward given with an accept in
    ``replace`` or ``veto`` mode is not counted (logs written before this rule record it)."""
    undos: int
    """Steps taken back with undo."""
    mean_q: list[float]
    """Mean Q-value of each action over all states of the final Q-table (Fig. 7)."""
    policy: PolicyQuality | None
    """Greedy-policy quality of the final Q-table (None if the layout cannot be planned)."""
    steps_per_episode: list[int] = field(repr=False)
    reward_per_episode: list[float] = field(repr=False)

    def as_dict(self) -> dict:
        """A JSON-ready dict of every field."""
        return asdict(self)

    @property
    def reject_share(self) -> float:
        """The former name of :attr:`reject_share_of_decisions`."""
        return self.reject_share_of_decisions


TABLE2 = (
    ("avg_total_reward", "Average total reward per episode"),
    ("success_rate", "Success rate"),
    ("avg_steps", "Average steps per episode"),
    ("exploration_rate", "Exploration rate"),
)
"""The reference study's Table 2 rows: field name and label."""


def final_q(log: SessionLog) -> np.ndarray:
    """The Q-table at the end of the log, rebuilt from the Q rows of its steps.

    Each step's row replaces its cell's. SARSA under veto: an executed step's update lands
    when the next action is executed, so its entry is set again then (and at the end of the
    log): a veto of that same entry in between shows the veto's own update, learnt first.
    """
    n_states = log.config.layout.n_cells
    q = np.zeros((n_states, 4))
    defer = log.config.algo == "sarsa" and log.config.mode == "veto"
    waiting = None
    for rec in log.steps:
        if waiting is not None and rec["executed"]:
            q[waiting["state"], waiting["action"]] = waiting["q"][waiting["action"]]
            waiting = None
        q[rec["state"]] = rec["q"]
        if defer and rec["executed"] and not (rec["terminated"] or rec["truncated"]):
            waiting = rec
    if waiting is not None:  # made when the session closed
        q[waiting["state"], waiting["action"]] = waiting["q"][waiting["action"]]
    return q


def running_mean(values: list[float] | np.ndarray, window: int = RUNNING_MEAN_WINDOW) -> np.ndarray:
    """The mean of each value and up to ``window - 1`` values before it."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return x
    c = np.cumsum(np.insert(x, 0, 0.0))
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def environment(config: SessionConfig) -> Warehouse:
    """The session's environment, as its configuration describes it."""
    return Warehouse(
        layout=config.layout, max_steps=config.max_steps, goal_reward=config.goal_reward,
        hazard_reward=config.hazard_reward, step_reward=config.step_reward,
    )


DENSE_MAX_STATES = 256
"""Up to this many states, :func:`greedy_success` raises the chain's matrix to the step limit."""
ITERATION_BUDGET = 10_000
"""Beyond :data:`DENSE_MAX_STATES` states, the steps :func:`greedy_success` walks the chain one
by one; a chain not settled by then takes its limit (the chance of reaching the goal at all)."""


def greedy_chain(q: np.ndarray, env: Warehouse) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Markov chain of the greedy policy of ``q``, ties between greedy actions split evenly.

    Returns:
        ``(nxt, go, hit)``: ``nxt[s, a]`` the state action ``a`` leads to from ``s``;
        ``go[s, a]`` the chance that ``s`` moves on with ``a`` to a state that does not end the
        episode; ``hit[s]`` the chance that the step from ``s`` ends on the goal.
    """
    n = env.n_states
    goal = env.layout.index(env.layout.goal)
    greedy = q == q.max(axis=1, keepdims=True)
    weight = greedy / np.maximum(greedy.sum(axis=1, keepdims=True), 1)
    nxt = np.empty((n, 4), dtype=np.intp)
    ends = np.empty((n, 4), dtype=bool)
    for s in range(n):
        for a in range(4):
            nxt[s, a], _, ends[s, a] = env.transition(s, a)
    hit = (weight * (ends & (nxt == goal))).sum(axis=1)
    return nxt, np.where(ends, 0.0, weight), hit


def greedy_success(q: np.ndarray, env: Warehouse) -> np.ndarray:
    """Per state, the chance that the greedy policy of ``q`` reaches the goal within the step limit.

    The agent breaks ties between greedy actions uniformly at random, so this is the exact
    expectation over its tie-breaking: the chance ``v_T = Σ_{k<T} Mᵏ b`` of a chain whose
    transient matrix ``M`` splits each state's chance evenly over its greedy actions (``b``: the
    chance of stepping onto the goal), for ``T = env.max_steps``. Up to
    :data:`DENSE_MAX_STATES` states it is computed exactly for any ``T``, by raising the chain's
    matrix to the power ``T``. A larger layout walks the chain step by step until it settles
    (its values stop changing, as a chain without ties does within as many steps as it has
    states); one still unsettled after :data:`ITERATION_BUDGET` steps, with a step limit beyond
    that, is given the chance of reaching the goal at all, an upper bound.
    """
    nxt, go, hit = greedy_chain(q, env)
    n = env.n_states
    if env.max_steps is None:
        raise ValueError("greedy_success needs an environment with a step limit (max_steps)")
    steps = int(env.max_steps)
    if n <= DENSE_MAX_STATES:
        chain = np.zeros((n + 1, n + 1))
        np.add.at(chain, (np.repeat(np.arange(n), 4), nxt.ravel()), go.ravel())
        chain[:n, n] = hit
        chain[n, n] = 1.0
        return np.linalg.matrix_power(chain, steps)[:n, n]
    v = np.zeros(n)
    for _ in range(min(steps, ITERATION_BUDGET)):
        new = hit + (go * v[nxt]).sum(axis=1)
        if np.array_equal(new, v):  # settled: every later step gives the same values
            return v
        v = new
    if steps <= ITERATION_BUDGET:
        return v
    return _reach_probability(nxt, go, hit)


def _reach_probability(nxt: np.ndarray, go: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """The chance that the chain of :func:`greedy_chain` ever reaches the goal, from each state."""
    from scipy.sparse import csr_matrix, identity  # start-up time: scipy loads only for this metric
    from scipy.sparse.linalg import spsolve  # start-up time: scipy loads only for this metric

    n = hit.size
    rows = np.repeat(np.arange(n), 4)
    moves = csr_matrix((go.ravel(), (rows, nxt.ravel())), shape=(n, n))
    reach = hit > 0  # the states with a way to the goal, found backwards from it
    while True:
        more = reach | (moves @ reach.astype(float) > 0)
        if np.array_equal(more, reach):
            break
        reach = more
    out = np.zeros(n)
    idx = np.flatnonzero(reach)
    if idx.size:  # no way to the goal for the others; on these the system has one solution
        sub = moves[idx][:, idx]
        out[idx] = spsolve((identity(idx.size, format="csc") - sub).tocsc(), hit[idx])
    return out


def policy_quality(q: np.ndarray, env: Warehouse, plan: Plan) -> PolicyQuality:
    """Grade the greedy policy of ``q``.

    A start cell's success is the chance that the greedy policy, ties broken at random, reaches
    the goal from it within the step limit (:func:`greedy_success`); a cell's policy is optimal if
    every action tied for its maximum is optimal by ``plan``.
    """
    free = env.free_states
    if not free:
        return PolicyQuality(0.0, 0.0)
    best = q.max(axis=1, keepdims=True)
    greedy_sets = q == best
    optimal = sum(bool(np.all(plan.optimal[s][greedy_sets[s]])) for s in free)
    success = greedy_success(q, env)[free]
    return PolicyQuality(float(success.mean()), optimal / len(free))


def session_metrics(log: SessionLog, *, with_policy: bool = True) -> SessionMetrics:
    """Compute every metric of one session from its log."""
    episodes = log.episodes
    n = len(episodes)
    steps = [int(e["steps"]) for e in episodes]
    rewards = [float(e["env_reward"]) for e in episodes]
    outcomes = [e["outcome"] for e in episodes]
    done_episodes = {e["episode"] for e in episodes}
    finished = [r for r in log.steps if r["episode"] in done_episodes]
    executed = [r for r in finished if r["executed"]]
    explored = sum(1 for r in executed if r["explored"])
    human = [r for r in finished if r["who"] == "human"]
    times = [r["response_ms"] for r in human if r["response_ms"] is not None]
    rejects = sum(1 for r in finished if r["decision"] == "reject")
    given = sum(1 for r in finished if r["feedback"])
    given_rejects = sum(1 for r in finished if r["feedback"] and r["decision"] == "reject")
    mode = log.config.mode
    q = final_q(log)
    policy = None
    if with_policy:
        env = environment(log.config)
        policy = policy_quality(q, env, value_iteration(env, log.config.gamma))

    def share(k: int, total: int) -> float:
        return k / total if total else 0.0

    return SessionMetrics(
        episodes=n,
        avg_total_reward=float(np.mean(rewards)) if n else 0.0,
        success_rate=share(outcomes.count("goal"), n),
        avg_steps=float(np.mean(steps)) if n else 0.0,
        exploration_rate=share(explored, len(executed)),
        hazard_rate=share(outcomes.count("hazard"), n),
        timeout_rate=share(outcomes.count("timeout"), n),
        decisions=len(finished),
        feedback=given,
        rejects=rejects,
        reject_share_of_decisions=share(rejects, len(finished)),
        reject_share_of_feedback=share(given_rejects, given) if given else None,
        human_decisions=len(human),
        mean_response_ms=float(np.mean(times)) if times else None,
        total_human_reward=float(sum(r["human_reward"] for r in finished
                                     if r["feedback"] and human_reward_used(mode, r["decision"]))),
        undos=log.undos,
        mean_q=[float(v) for v in q.mean(axis=0)],
        policy=policy,
        steps_per_episode=steps,
        reward_per_episode=rewards,
    )
