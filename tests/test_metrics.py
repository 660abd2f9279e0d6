"""Per-session metrics, computed from hand-built logs whose figures are known."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from tui_irl.analysis import metrics, running_mean, session_metrics
from tui_irl.analysis.metrics import environment, final_q, greedy_success, policy_quality
from tui_irl.core.layout import Layout
from tui_irl.core.planning import value_iteration
from tui_irl.session import Session, SessionConfig, read_log

import conftest
from conftest import as_older_schema, run_logged


def step(n, episode, t, state, action, nxt, *, explored=False, decision="accept", who="human",
         feedback=True, human=1.0, env=0.0, reward=0.0, executed=True, terminated=False,
         truncated=False, q=(0.0, 0.0, 0.0, 0.0), rt=None):
    return {"type": "step", "step": n, "episode": episode, "t": t, "state": state, "action": action,
            "explored": explored, "epsilon": 0.5, "decision": decision, "who": who,
            "feedback": feedback, "human_reward": human, "env_reward": env, "reward": reward,
            "executed": executed, "next_state": nxt, "terminated": terminated,
            "truncated": truncated, "q": list(q), "response_ms": rt}


def episode(i, steps, env, outcome, decisions, feedback=0, human=0.0, explored=0.0):
    return {"type": "episode", "episode": i, "steps": steps, "env_reward": env,
            "human_reward": human, "outcome": outcome, "epsilon": 0.5, "explored": explored,
            "feedback": feedback, "decisions": decisions}


def write_log(path, records, config=None):
    config = config or SessionConfig(seed=1)
    header = {"type": "header", "schema": 1, "tool": "tui-irl", "version": "0", "created": "2026-01-01T00:00:00.000Z",
              "seed": config.seed, "config": config.to_dict(), "parent": None}
    path.write_text("".join(json.dumps(r) + "\n" for r in [header, *records]))
    return read_log(path)


@pytest.fixture
def three_episodes(tmp_path):
    """Episode 0: goal in 2 steps (1 explored); episode 1: a veto, then a hazard in 1 step
    (explored); episode 2: a timeout of 3 steps (max_steps 3); then an unfinished episode 3.
    Person decisions with response times 100, 200, 300, 400 ms on the first four steps."""
    config = SessionConfig(seed=1, max_steps=3)
    recs = [
        # (0,1) -> (1,1) -> (2,1)? keep to legal moves: state 4 = (1,0), 5 = (1,1), 10 = goal (2,2)
        step(0, 0, 0, 5, 1, 9, explored=True, rt=100.0, q=(0, 0.2, 0, 0)),           # (1,1) down -> (2,1)
        step(1, 0, 1, 9, 3, 10, env=10.0, reward=10.0, terminated=True, rt=200.0,     # (2,1) right -> goal
             q=(0, 0, 0, 5.0)),
        episode(0, 2, 10.0, "goal", 2, feedback=2, human=2.0, explored=0.5),
        step(2, 1, 0, 1, 3, 1, decision="reject", human=-1.0, reward=-1.0, executed=False,  # vetoed
             rt=300.0, q=(0, 0, 0, -0.5)),
        step(3, 1, 0, 1, 1, 5, explored=True, rt=400.0, q=(0, 0.1, 0, -0.5)),       # (0,1) down -> (1,1)
        step(4, 1, 1, 5, 3, 6, explored=True, env=-10.0, reward=-10.0, terminated=True,
             who="teacher:oracle", feedback=False, human=0.0, q=(0, 0.2, 0, -5.0)),  # -> hazard (1,2)
        episode(1, 2, -10.0, "hazard", 3, feedback=2, human=0.0, explored=1.0),
        step(5, 2, 0, 0, 0, 0, who="teacher:oracle", feedback=False, human=0.0),
        step(6, 2, 1, 0, 0, 0, who="teacher:oracle", feedback=False, human=0.0),
        step(7, 2, 2, 0, 0, 0, who="teacher:oracle", feedback=False, human=0.0, truncated=True),
        episode(2, 3, 0.0, "timeout", 3),
        step(8, 3, 0, 4, 3, 5, explored=True, rt=999.0),  # unfinished: left out of every figure
    ]
    return write_log(tmp_path / "three.jsonl", recs, config)


def test_table2_metrics(three_episodes):
    m = session_metrics(three_episodes)
    assert m.episodes == 3
    assert m.avg_total_reward == pytest.approx((10 - 10 + 0) / 3)
    assert m.success_rate == pytest.approx(1 / 3)
    assert m.avg_steps == pytest.approx((2 + 2 + 3) / 3)
    # executed steps in finished episodes: 0,1,3,4,5,6,7 (7 of them); explored: 0,3,4 -> 3/7.
    # The vetoed step 2 is not an executed action; step 8 belongs to no finished episode.
    assert m.exploration_rate == pytest.approx(3 / 7)
    assert (m.hazard_rate, m.timeout_rate) == (pytest.approx(1 / 3), pytest.approx(1 / 3))


def test_human_effort(three_episodes):
    m = session_metrics(three_episodes)
    assert m.decisions == 8  # steps 0-7
    assert m.feedback == 4  # steps 0-3
    assert m.rejects == 1 and m.reject_share_of_decisions == pytest.approx(1 / 8)
    assert m.reject_share_of_feedback == pytest.approx(1 / 4)  # 1 reject among the 4 with feedback
    assert m.reject_share == m.reject_share_of_decisions  # the former name still reads
    assert m.human_decisions == 4
    assert m.mean_response_ms == pytest.approx(250.0)  # (100 + 200 + 300 + 400) / 4
    # replace mode: the accepts' +1 (recorded as given, as logs before the rule did) entered no
    # update; only the reject's −1 counts.
    assert m.total_human_reward == -1.0


def test_curves_and_mean_q(three_episodes):
    m = session_metrics(three_episodes)
    assert m.steps_per_episode == [2, 2, 3]
    assert m.reward_per_episode == [10.0, -10.0, 0.0]
    q = final_q(three_episodes)
    assert q[9].tolist() == [0, 0, 0, 5.0] and q[1].tolist() == [0, 0.1, 0, -0.5]
    assert q[5].tolist() == [0, 0.2, 0, -5.0] and q[4].tolist() == [0, 0, 0, 0]  # step 8's row
    # Fig. 7: the column means over all 16 states.
    assert m.mean_q == pytest.approx([0.0, (0.1 + 0.2) / 16, 0.0, (5.0 - 0.5 - 5.0) / 16])


def test_undone_steps_do_not_count(tmp_path):
    recs = [
        step(0, 0, 0, 9, 0, 5, explored=True),
        {"type": "undo", "step": 0, "episode": 0, "t": 0},
        step(0, 0, 0, 9, 3, 10, env=10.0, reward=10.0, terminated=True),
        episode(0, 1, 10.0, "goal", 1, feedback=1, human=1.0),
    ]
    m = session_metrics(write_log(tmp_path / "u.jsonl", recs))
    assert (m.episodes, m.decisions, m.undos, m.exploration_rate) == (1, 1, 1, 0.0)


def test_a_log_with_no_finished_episode(tmp_path):
    m = session_metrics(write_log(tmp_path / "e.jsonl", [step(0, 0, 0, 0, 1, 4)]))
    assert (m.episodes, m.success_rate, m.avg_steps, m.exploration_rate) == (0, 0.0, 0.0, 0.0)


def walk_ties(q, env, steps):
    """Each state's chance of reaching the goal within ``steps`` steps, ties split evenly: the
    chain followed one step at a time, in plain Python."""
    goal = env.layout.index(env.layout.goal)
    v = [0.0] * env.n_states
    for _ in range(steps):
        new = []
        for s in range(env.n_states):
            tied = [a for a in range(4) if q[s, a] == q[s].max()]
            chance = 0.0
            for a in tied:
                nxt, _, done = env.transition(s, a)
                chance += (nxt == goal if done else v[nxt]) / len(tied)
            new.append(chance)
        v = new
    return v


def test_policy_quality_of_known_tables():
    config = SessionConfig()
    env = environment(config)
    plan = value_iteration(env, config.gamma)
    assert policy_quality(plan.q, env, plan).expected_success == 1.0
    assert policy_quality(plan.q, env, plan).optimal_share == 1.0
    # All zeros: every action ties, so no cell counts as optimal, and the greedy policy is a
    # random walk (the first of the tied actions, UP, reaches the goal from no free cell).
    zeros = np.zeros_like(plan.q)
    quality = policy_quality(zeros, env, plan)
    assert quality.optimal_share == 0.0
    walk = walk_ties(zeros, env, config.max_steps)
    assert quality.expected_success == pytest.approx(np.mean([walk[s] for s in env.free_states]), rel=1e-12)
    assert 0.0 < quality.expected_success < 1.0


def tie_layout(max_steps):
    """Row 0: A (0,0), B (0,1), the goal (0,2); row 1: C (1,0), a hazard (1,1), D (1,2)."""
    config = SessionConfig(layout=Layout(rows=2, cols=3, goal=(0, 2), hazards=((1, 1),)), max_steps=max_steps)
    env = environment(config)
    up, down, left, right = range(4)
    q = np.full((6, 4), -1.0)
    a, b, c, d = (env.layout.index(cell) for cell in ((0, 0), (0, 1), (1, 0), (1, 2)))
    q[a, [up, right]] = 1.0  # up bumps the wall (stays on A), right goes to B
    q[b, [right, down]] = 1.0  # the goal or the hazard
    q[c, up] = 1.0  # to A
    q[d, [up, down, right]] = 1.0  # the goal, or two bumps
    return q, env, value_iteration(env, config.gamma), (a, b, c, d)


def test_greedy_success_averages_over_ties():
    """The agent breaks ties at random, so the greedy policy's success is an expectation over them.

    Within T = 4 steps: A reaches B in one of its first 3 steps with chance 1 − (1/2)³, and B
    reaches the goal with chance 1/2; C moves to A first; D hits the goal on each step with 1/3.
    """
    q, env, plan, (a, b, c, d) = tie_layout(max_steps=4)
    chances = greedy_success(q, env)
    expected = {a: (1 - 0.5**3) / 2, b: 0.5, c: (1 - 0.5**2) / 2, d: 1 - (2 / 3) ** 4}
    assert {s: chances[s] for s in expected} == pytest.approx(expected, rel=1e-12)
    assert policy_quality(q, env, plan).expected_success == pytest.approx(np.mean(list(expected.values())),
                                                                          rel=1e-12)
    # Taking the first tied action instead (up on A, right on B, up on D) would give 0, 1, 0, 1.
    assert policy_quality(q, env, plan).expected_success != 0.5
    # With a step limit of 10⁹ each chance is its limit: 1/2, 1/2, 1/2 and 1.
    q, env, plan, (a, b, c, d) = tie_layout(max_steps=10**9)
    chances = greedy_success(q, env)
    assert [chances[s] for s in (a, b, c, d)] == pytest.approx([0.5, 0.5, 0.5, 1.0], rel=1e-12)


def test_greedy_success_of_a_large_layout_walks_the_chain(monkeypatch):
    """Beyond 256 states the chain is walked step by step (and a walk still unsettled after the
    budget takes its limit); both give what raising the chain's matrix to the step limit gives."""
    layout = Layout(rows=17, cols=17, goal=(8, 8), hazards=((0, 16), (16, 0)), shelves=((8, 7), (7, 8)))
    q = np.zeros((17 * 17, 4))
    q[:, 3] = np.arange(17 * 17) % 3 == 0  # right is greedy in every third state: other ties elsewhere
    for steps in (40, 10**9):
        env = environment(SessionConfig(layout=layout, max_steps=steps))
        walked = greedy_success(q, env)
        monkeypatch.setattr(metrics, "DENSE_MAX_STATES", 10_000)
        dense = greedy_success(q, env)
        monkeypatch.undo()
        assert walked == pytest.approx(dense, rel=1e-9, abs=1e-12)
        assert 0.0 < dense[env.free_states].mean() < 1.0
    monkeypatch.setattr(metrics, "ITERATION_BUDGET", 5)  # unsettled after 5 steps: the limit
    assert greedy_success(q, env) == pytest.approx(dense, rel=1e-9, abs=1e-12)
    assert not np.array_equal(walk_ties(q, env, 5), greedy_success(q, env))


