"""SARSA under veto: a′ is the next action *executed*; a vetoed proposal is never bootstrapped from."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest

from tui_irl.analysis.metrics import final_q
from tui_irl.core.agents import Sarsa
from tui_irl.core.layout import Layout
from tui_irl.session import Session, SessionConfig, open_log, read_log, run_batch, verify
from tui_irl.session.config import preset_values
from tui_irl.session.replay import OLD_RULES_NOTE

from conftest import as_older_schema, run_logged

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


# --- each record's q: the row after its own update -------------------------------------------
def reference_rows(path):
    """Replay a SARSA-under-veto log from its raw lines by the rules docs/explanation/feedback-modes.md documents,
    with its own numpy Q-table (nothing of tui-irl): a veto moves Q(s, a) towards h alone at
    once; an executed step's update waits for the next executed action a′ and is made then,
    with Q(s′, a′) as it is at that moment; a record's row is its cell's row as the records
    before it show it, with its own update; a waiting update lands again (the next executed
    record shows it) after the vetoes made while it waited.

    Returns ``(step records, the row each should show, the agent's final table, vetoes of the
    entry of a waiting update)``.
    """
    lines = [json.loads(line) for line in Path(path).read_text(encoding="utf-8").splitlines()]
    cfg = lines[0]["config"]
    assert cfg["algo"] == "sarsa" and cfg["mode"] == "veto"
    alpha, gamma = cfg["alpha"], cfg["gamma"]
    real = np.zeros((cfg["layout"]["rows"] * cfg["layout"]["cols"], 4))  # updates in the order made
    shown = np.zeros_like(real)  # the table as the records show it, in their order
    steps, rows, own = [], [], {}
    waiting, held, same_entry = None, [], 0

    def learn(s, a, target):
        real[s, a] += alpha * (target - real[s, a])
        return real[s, a]

    def show(i):
        rec = steps[i]
        shown[rec["state"], rec["action"]] = own[i]
        rows[i] = shown[rec["state"]].tolist()

    for rec in lines[1:]:
        assert rec["type"] != "undo", "the reference replays logs without undo"
        if rec["type"] != "step":
            continue
        i = len(steps)
        steps.append(rec)
        rows.append(None)
        s, a = rec["state"], rec["action"]
        if not rec["executed"]:  # a veto: Q(s, a) moves towards h alone, the robot stays
            assert rec["reward"] == rec["human_reward"] and rec["next_state"] == s
            own[i] = learn(s, a, rec["reward"])
            if waiting is None:
                show(i)
            else:
                same_entry += (s, a) == (steps[waiting]["state"], steps[waiting]["action"])
                held.append(i)
            continue
        assert rec["human_reward"] == 0.0  # an accept's reward does not enter the update in veto
        if waiting is not None:  # this action is the a′ the waiting update waited for
            w = steps[waiting]
            own[waiting] = learn(w["state"], w["action"], w["reward"] + gamma * real[w["next_state"], a])
            for j in (waiting, *held):
                show(j)
            shown[w["state"], w["action"]] = own[waiting]  # the waiting update lands
            waiting, held = None, []
        if rec["terminated"]:
            own[i] = learn(s, a, rec["reward"])
        elif rec["truncated"]:  # bootstraps from a proposal the log does not hold: taken as logged
            own[i] = real[s, a] = rec["q"][a]
        else:
            waiting = i
            continue
        show(i)
    assert waiting is None  # every session here ends its last episode
    return steps, rows, real, same_entry


def test_every_record_shows_its_row_after_its_own_update(sessions):
    """41 sessions (seeds 0-39 and 1054, whose step 25 once showed −0.475, the value of the
    update that waited, instead of its own −0.5): every record's q is the row the reference
    replay gives it, the agent's table ends as the end record's, and the reader's rebuild
    from the records gives it too."""
    base = {**preset_values("fast"), "algo": "sarsa", "mode": "veto", "teacher": "noisy:0.2", "episodes": 25}
    vetoes = same_entry = 0
    for seed in [*range(40), 1054]:
        path = run_logged(SessionConfig(**base, seed=seed), sessions)
        steps, rows, real, same = reference_rows(path)
        wrong = [(rec["step"], rec["q"], row) for rec, row in zip(steps, rows, strict=True) if rec["q"] != row]
        assert wrong == [], f"seed {seed}"
        log = read_log(path)
        assert np.array_equal(np.array(log.end["q"]), real), f"seed {seed}"
        assert np.array_equal(final_q(log), real), f"seed {seed}"
        vetoes += sum(not rec["executed"] for rec in steps)
        same_entry += same
    assert vetoes > 1000 and same_entry > 50  # the case in question came up, many times


def _veto_of_the_waiting_entry(sessions):
    """A session on a corridor that is made to bump into the wall (the robot stays, the update
    waits) and then to veto that same action: the update that waits and the veto's own differ."""
    layout = Layout(rows=1, cols=3, goal=(0, 2), hazards=(), start=(0, 0))
    config = SessionConfig(algo="sarsa", mode="veto", layout=layout, alpha=0.5, gamma=0.9,
                           epsilon=1.0, epsilon_decay=1.0, step_reward=-1.0, episodes=3, seed=4)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    while session.propose().action == RIGHT:  # RIGHT would move: veto it
        session.feedback("reject")
    bump = session.feedback("accept")
    assert bump.next_state == bump.state and bump.executed
    between = []  # vetoes of the cell's other actions
    while session.propose().action != bump.action:
        between.append(session.feedback("reject"))
    veto = session.feedback("reject")
    return session, writer, bump, veto, between


