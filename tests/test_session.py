"""The Session loop: feedback modes against hand-computed updates, episodes, undo, determinism.

Geometry used throughout (default 4x4 layout, state = row * 4 + col): from (0,0) = state 0, UP
and LEFT bump into the border and stay on 0, DOWN goes to 4, RIGHT to 1; none of these ends the
episode. From (2,1) = state 9, RIGHT enters the goal (2,2) = state 10.

The update tests put a known Q-table in place after the session has made its first proposal
(with an all-zero table and epsilon 0 that proposal is a random tie; it is read from propose()):

    Q[s, a] = s + (a + 1) / 10     so  Q(0, UP..RIGHT) = 0.1, 0.2, 0.3, 0.4,
                                       max Q(0) = 0.4, max Q(1) = 1.4, max Q(4) = 4.4

with alpha 0.5, gamma 0.89 and a step reward of -0.5 (so the environment reward of every move
from (0,0) is -0.5, distinguishable from every human reward used).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tui_irl.core.env import DOWN, LEFT, RIGHT, UP
from tui_irl.core.layout import Layout
from tui_irl.session.config import SessionConfig
from tui_irl.session.loop import Session, SessionError

ALPHA, GAMMA, STEP_R = 0.5, 0.89, -0.5
NEXT_FROM_0 = {UP: 0, DOWN: 4, LEFT: 0, RIGHT: 1}
# Seeds whose first (tie-broken, epsilon 0) action from a fixed start is UP, DOWN, LEFT, RIGHT.
SEED_FOR = {UP: 3, DOWN: 0, LEFT: 4, RIGHT: 1}
GOAL, HAZARDS = 10, (6, 14)


def preset_q() -> np.ndarray:
    return np.arange(16)[:, None] + (np.arange(4)[None, :] + 1) / 10


def at_origin(action: int, **changes) -> Session:
    """A session standing on (0,0) whose waiting proposal is ``action``, with the preset Q."""
    values = dict(layout=Layout(start=(0, 0)), alpha=ALPHA, gamma=GAMMA, epsilon=0.0,
                  step_reward=STEP_R, seed=SEED_FOR[action])
    values.update(changes)
    session = Session(SessionConfig(**values))
    p = session.propose()
    assert (p.state, p.t, p.action, p.explored) == (0, 0, action, False)
    assert p.q == [0.0, 0.0, 0.0, 0.0]
    session.q[:] = preset_q()
    return session


def run_to_end(session: Session) -> list:
    steps = []
    while not session.finished:
        steps.append(session.teacher_step())
    return steps


def run_recording(session: Session) -> list:
    """Run the teacher to the end; return every proposal made, in order."""
    seen = []
    while not session.finished:
        seen.append(session.propose())
        session.teacher_step()
    return seen


# --- feedback modes: hand-computed updates ---------------------------------------------------

# replace + accept: target = -0.5 + 0.89 * max Q(s')
#   UP:    -0.5 + 0.89*0.4 = -0.144;  0.1 + 0.5*(-0.144 - 0.1) = -0.022
#   DOWN:  -0.5 + 0.89*4.4 =  3.416;  0.2 + 0.5*( 3.416 - 0.2) =  1.808
#   LEFT:  -0.144;                    0.3 + 0.5*(-0.144 - 0.3) =  0.078
#   RIGHT: -0.5 + 0.89*1.4 =  0.746;  0.4 + 0.5*( 0.746 - 0.4) =  0.573
REPLACE_ACCEPT = {UP: -0.022, DOWN: 1.808, LEFT: 0.078, RIGHT: 0.573}


@pytest.mark.parametrize("action", [UP, DOWN, LEFT, RIGHT])
@pytest.mark.parametrize("mode", ["replace", "veto"])  # veto executes an accepted action as usual
def test_accept_learns_from_the_environment_reward(mode, action):
    s = at_origin(action, mode=mode)
    step = s.feedback("accept", 5.0)  # a human reward that must NOT enter the update
    assert step.executed and step.next_state == NEXT_FROM_0[action]
    # The record counts only human reward that entered the update: none here.
    assert step.env_reward == STEP_R and step.reward == STEP_R and step.human_reward == 0.0
    assert s.q[0, action] == pytest.approx(REPLACE_ACCEPT[action], abs=1e-12)
    assert step.q[action] == pytest.approx(REPLACE_ACCEPT[action], abs=1e-12)
    assert step.delta == pytest.approx(REPLACE_ACCEPT[action] - (action + 1) / 10, abs=1e-12)
    others = [a for a in range(4) if a != action]
    assert np.array_equal(s.q[0, others], preset_q()[0, others])  # only Q(s, a) moves


# replace + reject with human reward -2 in place of the environment's -0.5:
#   target = -2 + 0.89 * max Q(s')
#   UP:    -2 + 0.356 = -1.644;  0.1 + 0.5*(-1.644 - 0.1) = -0.772
#   DOWN:  -2 + 3.916 =  1.916;  0.2 + 0.5*( 1.916 - 0.2) =  1.058
#   LEFT:  -1.644;               0.3 + 0.5*(-1.644 - 0.3) = -0.672
#   RIGHT: -2 + 1.246 = -0.754;  0.4 + 0.5*(-0.754 - 0.4) = -0.177
REPLACE_REJECT = {UP: -0.772, DOWN: 1.058, LEFT: -0.672, RIGHT: -0.177}


@pytest.mark.parametrize("action", [UP, DOWN, LEFT, RIGHT])
def test_replace_reject_uses_the_human_reward_instead(action):
    s = at_origin(action, mode="replace")
    step = s.feedback("reject", -2.0)
    assert step.executed and step.next_state == NEXT_FROM_0[action]  # executed anyway
    assert step.env_reward == STEP_R and step.reward == -2.0 and step.human_reward == -2.0
    assert s.q[0, action] == pytest.approx(REPLACE_REJECT[action], abs=1e-12)
    nxt = s.propose()
    assert (nxt.state, nxt.t) == (NEXT_FROM_0[action], 1)


def test_replace_reject_on_a_zero_table():
    # All-zero Q, default h = 1: Q(0, a) = 0 + 0.5 * (-1 + 0.89 * 0 - 0) = -0.5.
    s = Session(SessionConfig(layout=Layout(start=(0, 0)), alpha=0.5, epsilon=0.0, seed=3))
    a = s.propose().action
    step = s.feedback("reject")
    assert step.human_reward == -1.0 and step.reward == -1.0
    assert s.q[0, a] == -0.5
    assert np.count_nonzero(s.q) == 1


def test_replace_accept_on_a_zero_table_into_the_goal():
    # From (2,1) RIGHT enters the goal: terminal, no bootstrap: 0 + 0.5 * (10 - 0) = 5.
    s = Session(SessionConfig(layout=Layout(start=(2, 1)), alpha=0.5, epsilon=0.0, seed=1,
                              episodes=2))
    assert s.propose().action == RIGHT
    step = s.feedback("accept")
    assert step.terminated and step.next_state == GOAL and step.env_reward == 10.0
    assert s.q[9, RIGHT] == 5.0
    assert s.episodes[-1].outcome == "goal"


def test_replace_reject_into_the_goal_still_ends_the_episode():
    # Rejected but executed: the robot reaches the goal; the update uses -1 alone (terminal):
    # 0 + 0.5 * (-1 - 0) = -0.5.
    s = Session(SessionConfig(layout=Layout(start=(2, 1)), alpha=0.5, epsilon=0.0, seed=1,
                              episodes=2))
    step = s.feedback("reject")
    assert step.terminated and step.env_reward == 10.0 and step.reward == -1.0
    assert s.q[9, RIGHT] == -0.5
    assert s.episodes[-1].outcome == "goal" and s.episodes[-1].env_reward == 10.0


# shape, h = 1 by default: accept uses -0.5 + 1 = 0.5, reject -0.5 - 1 = -1.5.
#   accept UP:    0.5 + 0.356 = 0.856;  0.1 + 0.5*(0.856 - 0.1) = 0.478
#          DOWN:  0.5 + 3.916 = 4.416;  0.2 + 0.5*(4.416 - 0.2) = 2.308
#          LEFT:  0.856;                0.3 + 0.5*(0.856 - 0.3) = 0.578
#          RIGHT: 0.5 + 1.246 = 1.746;  0.4 + 0.5*(1.746 - 0.4) = 1.073
#   reject UP:   -1.5 + 0.356 = -1.144; 0.1 + 0.5*(-1.144 - 0.1) = -0.522
#          DOWN: -1.5 + 3.916 =  2.416; 0.2 + 0.5*( 2.416 - 0.2) =  1.308
#          LEFT: -1.144;                0.3 + 0.5*(-1.144 - 0.3) = -0.422
#          RIGHT:-1.5 + 1.246 = -0.254; 0.4 + 0.5*(-0.254 - 0.4) =  0.073
SHAPE = {
    ("accept", UP): 0.478, ("accept", DOWN): 2.308, ("accept", LEFT): 0.578, ("accept", RIGHT): 1.073,
    ("reject", UP): -0.522, ("reject", DOWN): 1.308, ("reject", LEFT): -0.422, ("reject", RIGHT): 0.073,
}


@pytest.mark.parametrize("decision, action", list(SHAPE), ids=[f"{d}-{a}" for d, a in SHAPE])
def test_shape_adds_the_default_human_reward(decision, action):
    s = at_origin(action, mode="shape")
    step = s.feedback(decision)
    h = 1.0 if decision == "accept" else -1.0
    assert step.executed and step.human_reward == h and step.env_reward == STEP_R
    assert step.reward == STEP_R + h
    assert s.q[0, action] == pytest.approx(SHAPE[decision, action], abs=1e-12)


def test_shape_default_reward_follows_reward_size():
    # h = 2.5: accept DOWN uses -0.5 + 2.5 = 2; target 2 + 3.916 = 5.916; 0.2 + 0.5*5.716 = 3.058.
    s = at_origin(DOWN, mode="shape", reward_size=2.5)
    step = s.feedback("accept")
    assert step.human_reward == 2.5 and step.reward == 2.0
    assert s.q[0, DOWN] == pytest.approx(3.058, abs=1e-12)


def test_shape_with_an_explicit_human_reward():
    # accept RIGHT with h = 3: reward 2.5; target 2.5 + 1.246 = 3.746; 0.4 + 0.5*3.346 = 2.073.
    s = at_origin(RIGHT, mode="shape")
    step = s.feedback("accept", 3)
    assert step.reward == 2.5
    assert s.q[0, RIGHT] == pytest.approx(2.073, abs=1e-12)


# veto + reject with h = -2: not executed, no bootstrap: old + 0.5 * (-2 - old)
#   UP: 0.1 - 1.05 = -0.95; DOWN: 0.2 - 1.1 = -0.9; LEFT: 0.3 - 1.15 = -0.85; RIGHT: 0.4 - 1.2 = -0.8
VETO = {UP: -0.95, DOWN: -0.9, LEFT: -0.85, RIGHT: -0.8}


@pytest.mark.parametrize("action", [UP, DOWN, LEFT, RIGHT])
def test_veto_reject_keeps_the_robot_and_learns_h_alone(action):
    s = at_origin(action, mode="veto")
    step = s.feedback("reject", -2.0)
    assert step.executed is False
    assert step.env_reward == 0.0 and step.reward == -2.0
    assert step.next_state == 0 and not step.terminated and not step.truncated
    assert s.q[0, action] == pytest.approx(VETO[action], abs=1e-12)
    nxt = s.propose()
    assert (nxt.state, nxt.t, nxt.episode, nxt.step) == (0, 0, 0, 1)
    assert s.env.s == 0 and s.env.t == 0


def test_veto_reject_next_to_the_goal_does_not_end_the_episode():
    # (2,1) RIGHT vetoed: the robot stays on 9; Q(9, RIGHT) = 0 + 0.5 * (-1 - 0) = -0.5.
    s = Session(SessionConfig(layout=Layout(start=(2, 1)), alpha=0.5, epsilon=0.0, seed=1,
                              mode="veto", episodes=1))
    step = s.feedback("reject")
    assert not step.executed and step.env_reward == 0.0
    assert s.q[9, RIGHT] == -0.5
    assert s.episodes == [] and not s.finished
    nxt = s.propose()
    assert nxt.state == 9 and nxt.t == 0 and nxt.action != RIGHT  # now the worst action


# SARSA with epsilon 1 (every proposal random) and the preset Q, env reward -0.5:
#   seed 0: DOWN to 4, next action UP:    target -0.5 + 0.89*Q(4,UP)=4.1    ->  3.149;
#           0.2 + 0.5*(3.149 - 0.2) = 1.6745   (Q-learning's max would give 1.808)
#   seed 3: UP to 0, next action LEFT:    target -0.5 + 0.89*Q(0,LEFT)=0.3  -> -0.233;
#           0.1 + 0.5*(-0.233 - 0.1) = -0.0665 (Q-learning: -0.022)
#   seed 5: RIGHT to 1, next action DOWN: target -0.5 + 0.89*Q(1,DOWN)=1.2  ->  0.568;
#           0.4 + 0.5*(0.568 - 0.4) = 0.484    (Q-learning: 0.573)
SARSA_CASES = [(0, DOWN, UP, 1.6745), (3, UP, LEFT, -0.0665), (5, RIGHT, DOWN, 0.484)]


def exploring_at_origin(algo: str, seed: int) -> Session:
    s = Session(SessionConfig(layout=Layout(start=(0, 0)), alpha=ALPHA, gamma=GAMMA, epsilon=1.0,
                              step_reward=STEP_R, seed=seed, algo=algo))
    s.q[:] = preset_q()
    return s


@pytest.mark.parametrize("seed, first, then, expected", SARSA_CASES)
def test_sarsa_bootstraps_on_the_next_proposals_action(seed, first, then, expected):
    s = exploring_at_origin("sarsa", seed)
    p = s.propose()
    assert p.action == first and p.explored
    s.feedback("accept")
    nxt = s.propose()
    assert nxt.state == NEXT_FROM_0[first] and nxt.action == then
    assert then != 3  # not the greedy action of the preset row, so SARSA and Q-learning differ
    assert s.q[0, first] == pytest.approx(expected, abs=1e-12)
    q0 = preset_q()
    assert s.q[0, first] == pytest.approx(
        q0[0, first] + ALPHA * (STEP_R + GAMMA * q0[nxt.state, nxt.action] - q0[0, first]), abs=1e-12)


@pytest.mark.parametrize("seed, first, expected", [(0, DOWN, 1.808), (3, UP, -0.022), (5, RIGHT, 0.573)])
def test_q_learning_bootstraps_on_the_max_whatever_comes_next(seed, first, expected):
    s = exploring_at_origin("q", seed)
    assert s.propose().action == first
    s.feedback("accept")
    assert s.q[0, first] == pytest.approx(expected, abs=1e-12)


def test_sarsa_terminal_step_has_no_bootstrap():
    # (2,1) RIGHT into the goal: 0 + 0.5 * (10 - 0) = 5, as for Q-learning.
    s = Session(SessionConfig(layout=Layout(start=(2, 1)), alpha=0.5, epsilon=0.0, seed=1,
                              algo="sarsa", episodes=2))
    s.feedback("accept")
    assert s.q[9, RIGHT] == 5.0


# --- feedback() input checks -----------------------------------------------------------------

@pytest.mark.parametrize("decision", ["maybe", "Accept", "", None])
def test_feedback_rejects_unknown_decisions(decision):
    s = Session(SessionConfig(seed=1))
    before = s.propose()
    with pytest.raises(ValueError):
        s.feedback(decision)
    assert s.propose() == before and s.step_count == 0 and not s.q.any()


@pytest.mark.parametrize("reward", [math.nan, math.inf, -math.inf, "abc"])
def test_feedback_rejects_non_finite_human_rewards(reward):
    s = Session(SessionConfig(seed=1))
    before = s.propose()
    with pytest.raises(ValueError):
        s.feedback("reject", reward)
    assert s.propose() == before and s.step_count == 0 and not s.q.any()


def test_teacher_none_step_records_a_silent_accept():
    s = Session(SessionConfig(seed=2, alpha=0.5, teacher="none"))
    step = s.teacher_step()
    assert step.who == "teacher:none"
    assert step.feedback is False and step.decision == "accept"
    assert step.human_reward == 0.0 and step.reward == step.env_reward


def test_teacher_step_records_the_teacher_and_its_feedback():
    s = Session(SessionConfig(seed=2, alpha=0.5, teacher="oracle"))
    p = s.propose()
    step = s.teacher_step()
    right = bool(s.plan.optimal[p.state, p.action])
    assert step.who == "teacher:oracle" and step.feedback is True
    assert (step.decision, step.human_reward) == (("accept", 1.0) if right else ("reject", -1.0))


# --- episode accounting ----------------------------------------------------------------------

@pytest.mark.parametrize("algo", ["q", "sarsa"])
def test_a_run_uses_the_whole_episode_budget(algo):
    # epsilon 1 (a random walk) and 6 steps: goals, hazards and timeouts all occur.
    config = SessionConfig(algo=algo, alpha=0.5, epsilon=1.0, epsilon_decay=0.9, episodes=30,
                           max_steps=6, seed=8)
    s = Session(config)
    steps = run_to_end(s)
    assert s.finished and len(s.episodes) == 30
    assert [e.episode for e in s.episodes] == list(range(30))
    with pytest.raises(SessionError):
        s.propose()
    with pytest.raises(SessionError):
        s.teacher_step()
    with pytest.raises(SessionError):
        s.feedback("accept")
    assert sum(e.steps for e in s.episodes) == len(steps) == s.step_count
    outcomes = set()
    eps = 1.0
    for e in s.episodes:
        mine = [st for st in steps if st.episode == e.episode]
        last = mine[-1]
        assert e.steps == len(mine) == last.t + 1
        if last.next_state == GOAL:
            expected = "goal"
            assert last.terminated and e.env_reward == 10.0
        elif last.next_state in HAZARDS:
            expected = "hazard"
            assert last.terminated and e.env_reward == -10.0
        else:
            expected = "timeout"
            assert last.truncated and e.steps == 6 and e.env_reward == 0.0
        assert e.outcome == expected
        outcomes.add(expected)
        assert e.epsilon == eps  # decays by 0.9 once per episode, starting at 1.0
        assert all(st.epsilon == eps for st in mine)
        eps *= 0.9
    assert s.agent.epsilon == eps == pytest.approx(0.9 ** 30, rel=1e-12)
    assert s.episodes[0].explored == 1.0  # at epsilon 1 every action is exploratory
    assert outcomes == {"goal", "hazard", "timeout"}


@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
def test_episode_summaries_add_up(mode):
    config = SessionConfig(alpha=0.5, epsilon=0.8, epsilon_decay=0.9, episodes=25, max_steps=6,
                           seed=8, teacher="noisy:0.3", mode=mode)
    s = Session(config)
    steps = run_to_end(s)
    assert len(s.episodes) == 25
    outcomes = set()
    eps = 0.8
    for e in s.episodes:
        mine = [st for st in steps if st.episode == e.episode]
        executed = [st for st in mine if st.executed]
        last = executed[-1]
        assert e.steps == len(executed) and e.decisions == len(mine)
        assert e.feedback == sum(st.feedback for st in mine)
        assert e.human_reward == pytest.approx(sum(st.human_reward for st in mine if st.feedback))
        assert e.env_reward == sum(st.env_reward for st in mine)
        assert e.explored == pytest.approx(sum(st.explored for st in executed) / len(executed))
        if last.terminated:
            expected = "goal" if last.next_state == GOAL else "hazard"
            assert last.next_state in (GOAL, *HAZARDS)
        else:
            expected = "timeout"
            assert last.truncated and e.steps == 6
        assert e.outcome == expected
        outcomes.add(expected)
        assert e.epsilon == eps
        eps = eps * 0.9
    assert outcomes == {"goal", "hazard", "timeout"}
    assert sum(e.steps for e in s.episodes) == sum(st.executed for st in steps)
    assert sum(e.decisions for e in s.episodes) == len(steps) == s.step_count


def test_epsilon_stops_at_its_floor():
    s = Session(SessionConfig(alpha=0.5, epsilon=0.5, epsilon_decay=0.5, epsilon_min=0.1,
                              episodes=5, max_steps=5, seed=1))
    run_to_end(s)
    # 0.5, 0.25, then max(0.1, 0.125) = 0.125, then max(0.1, 0.0625) = 0.1, 0.1
    assert [e.epsilon for e in s.episodes] == [0.5, 0.25, 0.125, 0.1, 0.1]


def test_extend_continues_for_more_episodes():
    config = SessionConfig(alpha=0.5, epsilon=0.5, epsilon_decay=0.9, episodes=4, seed=6,
                           teacher="noisy:0.2")
    s = Session(config)
    run_to_end(s)
    assert s.finished and len(s.episodes) == 4
    s.extend(3)
    assert not s.finished and s.propose().episode == 4
    run_to_end(s)
    assert s.finished and len(s.episodes) == 7
    # The same as a session given the 7 episodes from the start.
    whole = Session(config.replace(episodes=7))
    run_to_end(whole)
    assert s.episodes == whole.episodes
    assert s.q.tobytes() == whole.q.tobytes()


def test_extend_needs_at_least_one_episode():
    s = Session(SessionConfig(seed=1))
    with pytest.raises(SessionError):
        s.extend(0)


def test_close_stops_feedback_and_undo():
    s = Session(SessionConfig(alpha=0.5, seed=1))
    s.feedback("accept")
    s.close()
    assert s.closed and not s.can_undo
    with pytest.raises(SessionError):
        s.feedback("accept")
    with pytest.raises(SessionError):
        s.undo()
    with pytest.raises(SessionError):
        s.teacher_step()
    with pytest.raises(SessionError):
        s.extend(1)
    s.close()  # idempotent


def test_teacher_step_on_a_closed_session_spends_no_advice():
    s = Session(SessionConfig(alpha=0.5, seed=1, teacher="oracle@5"))
    s.close()
    with pytest.raises(SessionError):
        s.teacher_step()
    assert s.teacher.remaining == 5  # the refused step gave no advice


# --- undo -------------------------------------------------------------------------------------

UNDO_CONFIG = dict(alpha=0.5, epsilon=0.4, epsilon_decay=0.9, max_steps=5, episodes=6, seed=7)


@pytest.mark.parametrize("algo", ["q", "sarsa"])
@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
def test_undo_of_human_decisions_gives_back_a_fresh_session(algo, mode):
    config = SessionConfig(algo=algo, mode=mode, **UNDO_CONFIG)
    s, fresh = Session(config), Session(config)
    first = s.propose()
    k = 0
    while len(s.episodes) < 2:  # cross at least two episode boundaries (max 5 steps each)
        s.feedback("reject" if k % 3 == 0 else "accept", -0.7 if k % 3 == 0 else None)
        k += 1
    for _ in range(k):
        s.undo()
    assert not s.can_undo
    assert s.propose() == first == fresh.propose()
    assert s.step_count == 0 and s.episodes == [] and s.last_step is None
    assert not s.q.any() and s.agent.epsilon == 0.4
    # From here both go the same way, decision for decision.
    for i in range(40):
        if s.finished:
            break
        assert s.propose() == fresh.propose()
        d = "reject" if i % 4 == 0 else "accept"
        assert s.feedback(d) == fresh.feedback(d)
    assert s.q.tobytes() == fresh.q.tobytes()
    assert s.episodes == fresh.episodes


@pytest.mark.parametrize("algo", ["q", "sarsa"])
@pytest.mark.parametrize("teacher", ["none", "oracle", "importance:2", "noisy:0.3",
                                     "probabilistic:0.5", "oracle@4"])
def test_undo_of_teacher_steps_gives_back_a_fresh_session(algo, teacher):
    config = SessionConfig(algo=algo, teacher=teacher, **UNDO_CONFIG)
    s, fresh = Session(config), Session(config)
    k = 12  # at most 5 steps an episode: at least two boundaries are crossed
    for _ in range(k):
        s.teacher_step()
    assert len(s.episodes) >= 2
    for _ in range(k):
        s.undo()
    assert s.step_count == 0 and s.episodes == [] and not s.q.any()
    assert s.teacher.remaining == fresh.teacher.remaining
    assert run_recording(s) == run_recording(fresh)
    assert s.q.tobytes() == fresh.q.tobytes()
    assert s.episodes == fresh.episodes


def test_undo_gives_back_the_advice_budget():
    s = Session(SessionConfig(alpha=0.5, seed=1, teacher="oracle@2"))
    assert s.teacher.remaining == 2
    step = s.teacher_step()
    assert step.feedback is True and s.teacher.remaining == 1
    s.undo()
    assert s.teacher.remaining == 2  # the advice was taken back with the step


def test_undo_and_redo_of_a_noisy_teacher_repeats_its_decisions():
    # Undo restores "the random state": redoing a step must give the same step again.
    s = Session(SessionConfig(alpha=0.5, seed=4, teacher="noisy:0.5"))
    for _ in range(20):
        first = s.teacher_step()
        s.undo()
        again = s.teacher_step()
        assert again == first


def test_undo_restores_epsilon_after_an_episode_end():
    s = Session(SessionConfig(alpha=0.5, epsilon=0.5, epsilon_decay=0.8, max_steps=4, episodes=3,
                              seed=2))
    while not s.episodes:
        before = s.propose()
        s.feedback("accept")
    assert s.agent.epsilon == 0.4 and s.propose().epsilon == 0.4  # 0.5 * 0.8
    s.undo()
    assert s.agent.epsilon == 0.5
    assert s.episodes == [] and s.propose() == before


def test_undo_after_the_last_episode_reopens_the_session():
    s = Session(SessionConfig(alpha=0.5, episodes=2, max_steps=4, seed=2))
    steps = run_to_end(s)
    assert s.finished
    s.undo()
    assert not s.finished and len(s.episodes) == 1
    assert s.propose().step == steps[-1].step
    assert s.teacher_step() == steps[-1]  # redone exactly
    assert s.finished


def test_undo_with_nothing_to_undo_raises():
    s = Session(SessionConfig(seed=1))
    assert not s.can_undo
    with pytest.raises(SessionError):
        s.undo()
    s.feedback("accept")
    s.undo()
    with pytest.raises(SessionError):
        s.undo()


def test_undo_depth_zero_keeps_nothing():
    s = Session(SessionConfig(seed=1), undo_depth=0)
    s.feedback("accept")
    assert not s.can_undo
    with pytest.raises(SessionError):
        s.undo()


def test_undo_depth_limits_how_far_back():
    s = Session(SessionConfig(seed=1, max_steps=50), undo_depth=2)
    for _ in range(5):
        s.feedback("accept")
    s.undo()
    s.undo()
    assert not s.can_undo and s.step_count == 3


# --- determinism ------------------------------------------------------------------------------

@pytest.mark.parametrize("teacher", ["none", "noisy:0.2"])
def test_same_config_same_run(teacher):
    config = SessionConfig(alpha=0.5, epsilon=0.6, epsilon_decay=0.9, episodes=20, seed=13,
                           teacher=teacher)
    a, b = Session(config), Session(config)
    assert run_recording(a) == run_recording(b)
    assert a.q.tobytes() == b.q.tobytes()
    assert a.episodes == b.episodes
    assert a.q.any()


def test_different_seeds_differ():
    config = SessionConfig(alpha=0.5, epsilon=0.6, epsilon_decay=0.9, episodes=20, seed=13,
                           teacher="noisy:0.2")
    a, b = Session(config), Session(config.replace(seed=14))
    run_to_end(a)
    run_to_end(b)
    assert a.q.tobytes() != b.q.tobytes()


@pytest.mark.parametrize("algo", ["q", "sarsa"])
@pytest.mark.parametrize("teacher", ["none", "oracle", "noisy:0.2", "probabilistic:0.5",
                                     "early:50", "importance:2", "mistake:2@20"])
def test_unbuffered_rng_gives_the_same_session(algo, teacher):
    config = SessionConfig(algo=algo, teacher=teacher, alpha=0.5, epsilon=0.6,
                           epsilon_decay=0.95, episodes=40, seed=21)
    results = []
    for buffered in (True, False):
        s = Session(config, buffered_rng=buffered, undo_depth=0)
        proposals = run_recording(s)
        results.append((s.q.tobytes(), s.step_count, s.episodes, proposals))
    buffered, plain = results
    assert buffered[0] == plain[0]
    assert buffered[1] == plain[1]
    assert buffered[2] == plain[2]  # every episode summary
    assert buffered[3] == plain[3]


@pytest.mark.parametrize("mode", ["shape", "veto"])
def test_unbuffered_rng_same_in_other_modes(mode):
    config = SessionConfig(algo="sarsa", teacher="noisy:0.2", mode=mode, alpha=0.5, epsilon=0.6,
                           epsilon_decay=0.95, episodes=40, seed=21)
    a = Session(config)
    b = Session(config, buffered_rng=False)
    assert run_recording(a) == run_recording(b)
    assert a.q.tobytes() == b.q.tobytes() and a.episodes == b.episodes


def test_an_undo_across_a_resume_keeps_the_raised_budget(tmp_path):
    """Finish, resume, then undo back over the step that ended the budget: the session goes on
    to the raised budget, and its log verifies (an undo once restored the old budget, so the
    session ended as "completed" at 6 of 12 episodes — found by the key storm)."""
    from tui_irl.session import open_log, read_log, verify

    config = SessionConfig(teacher="oracle", alpha=0.5, episodes=2, seed=4, max_steps=5)
    writer = open_log(config, tmp_path)
    session = Session(config, sink=writer, undo_depth=100)
    while not session.finished:
        session.teacher_step()
    session.close("completed")
    session.resume(2)
    session.undo()  # the step that ended episode 2, taken back after the resume
    assert not session.finished and session.episodes_target == 4
    while not session.finished:
        session.teacher_step()
    assert len(session.episodes) == 4
    session.close()
    log = read_log(writer.path)
    assert log.end["reason"] == "completed" and verify(log).ok


@pytest.mark.parametrize("algo", ["q", "sarsa"])
@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
@pytest.mark.parametrize("teacher", ["none", "noisy:0.3"])
def test_every_proposal_shows_the_q_row_as_it_is_then(algo, mode, teacher):
    """The Q row a proposal carries (the app shows it) is the table's row when it is made.

    The session reads that row once, while choosing the action; SARSA chooses before its update,
    so a step that leaves the robot where it was (a border, a veto) must read the row again.
    """
    session = Session(SessionConfig(algo=algo, mode=mode, teacher=teacher, episodes=40, seed=7,
                                    alpha=0.5, epsilon=0.3, epsilon_decay=1.0, step_reward=-0.5))
    stayed = 0
    while not session.finished:
        step = session.teacher_step()
        stayed += step.next_state == step.state
        if session.finished:
            break
        p = session.propose()
        assert p.q == session.q[p.state].tolist(), f"step {step.step}"
        assert step.q == session.q[step.state].tolist() or session._pending is not None
    assert stayed > 5  # the case that needs the second read happened


@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
def test_the_records_count_only_the_human_reward_that_entered_the_update(mode):
    """A person's explicit rewards (+2 with each accept, −3 with each reject): the step and the
    episode record carry an accept's only in shape, where it is added; a reject's always."""
    s = Session(SessionConfig(mode=mode, alpha=0.5, episodes=1, max_steps=8, seed=3), undo_depth=0)
    total, steps = 0.0, []
    while not s.finished:
        decision = "reject" if s.propose().action % 2 else "accept"
        st = s.feedback(decision, 2.0 if decision == "accept" else -3.0)
        steps.append(st)
        counted = -3.0 if decision == "reject" else (2.0 if mode == "shape" else 0.0)
        assert st.human_reward == counted
        if mode == "shape":
            assert st.reward == st.env_reward + (2.0 if decision == "accept" else -3.0)
        elif decision == "reject":
            assert st.reward == -3.0
        else:
            assert st.reward == st.env_reward
        total += counted
    assert {st.decision for st in steps} == {"accept", "reject"}
    assert s.episodes[0].human_reward == total


def test_a_session_that_makes_the_old_records_keeps_the_reward_as_given():
    config = SessionConfig(alpha=0.5, episodes=1, max_steps=5, seed=3)
    old, new = Session(config, schema=2), Session(config)
    while not new.finished:
        a, b = old.feedback("accept", 2.0), new.feedback("accept", 2.0)
        assert (a.human_reward, b.human_reward) == (2.0, 0.0)
        assert a.q == b.q and a.reward == b.reward  # the same learning
