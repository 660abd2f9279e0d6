"""The teacher fitted to a person: ``model:PATH`` from recorded human decisions."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tui_irl.core.layout import Layout
from tui_irl.session import Session, SessionConfig, open_log, read_log, run_batch, verify
from tui_irl.session.model_teacher import MIN_DECISIONS, HumanModel, fit_model, layout_key
from tui_irl.session.teachers import load_teacher_spec, parse_teacher

from conftest import as_older_schema, forge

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


def _fitted_run(people, runs, *, schema: int = 3):
    """A session of a teacher fitted to the logs in ``people``, its records by ``schema``'s rules."""
    config = SessionConfig(episodes=8, alpha=0.5, seed=4, max_steps=40, teacher=f"model:{people}@150")
    writer = open_log(config, runs)
    session = Session(config, sink=writer, schema=schema)
    while not session.finished:
        session.teacher_step()
    session.close()
    return writer.path


@pytest.fixture
def people(tmp_path):
    folder = tmp_path / "people"
    folder.mkdir()
    for seed in range(2):
        person_log(folder, seed)
    return folder


def _verify_cli(capsys, path) -> tuple[int, str]:
    from tui_irl.cli.main import main

    status = main(["replay", "--verify", str(path)])
    out = capsys.readouterr()
    return status, (out.out + out.err).strip()


def test_a_fitted_teachers_log_keeps_its_rates_and_verifies_without_its_source_logs(tmp_path, people, capsys):
    path = _fitted_run(people, tmp_path / "runs")
    log = read_log(path)
    assert log.schema == 3
    model = fit_model(str(people))
    rates = model.rates(log.config.layout, log.config.layout.n_cells)
    assert log.teacher_model == rates.to_record()
    assert log.teacher_model["sources"] == [hashlib.sha256(p.read_bytes()).hexdigest()
                                            for p in sorted(people.glob("*.jsonl"))]
    assert any(None not in pair for pair in log.teacher_model["states"])  # states of their own
    assert verify(log).ok
    person_log(people, seed=5)  # the folder gains a log: the fit differs now
    assert fit_model(str(people)).pooled != model.pooled
    status, text = _verify_cli(capsys, path)
    assert status == 0 and "identical" in text, text
    shutil.rmtree(people)  # and goes
    status, text = _verify_cli(capsys, path)
    assert status == 0 and "identical" in text, text


def test_a_branch_of_a_fitted_teachers_log_decides_by_its_parents_rates(tmp_path, people):
    from tui_irl.session.replay import branch

    parent = read_log(_fitted_run(people, tmp_path / "runs"))
    shutil.rmtree(people)
    session, writer = branch(parent, frames=20, sessions_dir=tmp_path / "branches")
    while not session.finished:
        session.teacher_step()
    session.close()
    child = read_log(writer.path)
    assert child.teacher_model == parent.teacher_model
    assert verify(child).ok


def test_an_old_fitted_log_verifies_from_its_source_logs_as_before(tmp_path, people, capsys):
    """A schema 2 log of a fitted teacher (no ``teacher_model``): its logs are fitted again."""
    path = as_older_schema(_fitted_run(people, tmp_path / "runs", schema=2))
    log = read_log(path)
    assert log.schema == 2 and log.teacher_model is None
    status, text = _verify_cli(capsys, path)
    assert status == 0 and "identical" in text, text
    person_log(people, seed=5)
    status, text = _verify_cli(capsys, path)
    assert status == 1 and "differs" in text, text  # what schema 3 keeps from happening
    shutil.rmtree(people)
    status, text = _verify_cli(capsys, path)
    assert status == 2 and text.splitlines() == [f"tui-irl: error: teacher model:{people}: no session logs there "
                                                 "(a log, a folder of logs, or a glob)"], text


def _set(*keys, value):
    def edit(records):
        holder = records[0]
        for key in keys[:-1]:
            holder = holder[key]
        if value is _DELETE:
            del holder[keys[-1]]
        else:
            holder[keys[-1]] = value(holder[keys[-1]]) if callable(value) else value
    return edit


_DELETE = object()
_FIELD = "header field 'teacher_model"
DAMAGED_MODELS = {
    "nan-pooled-rate": (_set("teacher_model", "pooled", 0, value=float("nan")), f"{_FIELD}.pooled'"),
    "infinite-pooled-rate": (_set("teacher_model", "pooled", 1, value=float("inf")), f"{_FIELD}.pooled'"),
    "rate-above-1": (_set("teacher_model", "pooled", 0, value=1.5), f"{_FIELD}.pooled'"),
    "null-pooled-rate": (_set("teacher_model", "pooled", 0, value=None), f"{_FIELD}.pooled'"),
    "negative-state-rate": (_set("teacher_model", "states", 0, 0, value=-0.25), f"{_FIELD}.states'"),
    "nan-state-rate": (_set("teacher_model", "states", 3, 1, value=float("nan")), f"{_FIELD}.states'"),
    "text-state-rate": (_set("teacher_model", "states", 3, 1, value="0.5"), f"{_FIELD}.states'"),
    "state-missing": (_set("teacher_model", "states", value=lambda s: s[:-1]), "one pair per cell of the layout (16)"),
    "three-rates": (_set("teacher_model", "states", 0, value=[0.5, 0.5, 0.5]), f"{_FIELD}.states'"),
    "short-hash": (_set("teacher_model", "sources", 0, value="ab" * 31), f"{_FIELD}.sources'"),
    "upper-case-hash": (_set("teacher_model", "sources", 0, value=lambda h: h.upper()), f"{_FIELD}.sources'"),
    "not-hex-hash": (_set("teacher_model", "sources", 0, value="g" * 64), f"{_FIELD}.sources'"),
    "no-sources": (_set("teacher_model", "sources", value=[]), f"{_FIELD}.sources' must name 1 to 100,000 logs"),
    "too-many-sources": (_set("teacher_model", "sources", value=lambda s: s * 50_001),
                         f"{_FIELD}.sources' must name 1 to 100,000 logs, not 100,002"),
    "no-decisions": (_set("teacher_model", "decisions", value=0), f"{_FIELD}.decisions'"),
    "huge-decisions": (_set("teacher_model", "decisions", value=2**64), f"{_FIELD}.decisions'"),
    "unknown-key": (_set("teacher_model", "counts", value=[1]), "unknown field 'counts'"),
    "not-an-object": (_set("teacher_model", value=[0.5, 0.5]), f"{_FIELD}' must be an object"),
    "missing": (_set("teacher_model", value=_DELETE), "header is missing 'teacher_model'"),
    "on-another-teacher": (_set("config", "teacher", value="oracle"), f"{_FIELD}' is for a model:PATH teacher only"),
    "in-schema-2": (_set("schema", value=2), "header has an unknown field 'teacher_model'"),
}


@pytest.mark.parametrize("damage", list(DAMAGED_MODELS))
def test_a_damaged_fitted_teacher_field_is_one_line_naming_it(tmp_path, people, capsys, damage):
    """Each damage with the hash chain computed again: the field's check refuses the header."""
    edit, named = DAMAGED_MODELS[damage]
    path = _fitted_run(people, tmp_path / "runs")
    forge(path, edit)
    status, text = _verify_cli(capsys, path)
    assert status == 2, text
    assert "\n" not in text and text.startswith(f"tui-irl: error: {path}:1: ") and named in text, text
