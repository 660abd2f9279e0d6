"""The Python API as the documentation shows it: a log written from Python, read, verified, compared, and
a study participant run from Python."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tui_irl.analysis.compare import compare, run_from_log
from tui_irl.session import Session, SessionConfig, open_log, read_log, verify
from tui_irl.session.study import Study, StudyError, load_protocol, study_status

from conftest import run_logged, write_protocol


def _train(session: Session) -> None:
    while not session.finished:
        session.teacher_step()


# --- the writer as a context manager -------------------------------------------------------------------
def test_a_log_writer_in_a_with_block_is_closed_and_its_log_verifies(sessions):
    config = SessionConfig(teacher="oracle", seed=1, episodes=3, max_steps=20)
    with open_log(config, sessions) as writer:
        session = Session(config, sink=writer)
        _train(session)
        session.close()
    assert writer.closed
    log = read_log(writer.path)
    assert log.end["reason"] == "completed" and len(log.episodes) == 3
    assert verify(log).ok


def test_a_with_block_that_raises_keeps_its_exception_and_the_log_so_far(sessions):
    config = SessionConfig(teacher="oracle", seed=2, episodes=3, max_steps=20)
    with pytest.raises(RuntimeError, match="stop here"), open_log(config, sessions) as writer:
        session = Session(config, sink=writer)
        for _ in range(5):
            session.teacher_step()
        raise RuntimeError("stop here")
    assert writer.closed
    log = read_log(writer.path)  # no end record: read, and verified, as far as it goes
    assert log.end is None and len(log.steps) == 5 and verify(log).ok


# --- a study participant from Python ---------------------------------------------------------------------
@pytest.fixture
def participant(tmp_path):
    study = Study(load_protocol(write_protocol(tmp_path)), tmp_path / "studies")
    with study.participant("p01") as person:
        person.begin(simulated=True)
        yield person


def test_a_participant_is_told_the_log_by_its_writer(participant):
    kind, entry = participant.next_item()
    config, header = participant.start(entry, seed=4, teacher="oracle")
    with open_log(config, participant.folder, study=header) as writer:
        participant.running(entry, writer)
        saved = json.loads(participant.file.read_text())["sessions"][0]
        assert (kind, saved["status"], saved["log"]) == ("session", "running", writer.path.name)
        session = Session(config, sink=writer)
        _train(session)
        session.close()
    participant.complete(entry)
    rows = study_status(participant.study.folder)
    assert rows[0]["conditions"][entry["condition"]] == "questionnaire"


def test_a_participant_takes_the_logs_path_or_name_too(participant):
    _, entry = participant.next_item()
    participant.running(entry, participant.folder / "one.jsonl")
    assert entry["log"] == "one.jsonl"
    participant.interrupt(entry)
    participant.running(entry, "two.jsonl")
    assert entry["log"] == "two.jsonl"


def test_a_log_outside_the_participants_folder_is_refused(participant, tmp_path):
    _, entry = participant.next_item()
    config, header = participant.start(entry, seed=5, teacher="oracle")
    with open_log(config, tmp_path / "sessions", study=header) as writer:
        with pytest.raises(StudyError, match=r"is not in participant p01's folder .*participant\.folder"):
            participant.running(entry, writer)
    assert json.loads(participant.file.read_text())["sessions"][0]["status"] == "todo"
    with pytest.raises(TypeError, match="LogWriter or a path, not int"):
        participant.running(entry, 7)


# --- study_status: which folder ----------------------------------------------------------------------------
def test_study_status_takes_the_studys_folder_or_the_study(participant):
    study = participant.study
    assert study.folder.name == "demo" and study_status(study.folder) == study_status(study)
    assert [r["participant"] for r in study_status(str(study.folder))] == ["p01"]


@pytest.mark.parametrize(("given", "says"), [
    (lambda s: s.folder.parent, "a folder of studies, not a study's folder: give one of them, {studies}/demo (demo)"),
    (lambda s: s.folder / "p01", "a participant's folder, not a study's: give the study's folder, {studies}/demo"),
    (lambda s: s.folder / "study.json", "study folder {studies}/demo/study.json: not a folder (give the study's folder, STUDIES_DIR/<study name>)"),
    (lambda s: s.folder / "missing", "no such study folder (give the study's folder, STUDIES_DIR/<study name>)"),
    (lambda s: s.folder / "p01" / "progress.json" / "x", "progress.json/x: under a file, not a folder (give the study"),
])
def test_a_wrong_folder_for_study_status_names_the_one_to_give(participant, given, says):
    study = participant.study
    with pytest.raises(StudyError) as error:
        study_status(given(study))
    assert says.format(studies=study.folder.parent) in str(error.value)


# --- compare: runs or logs -------------------------------------------------------------------------------------
@pytest.fixture
def two_logs(sessions):
    return [read_log(run_logged(SessionConfig(teacher="oracle", seed=s, episodes=4, max_steps=20, alpha=a), sessions))
            for s, a in ((1, 0.5), (2, 0.1))]


def test_compare_takes_session_logs_as_it_takes_runs(two_logs):
    from_logs = compare(two_logs)
    from_runs = compare([run_from_log(log) for log in two_logs])
    assert [(g.label, g.n, g.stats) for g in from_logs] == [(g.label, g.n, g.stats) for g in from_runs]
    assert compare(log for log in two_logs)[0].runs[0].source == str(two_logs[0].path)


def test_compare_groups_by_every_setting_that_differs_as_the_command_does(two_logs):
    labels = [g.label for g in compare(two_logs)]
    assert labels == ["Q-learning · replace · oracle · alpha 0.5", "Q-learning · replace · oracle · alpha 0.1"]
    assert [g.n for g in compare(two_logs, ("algo",))] == [2]


def test_compare_refuses_a_path_and_says_how_to_read_it(two_logs):
    with pytest.raises(TypeError, match=r"runs or session logs \(read_log\(path\)\), not PosixPath"):
        compare([Path(two_logs[0].path)])
