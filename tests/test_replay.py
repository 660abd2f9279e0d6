"""Replay verification: a log rebuilds its session exactly, and any edit is caught."""

from __future__ import annotations

from pathlib import Path

import pytest

from tui_irl.base.errors import LogFormatError
from tui_irl.session import Session, SessionConfig, open_log, read_log, rebuild, verify

from conftest import forge, run_logged

ALGOS = ["q", "sarsa"]
MODES = ["replace", "shape", "veto"]
TEACHERS = ["none", "oracle", "noisy:0.2", "probabilistic:0.5", "early:60", "importance:2", "mistake:2@25"]


@pytest.mark.parametrize("teacher", TEACHERS)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("algo", ALGOS)
def test_fresh_logs_verify(sessions, algo, mode, teacher):
    config = SessionConfig(algo=algo, mode=mode, teacher=teacher, episodes=12, alpha=0.5,
                           epsilon=0.6, seed=21)
    log = read_log(run_logged(config, sessions, undo_every=17))
    report = verify(log)
    assert report.ok, report.message
    assert report.steps == len([r for r in log.records if r["type"] == "step"])
    assert report.undos == log.undos > 0


def _human_session(sessions: Path) -> Path:
    """A person's session: explicit decisions, rewards of several sizes, undo, a continuation."""
    config = SessionConfig(episodes=3, seed=8, alpha=0.5, mode="shape")
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    k = 0
    while not session.finished:
        p = session.propose()
        decision = "reject" if (p.action + k) % 3 == 0 else "accept"
        session.feedback(decision, human_reward=[None, 2.5, -0.75][k % 3], response_ms=100.0 + k)
        k += 1
        if k == 7:
            session.undo()
    session.extend(2)  # the person chose to go on after the summary
    while not session.finished:
        session.teacher_step()
    session.close()
    return writer.path


def test_a_persons_session_with_undo_and_continuation_verifies(sessions):
    log = read_log(_human_session(sessions))
    assert len(log.episodes) == 5
    assert {r["who"] for r in log.steps} == {"human", "teacher:none"}
    report = verify(log)
    assert report.ok, report.message


def _edit_step(path: Path, index: int, change) -> int:
    """Change the index-th step record of a log, hash chain recomputed; returns its line number."""
    found = []

    def edit(records):
        steps = [i for i, r in enumerate(records) if r["type"] == "step"]
        change(records[steps[index]])
        found.append(steps[index] + 1)

    forge(path, edit)
    return found[0]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda r: r.update(reward=r["reward"] + 1.0), "reward"),
        (lambda r: r.update(env_reward=-10.0), "env_reward"),
        (lambda r: r["q"].__setitem__(r["action"], r["q"][r["action"]] + 1e-12), "q"),
        (lambda r: r.update(action=(r["action"] + 1) % 4), "action"),
        (lambda r: r.update(human_reward=5.0), "human_reward"),
    ],
    ids=["reward", "env-reward", "q-by-1e-12", "action", "human-reward"],
)
def test_a_hand_edited_log_fails_at_the_edited_step(sessions, change, field):
    config = SessionConfig(teacher="oracle", episodes=10, alpha=0.5, seed=3)
    path = run_logged(config, sessions)
    line = _edit_step(path, 9, change)
    report = verify(read_log(path))
    assert not report.ok
    assert report.message.startswith("step 9 ")
    assert report.line == line
    if field not in ("action", "human_reward"):  # those change the decision the teacher re-makes
        assert f"{field} differs" in report.message


def test_a_persons_edited_reward_fails_at_its_step(sessions):
    path = _human_session(sessions)
    _edit_step(path, 4, lambda r: r.update(human_reward=r["human_reward"] + 0.5))
    report = verify(read_log(path))
    assert not report.ok and report.message.startswith("step 4 ")


def test_a_crashed_log_verifies_up_to_its_last_complete_line(sessions):
    config = SessionConfig(teacher="noisy:0.1", episodes=10, alpha=0.5, seed=6)
    path = run_logged(config, sessions)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])  # a crash in the middle of a line
    log = read_log(path)
    assert log.warnings and log.end is None
    report = verify(log)
    assert report.ok, report.message


def test_rebuild_stops_before_a_step(sessions):
    config = SessionConfig(teacher="oracle", episodes=10, alpha=0.5, seed=6)
    log = read_log(run_logged(config, sessions))
    session = rebuild(log, until=lambda rec: rec["step"] == 25)
    assert session.step_count == 25
    assert session.propose().state == log.steps[25]["state"]
    assert session.q[log.steps[24]["state"]].tolist() == log.steps[24]["q"]


def test_a_log_cut_between_a_final_step_and_its_episode_record_verifies(sessions):
    config = SessionConfig(teacher="oracle", episodes=10, alpha=0.5, seed=6)
    path = run_logged(config, sessions)
    lines = path.read_text().splitlines(keepends=True)
    last_end = max(i for i, line in enumerate(lines) if '"terminated":true' in line and i < len(lines) - 3)
    path.write_text("".join(lines[: last_end + 1]))  # the process died before the episode line
    report = verify(read_log(path))
    assert report.ok, report.message


def test_a_missing_episode_record_in_a_complete_log_is_a_difference(sessions):
    config = SessionConfig(teacher="oracle", episodes=10, alpha=0.5, seed=6)
    path = run_logged(config, sessions)
    original = path.read_text()
    lines = [line for line in original.splitlines(keepends=True) if '"episode":4,"steps"' not in line]
    path.write_text("".join(lines))
    with pytest.raises(LogFormatError, match="the hash chain breaks here"):
        read_log(path)
    path.write_text(original)  # a forger who recomputes the chain meets the order check
    forge(path, lambda records: records.remove(next(r for r in records if r["type"] == "episode" and r["episode"] == 4)))
    with pytest.raises(LogFormatError, match="step of episode 5 while episode 4 is running"):
        read_log(path)


def test_a_session_resumed_after_its_end_record_verifies(sessions):
    config = SessionConfig(teacher="noisy:0.2", episodes=4, alpha=0.5, seed=12)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    while not session.finished:
        session.teacher_step()
    session.close()
    first = read_log(writer.path)
    assert first.end is not None and len(first.episodes) == 4
    session.resume(3)  # the app's "continue" after the summary
    while not session.finished:
        session.teacher_step()
    session.undo()
    session.feedback("reject", -2.0)
    while not session.finished:
        session.teacher_step()
    session.close()
    log = read_log(writer.path)
    kinds = [r["type"] for r in log.records if r["type"] in ("end", "resume")]
    assert kinds == ["end", "resume", "end"]
    assert len(log.episodes) == 7 and log.end["episodes"] == 7
    report = verify(log)
    assert report.ok, report.message


def test_a_log_that_mixes_the_old_and_the_new_human_reward_records_does_not_verify(sessions):
    """New logs record an accept's unused reward as 0, old ones as given; each verifies, but one
    accept of a new log recorded the old way (with the chain computed again) does not."""
    path = run_logged(SessionConfig(teacher="noisy:0.3", alpha=0.5, episodes=4, seed=2), sessions)
    assert verify(read_log(path)).ok

    def one_as_before(records):
        first = next(r for r in records if r.get("decision") == "accept" and r["feedback"])
        first["human_reward"] = 1.0

    forge(path, one_as_before)
    report = verify(read_log(path))
    assert not report.ok and "human_reward differs" in report.message