def test_running_mean():
    assert running_mean([1, 2, 3, 4], window=2).tolist() == [1.0, 1.5, 2.5, 3.5]
    assert running_mean([], window=3).tolist() == []


def test_metrics_of_a_real_session_agree_with_its_episode_summaries(logged):
    log = logged(teacher="noisy:0.2", mode="veto")
    m = session_metrics(log)
    executed = sum(e["steps"] for e in log.episodes)
    explored = sum(round(e["explored"] * e["steps"]) for e in log.episodes)
    assert m.exploration_rate == pytest.approx(explored / executed)
    assert m.decisions == sum(e["decisions"] for e in log.episodes)
    assert m.feedback == sum(e["feedback"] for e in log.episodes)


@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
def test_human_reward_given_counts_what_entered_an_update_in_old_and_new_logs(sessions, monkeypatch, mode):
    """The same seeded session logged as now and as logs were written before (every accept's
    +h recorded): the metric is the same for both, the rejects' −h and, in shape, the accepts' +h."""
    config = SessionConfig(mode=mode, teacher="noisy:0.3", alpha=0.5, episodes=6, seed=2)
    new = read_log(run_logged(config, sessions / "new"))
    monkeypatch.setattr(conftest, "Session", functools.partial(Session, schema=2))
    old = read_log(as_older_schema(run_logged(config, sessions / "old")))
    accepts = sum(r["decision"] == "accept" and r["feedback"] for r in old.steps)
    rejects = sum(r["decision"] == "reject" for r in old.steps)
    assert accepts and rejects and all(r["human_reward"] == 1.0 for r in old.steps if r["decision"] == "accept")
    expected = float(accepts - rejects) if mode == "shape" else -float(rejects)
    assert session_metrics(new, with_policy=False).total_human_reward == expected
    assert session_metrics(old, with_policy=False).total_human_reward == expected


