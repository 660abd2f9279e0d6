"""Per-session metrics, computed from a session log alone.

The reference study's Table 2 defines four, all over the session's finished episodes:

* **average total reward per episode** — the mean of each episode's total *environment* reward
  (+10 goal, −10 hazard, 0 timeout with the default rewards);
* **success rate** — the share of episodes that ended on the goal;
* **average steps per episode** — executed steps (vetoed proposals are not steps);
* **exploration rate** — the share of executed actions that ε-greedy drew at random.

Added here: outcome shares, human effort (decisions with feedback, the share rejected, the mean
response time of a person, the human reward that entered learning), learning curves, mean Q per
action (the study's Fig. 7, the mean of each action's column over all states), and the quality
of the greedy policy the final Q-table gives, judged by value iteration on the session's
environment. An episode still running when the log ends is left out of every per-episode figure.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from tui_irl.core.env import Warehouse
from tui_irl.core.planning import Plan, value_iteration, walk_limit
from tui_irl.session.config import SessionConfig
from tui_irl.session.log import SessionLog
from tui_irl.session.loop import human_reward_used

RUNNING_MEAN_WINDOW = 10
"""Episodes in the window of the learning curves' running mean."""


@dataclass
class PolicyQuality:
    """How good the greedy policy of a Q-table is, judged against value iteration."""

    success_from_start: float
    """Share of free start cells from which the greedy policy reaches the goal."""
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
    reject_share: float
    """Rejected decisions over all decisions."""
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


def policy_quality(q: np.ndarray, env: Warehouse, plan: Plan) -> PolicyQuality:
    """Grade the greedy policy of ``q``.

    A start cell succeeds if following the first greedy action of each cell reaches the goal
    within the step limit; a cell's policy is optimal if every action tied for its maximum is
    optimal by ``plan``.
    """
    free = env.free_states
    if not free:
        return PolicyQuality(0.0, 0.0)
    best = q.max(axis=1, keepdims=True)
    greedy_sets = q == best
    optimal = sum(bool(np.all(plan.optimal[s][greedy_sets[s]])) for s in free)
    first = q.argmax(axis=1)
    goal = env.layout.index(env.layout.goal)
    wins = 0
    steps = walk_limit(env.max_steps, env.n_states)
    for start in free:
        s = start
        for _ in range(steps):
            s, _, done = env.transition(s, int(first[s]))
            if done:
                break
        wins += s == goal
    return PolicyQuality(wins / len(free), optimal / len(free))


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
        feedback=sum(1 for r in finished if r["feedback"]),
        rejects=rejects,
        reject_share=share(rejects, len(finished)),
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
