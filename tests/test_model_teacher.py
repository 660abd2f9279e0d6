"""The teacher fitted to a person: ``model:PATH`` from recorded human decisions."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tui_irl.core.layout import Layout
from tui_irl.session import Session, SessionConfig, open_log, read_log, run_batch, verify
from tui_irl.session.model_teacher import MIN_DECISIONS, HumanModel, fit_model, layout_key
from tui_irl.session.teachers import load_teacher_spec, parse_teacher

P_OPT, P_NON = 0.9, 0.2


def person_log(folder, seed: int = 0, episodes: int = 30):
    """A session in which a 'person' accepts optimal proposals with P_OPT, others with P_NON."""
    config = SessionConfig(episodes=episodes, alpha=0.5, seed=seed, max_steps=40)
    writer = open_log(config, folder)
    session = Session(config, sink=writer)
    rng = np.random.default_rng(100 + seed)
    truth = np.zeros(4, int)  # accepted optimal, optimal, accepted other, other
    while not session.finished:
        p = session.propose()
        optimal = bool(session.plan.optimal[p.state, p.action])
        accept = rng.random() < (P_OPT if optimal else P_NON)
        truth += [accept and optimal, optimal, accept and not optimal, not optimal]
        session.feedback("accept" if accept else "reject", who="human", response_ms=300.0)
    session.close()
    return writer.path, truth


def test_the_fit_counts_human_decisions_with_a_beta_1_1_prior(tmp_path):
    path, truth = person_log(tmp_path)
    model = fit_model(str(path))
    assert model.pooled == tuple(int(x) for x in truth)
    a_opt, n_opt, a_non, n_non = truth
    assert model.pooled_rates == pytest.approx(((a_opt + 1) / (n_opt + 2), (a_non + 1) / (n_non + 2)))
    assert model.pooled_rates[0] == pytest.approx(P_OPT, abs=0.08)
    assert model.pooled_rates[1] == pytest.approx(P_NON, abs=0.08)


def test_states_with_enough_decisions_have_their_own_rates_the_others_the_pooled_ones(tmp_path):
    counts = np.zeros((16, 4), int)
    counts[5] = [MIN_DECISIONS, MIN_DECISIONS, 0, MIN_DECISIONS - 1]  # enough optimal ones, too few others
    optimal = np.zeros((16, 4), bool)
    optimal[:, 0] = True
    same = Layout()
    model = HumanModel(sources=("x",), layout=layout_key(same), counts=counts, pooled=(40, 50, 10, 50))
    table = model.accept_table(optimal, same)
    assert table[5, 0] == pytest.approx((MIN_DECISIONS + 1) / (MIN_DECISIONS + 2))  # its own
    assert table[5, 1] == pytest.approx(11 / 52)  # pooled: too few non-optimal decisions there
    assert table[0, 0] == pytest.approx(41 / 52) and table[0, 2] == pytest.approx(11 / 52)
    other = Layout(rows=5, cols=5, goal=(4, 4), hazards=())
    assert model.accept_table(np.ones((25, 4), bool), other)[5, 0] == pytest.approx(41 / 52)  # another layout


def test_the_model_plays_the_person_in_a_session_and_replays_exactly(tmp_path):
    people = tmp_path / "people"
    people.mkdir()
    for seed in range(3):
        person_log(people, seed)
    config = SessionConfig(episodes=40, alpha=0.5, seed=9, max_steps=40, teacher=f"model:{people}")
    writer = open_log(config, tmp_path / "runs")
    session = Session(config, sink=writer)
    while not session.finished:
        session.teacher_step()
    session.close()
    log = read_log(writer.path)
    assert {s["who"] for s in log.steps} == {"teacher:model"} and all(s["feedback"] for s in log.steps)
    opt = [s["decision"] == "accept" for s in log.steps if session.plan.optimal[s["state"], s["action"]]]
    non = [s["decision"] == "accept" for s in log.steps if not session.plan.optimal[s["state"], s["action"]]]
    assert np.mean(opt) == pytest.approx(P_OPT, abs=0.1) and np.mean(non) == pytest.approx(P_NON, abs=0.1)
    assert verify(log).ok


def test_the_model_runs_in_the_vectorised_batch_with_the_persons_accept_rates(tmp_path):
    path, _ = person_log(tmp_path, episodes=60)
    config = SessionConfig(episodes=30, alpha=0.5, max_steps=40, teacher=f"model:{path}")
    result = run_batch(config, seeds=range(200))
    assert (result.feedback == result.decisions).all()  # a person judges every proposal
    share = result.rejects.sum() / result.decisions.sum()
    sessions = []
    for seed in range(20):
        s = Session(config.replace(seed=seed), undo_depth=0)
        rejects = decisions = 0
        while not s.finished:
            step = s.teacher_step()
            rejects += step.decision == "reject"
            decisions += 1
        sessions.append(rejects / decisions)
    assert share == pytest.approx(np.mean(sessions), abs=0.05)


def test_specs_and_errors(tmp_path):
    spec = parse_teacher("model:some/dir/*.jsonl@50")
    assert (spec.name, spec.path, spec.budget, str(spec)) == ("model", "some/dir/*.jsonl", 50, "model:some/dir/*.jsonl@50")
    with pytest.raises(Exception, match="no session logs there"):
        load_teacher_spec(f"model:{tmp_path}/nothing")
    plain = SessionConfig(episodes=2, teacher="oracle")
    w = open_log(plain, tmp_path)
    s = Session(plain, sink=w)
    while not s.finished:
        s.teacher_step()
    s.close()
    with pytest.raises(Exception, match="none of the 1 logs holds a human decision"):
        load_teacher_spec(f"model:{w.path}")


def test_train_and_sweep_take_a_model_teacher_on_the_command_line(tmp_path):
    path, _ = person_log(tmp_path)
    env_run = lambda *a: subprocess.run([sys.executable, "-m", "tui_irl", *a], cwd=tmp_path, capture_output=True,  # noqa: E731
                                        text=True, timeout=120)
    done = env_run("train", "--headless", "--no-progress", "--episodes", "5", "--teacher", f"model:{tmp_path}/*.jsonl",
                   "--sessions-dir", "runs")
    assert done.returncode == 0, done.stderr
    done = env_run("sweep", "--seeds", "5", "--episodes", "5", "--teacher", "oracle", f"model:{path}",
                   "--format", "csv", "--no-progress")
    assert done.returncode == 0, done.stderr
    assert f"model:{path}" in done.stdout
    bad = env_run("train", "--headless", "--episodes", "5", "--teacher", "model:missing/")
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "tui-irl: error: teacher model:missing/: no session logs there (a log, a folder of logs, or a glob)"]