def test_a_veto_of_the_waiting_entry_shows_its_own_update_and_the_update_lands_after_it(sessions):
    session, writer, bump, veto, _ = _veto_of_the_waiting_entry(sessions)
    s, a = bump.state, bump.action
    mine = session.q[s, a]  # the veto's own update; the bump's waits
    while session.propose().action == RIGHT:
        session.feedback("reject")
    landing = session.feedback("accept")  # executed: a′ for the bump
    landed = session.q[s, a]
    assert landed != mine
    session.close("quit")
    log = read_log(writer.path)
    records = {r["step"]: r for r in log.steps}
    assert records[veto.step]["q"][a] == mine
    assert records[bump.step]["q"][a] == records[landing.step]["q"][a] == landed
    assert verify(log).ok and np.array_equal(final_q(log), np.array(log.end["q"]))


@pytest.mark.parametrize("then", ["close", "undo the landing"])
def test_the_rebuilt_table_has_the_update_that_landed_after_a_veto_of_its_entry(sessions, then):
    """The update lands with no record of its cell after it: when the session closes, or when
    the step it waited for is undone. The reader's rebuild must still end as the end record."""
    session, writer, bump, veto, _ = _veto_of_the_waiting_entry(sessions)
    if then == "undo the landing":
        while session.propose().action == RIGHT:
            session.feedback("reject")
        session.feedback("accept")
        session.undo()
    session.close("quit")
    log = read_log(writer.path)
    end = np.array(log.end["q"])
    assert log.steps[-1]["step"] == veto.step
    assert log.steps[-1]["q"][veto.action] != end[veto.state, veto.action]  # the veto's own value
    assert verify(log).ok and np.array_equal(final_q(log), end)


def test_a_log_written_before_shows_the_waiting_value_and_still_verifies(sessions, monkeypatch):
    """Seed 1054 written as before (a schema 2 log): its veto of the waiting entry shows the
    value of the update that waited, and verify accepts it as such a log."""
    import conftest

    monkeypatch.setattr(conftest, "Session", functools.partial(Session, schema=2))
    config = SessionConfig(**{**preset_values("fast"), "algo": "sarsa", "mode": "veto",
                              "teacher": "noisy:0.2", "episodes": 25, "seed": 1054})
    log = read_log(as_older_schema(run_logged(config, sessions)))
    steps, rows, _, _ = reference_rows_of_old(log)
    differ = [rec for rec, row in zip(steps, rows, strict=True) if rec["q"] != row]
    assert differ and all(not rec["executed"] for rec in differ)
    report = verify(log)
    assert report.ok and OLD_RULES_NOTE in report.notes


def reference_rows_of_old(log):
    """:func:`reference_rows` of a log written before (its accepts carry +h): the same log with
    the accepts' rewards as the rule records them now."""
    lines = [json.dumps(log.header)]
    for rec in log.records:
        rec = {k: v for k, v in rec.items() if k != "_line"}
        if rec["type"] == "step" and rec["decision"] == "accept":
            rec["human_reward"] = 0.0
        lines.append(json.dumps(rec))
    path = log.path.with_suffix(".now")
    path.write_text("\n".join(lines) + "\n")
    return reference_rows(path)


def test_an_undone_veto_of_the_waiting_entry_leaves_the_rows_as_before_it(sessions):
    """The veto of the waiting entry and the veto before it are undone while the update still
    waits, and that veto is made again: its record shows the waiting update's value again, as
    it did before (the undone veto of the entry is as if it had never been made)."""
    session, writer, bump, veto, between = _veto_of_the_waiting_entry(sessions)
    assert between
    session.undo()
    session.undo()
    again = session.feedback("reject")  # the same proposal again: undo restored the random state
    assert (again.state, again.action) == (between[-1].state, between[-1].action)
    session.feedback("accept")  # the waiting entry's action, executed this time
    session.close("quit")
    log = read_log(writer.path)
    records = {r["step"]: r for r in log.steps}
    landed = records[bump.step]["q"][bump.action]
    assert records[again.step]["q"][bump.action] == landed
    assert verify(log).ok and np.array_equal(final_q(log), np.array(log.end["q"]))
