"""SARSA under veto: a′ is the next action *executed*; a vetoed proposal is never bootstrapped from."""

from __future__ import annotations

import numpy as np
import pytest

from tui_irl.analysis.metrics import final_q
from tui_irl.core.agents import Sarsa
from tui_irl.core.layout import Layout
from tui_irl.session import Session, SessionConfig, open_log, read_log, run_batch, verify
from tui_irl.session.config import preset_values

from conftest import run_logged

RIGHT = 3


def next_executed_actions(steps):
    """For each executed step that neither ends nor truncates its episode: the next executed action."""
    out, waiting = [], None
    for st in steps:
        if not st.executed:
            continue
        if waiting is not None:
            out.append(st.action)
        waiting = None if (st.terminated or st.truncated) else st
    return out


def bootstraps(monkeypatch, config):
    """Run ``config``'s teacher to the end; returns the steps and the a′ of every bootstrap."""
    used = []
    update = Sarsa._update

    def spy(self, state, action, reward, next_state, terminated, next_action=None):
        if not terminated:
            used.append(next_action)
        return update(self, state, action, reward, next_state, terminated, next_action)

    monkeypatch.setattr(Sarsa, "_update", spy)
    session = Session(config, undo_depth=0)
    steps = []
    while not session.finished:
        steps.append(session.teacher_step())
    return steps, used


@pytest.mark.parametrize("teacher", ["oracle", "noisy:0.2", "mistake:2"])
def test_the_target_bootstraps_from_the_next_executed_action(monkeypatch, teacher):
    """Counts the bootstraps whose a′ is not the next executed action — in particular those whose
    a′ is a proposal that was then vetoed (the old loop's hundreds in 300 oracle episodes)."""
    config = SessionConfig(**{**preset_values("paper-sarsa"), "mode": "veto", "teacher": teacher,
                              "episodes": 300, "seed": 3})
    steps, used = bootstraps(monkeypatch, config)
    going_on = [i for i, st in enumerate(steps) if st.executed and not st.terminated]
    assert len(used) == len(going_on)  # one bootstrap per executed step that does not end
    vetoed_after, last = {}, None  # an executed step -> the proposals vetoed right after it
    for i, st in enumerate(steps):
        if st.executed:
            last, vetoed_after[i] = i, []
        elif last is not None:
            vetoed_after[last].append(st.action)
    taken = iter(next_executed_actions(steps))
    wrong = vetoed = 0
    for i, a in zip(going_on, used, strict=True):
        if steps[i].truncated:  # the episode ends: a′ is the proposal for a next step that never comes
            continue
        if a != next(taken):
            wrong += 1
            vetoed += a in vetoed_after[i]
    assert sum(not st.executed for st in steps) > 100  # the teacher vetoed, often
    assert (wrong, vetoed) == (0, 0)


def test_one_corridor_learns_exactly_gamma_times_the_goal():
    """1×3 corridor, goal on the right, the oracle vetoes every other move, ε = 1, α = 1: the only
    executed move is RIGHT, so Q(0, RIGHT) = γ · Q(1, RIGHT) = 0.9 · 10 from the second episode on,
    in the loop and in the batch engine alike. Bootstrapping from the next *proposal* (uniform
    over four actions, three of them vetoed to −1) would give 9 only a quarter of the time."""
    layout = Layout(rows=1, cols=3, goal=(0, 2), hazards=(), start=(0, 0))
    config = SessionConfig(algo="sarsa", mode="veto", teacher="oracle", layout=layout, alpha=1.0,
                           gamma=0.9, epsilon=1.0, epsilon_decay=1.0, episodes=3, seed=0)
    for seed in range(20):
        s = Session(config.replace(seed=seed), undo_depth=0)
        while not s.finished:
            s.teacher_step()
        assert s.q[0, RIGHT] == 9.0 and s.q[1, RIGHT] == 10.0
    result = run_batch(config, range(200))
    assert (result.q[:, 0, RIGHT] == 9.0).all() and (result.q[:, 1, RIGHT] == 10.0).all()


@pytest.mark.parametrize("teacher", ["noisy:0.3", "oracle", "probabilistic:0.5"])
@pytest.mark.parametrize("undo_every", [0, 5, 7])
def test_the_log_stays_exact_with_updates_that_wait(sessions, teacher, undo_every):
    """The Q-table rebuilt from the step records equals the end record's, and the log verifies,
    with undos at every kind of moment (a veto while an update waits, the executed step itself,
    the step that completed the update)."""
    config = SessionConfig(algo="sarsa", mode="veto", teacher=teacher, episodes=25, alpha=0.5,
                           epsilon=0.6, max_steps=15, seed=11)
    log = read_log(run_logged(config, sessions, undo_every=undo_every))
    assert verify(log).ok
    assert np.array_equal(final_q(log), np.array(log.end["q"]))
    assert sum(not r["executed"] for r in log.steps) > 20


def test_quitting_while_an_update_waits_makes_it_with_the_waiting_proposal(sessions):
    config = SessionConfig(algo="sarsa", mode="veto", episodes=5, alpha=0.5, epsilon=0.0, seed=2)
    writer = open_log(config, sessions)
    s = Session(config, sink=writer)
    s.feedback("accept")  # executed: its update waits for the next executed action
    s.feedback("reject")  # vetoed
    again = s.propose()
    s.close("quit")
    log = read_log(writer.path)
    assert [r["executed"] for r in log.steps] == [True, False]
    first = log.steps[0]
    expected = 0.5 * (first["reward"] + config.gamma * s.q[first["next_state"], again.action])
    assert log.steps[0]["q"][first["action"]] == s.q[first["state"], first["action"]] == expected
    assert log.end["reason"] == "quit" and verify(log).ok
    assert np.array_equal(final_q(log), np.array(log.end["q"]))