def test_a_teacher_that_only_rejects_reads_all_of_its_feedback_as_rejects(tmp_path):
    """``mistake:2`` speaks only to reject: every piece of its feedback is a reject, though most
    decisions get no feedback at all; in a log and in the sweep's engine alike."""
    from tui_irl.analysis.compare import metric_value
    from tui_irl.analysis.sweep import sweep

    config = SessionConfig(teacher="mistake:2", alpha=0.5, episodes=20, seed=0)
    m = session_metrics(read_log(run_logged(config, tmp_path)))
    assert m.feedback > 0 and m.rejects == m.feedback
    assert m.reject_share_of_feedback == 1.0
    assert m.reject_share_of_decisions == pytest.approx(m.rejects / m.decisions)
    assert m.reject_share_of_decisions < 1
    assert metric_value(m, "reject_share_of_feedback") == 1.0
    (run,), _ = sweep([config], [0])
    swept = run.metrics
    assert swept.feedback > 0 and swept.reject_share_of_feedback == 1.0
    assert swept.reject_share_of_decisions == pytest.approx(swept.rejects / swept.decisions)
    assert swept.reject_share_of_decisions < 1


def test_without_feedback_there_is_no_share_of_it(tmp_path):
    from tui_irl.analysis.compare import metric_value
    from tui_irl.analysis.sweep import sweep

    config = SessionConfig(teacher="none", alpha=0.5, episodes=5, seed=0)
    m = session_metrics(read_log(run_logged(config, tmp_path)))
    assert (m.feedback, m.reject_share_of_decisions, m.reject_share_of_feedback) == (0, 0.0, None)
    assert metric_value(m, "reject_share_of_feedback") is None
    (run,), _ = sweep([config], [0])
    assert run.metrics.reject_share_of_feedback is None
