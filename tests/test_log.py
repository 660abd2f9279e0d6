"""The session log: what the writer puts on disk, and how the reader checks it."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest

from tui_irl.base.errors import LogFormatError
from tui_irl.base.version import __version__
from tui_irl.session import Session, SessionConfig, open_log, read_log
from tui_irl.session.log import MemoryLog
from tui_irl.session.writer import LogWriteError, LogWriter, new_log_path, sessions_dir

from conftest import forge


class Tee:
    """A sink that hands every record to several sinks."""

    def __init__(self, *sinks):
        self.sinks = sinks

    def step(self, st):
        for s in self.sinks:
            s.step(st)

    def undo(self, *args):
        for s in self.sinks:
            s.undo(*args)

    def row_changed(self, state):
        for s in self.sinks:
            if hasattr(s, "row_changed"):
                s.row_changed(state)

    def episode(self, ep):
        for s in self.sinks:
            s.episode(ep)

    def end(self, session, reason):
        for s in self.sinks:
            s.end(session, reason)


def strip(records):
    return [{k: v for k, v in r.items() if k != "_line"} for r in records]


@pytest.mark.parametrize("algo", ["q", "sarsa"])
@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
def test_written_records_equal_the_session_records_bit_for_bit(sessions, algo, mode):
    config = SessionConfig(algo=algo, mode=mode, teacher="noisy:0.3", alpha=0.5, episodes=15, seed=5)
    writer = open_log(config, sessions)
    memory = MemoryLog(config)
    session = Session(config, sink=Tee(writer, memory))
    k = 0
    while not session.finished:
        session.teacher_step()
        k += 1
        if k % 13 == 0:
            session.undo()
    session.close()
    on_disk = read_log(writer.path)
    assert strip(on_disk.records) == strip(memory.records)
    # Equality of floats compares values; the text must also give the same bits.
    for disk, mem in zip(on_disk.records, memory.records, strict=True):
        if disk["type"] == "step":
            assert [v.hex() for v in disk["q"]] == [float(v).hex() for v in mem["q"]]
    assert on_disk.undos == k // 13
    assert on_disk.warnings == []


def test_header_holds_the_whole_configuration(sessions):
    config = SessionConfig(teacher="importance:2@40", seed=9, name="pilot", episodes=3)
    writer = open_log(config, sessions)
    Session(config, sink=writer).close()
    first = json.loads(writer.path.read_text().splitlines()[0])
    assert first["type"] == "header" and first["schema"] == 3 and first["tool"] == "tui-irl"
    assert first["version"] == __version__
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", first["created"])
    assert first["seed"] == 9 and first["parent"] is None
    assert SessionConfig.from_dict(first["config"]) == config


def test_end_record_carries_the_final_q_table(logged):
    log = logged(teacher="oracle")
    end = log.end
    assert end["reason"] == "completed"
    assert end["episodes"] == 20 == len(log.episodes)
    assert end["steps"] == len(log.steps)
    table = [[0.0] * 4 for _ in range(16)]
    for rec in log.steps:
        table[rec["state"]] = rec["q"]
    assert end["q"] == table


def test_file_names_follow_the_pattern_and_never_collide(tmp_path):
    config = SessionConfig(algo="sarsa", seed=42, name="run-1")
    first = open_log(config, tmp_path)
    second = open_log(config, tmp_path)
    first.close()
    second.close()
    assert re.fullmatch(r"\d{8}T\d{6}Z-sarsa-s42-run-1\.jsonl", first.path.name)
    assert first.path != second.path
    assert second.path.name.startswith(first.path.stem)


def test_an_existing_file_is_never_overwritten(tmp_path):
    path = tmp_path / "taken.jsonl"
    path.write_text("precious\n")
    with pytest.raises(LogWriteError, match="exists already"):
        LogWriter(path, SessionConfig())
    assert path.read_text() == "precious\n"


def test_new_log_path_makes_the_folder(tmp_path):
    folder = tmp_path / "a" / "b"
    path = new_log_path(folder, SessionConfig(seed=1))
    assert folder.is_dir() and path.parent == folder and not path.exists()


def test_a_sessions_folder_that_is_a_file_is_refused(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(LogWriteError, match="not a folder"):
        open_log(SessionConfig(), blocker)
    with pytest.raises(LogWriteError):
        open_log(SessionConfig(), blocker / "below")


def test_sessions_dir_precedence(monkeypatch, tmp_path):
    monkeypatch.delenv("TUI_IRL_SESSIONS", raising=False)
    assert sessions_dir() == Path("sessions")
    monkeypatch.setenv("TUI_IRL_SESSIONS", str(tmp_path / "env"))
    assert sessions_dir() == tmp_path / "env"
    assert sessions_dir(tmp_path / "explicit") == tmp_path / "explicit"


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_a_decision_at_a_persons_pace_reaches_the_file_before_the_session_ends(sessions):
    config = SessionConfig(episodes=5, seed=2)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    time.sleep(0.01)  # a person takes far longer than the writer's batching window
    session.feedback("accept")
    deadline = time.monotonic() + 10
    while len(_lines(writer.path)) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    lines = _lines(writer.path)
    assert len(lines) == 2 and json.loads(lines[1])["type"] == "step"
    session.close()


def test_at_a_persons_pace_an_episode_summary_is_written_with_its_last_step(sessions):
    config = SessionConfig(episodes=3, seed=2, max_steps=3)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    while not session.episodes:
        time.sleep(0.002)  # slower than the batching window, as a person is
        session.feedback("accept")
    kinds = [json.loads(x)["type"] for x in _lines(writer.path)]  # read before anything else is written
    assert kinds[-2:] == ["step", "episode"]
    session.close()


def test_flush_and_sync_put_a_burst_on_disk(sessions):
    config = SessionConfig(episodes=1000, seed=2)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    for _ in range(50):
        session.teacher_step()
    writer.sync()
    steps = [json.loads(x) for x in _lines(writer.path)[1:]]
    assert sum(r["type"] == "step" for r in steps) == 50
    session.close()


# --- reading: errors and warnings ----------------------------------------------------------
@pytest.fixture
def good_log(logged) -> Path:
    return logged(teacher="oracle").path


def _rewrite(path: Path, edit) -> Path:
    lines = path.read_text().splitlines(keepends=True)
    edit(lines)
    path.write_text("".join(lines))
    return path


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty file"),
        (b"a,b,c\n1,2,3\n", "not a tui-irl session log"),
        (b'{"type": "step"}\n', "not a tui-irl session log"),
        (b'{"type":"header","schema":1,"tool":"tui-irl","version":"0","created":"2026-01-01T00:00:00Z","seed":1,"config":{"algo":"dqn"},"parent":null}\n', "header field 'config' is missing"),
    ],
    ids=["empty", "csv", "no-header", "bad-config"],
)
def test_foreign_files_are_refused(tmp_path, content, message):
    path = tmp_path / "x.jsonl"
    path.write_bytes(content)
    with pytest.raises(LogFormatError, match=message):
        read_log(path)


def test_missing_and_folder_paths_are_refused(tmp_path):
    with pytest.raises(LogFormatError, match="cannot read"):
        read_log(tmp_path / "nope.jsonl")
    with pytest.raises(LogFormatError, match="is a folder"):
        read_log(tmp_path)


def test_a_last_line_cut_off_by_a_crash_loads_with_a_warning(good_log):
    full = read_log(good_log)
    data = good_log.read_bytes()
    cut = data.rfind(b"\n", 0, len(data) - 1)  # the start of the last line (the end record)
    good_log.write_bytes(data[: cut + 1] + data[cut + 1 : cut + 30])
    log = read_log(good_log)
    assert len(log.warnings) == 1 and "incomplete" in log.warnings[0]
    assert log.end is None
    assert log.steps == full.steps and log.episodes == full.episodes


def test_undo_records_take_steps_and_episodes_back(sessions):
    config = SessionConfig(episodes=3, seed=4, alpha=0.5)
    writer = open_log(config, sessions)
    session = Session(config, sink=writer)
    while len(session.episodes) < 1:
        session.teacher_step()
    session.undo()  # takes back the step that ended episode 0 and the episode with it
    session.close()
    log = read_log(writer.path)
    assert log.undos == 1
    assert log.episodes == []
    assert len(log.steps) == session.step_count


def test_a_resume_record_must_follow_an_end_record(good_log):
    forge(good_log, lambda records: records.insert(2, {"type": "resume", "episodes": 30}))
    with pytest.raises(LogFormatError, match=":3: a resume record must follow an end record"):
        read_log(good_log)


def test_resume_refuses_an_open_session(sessions):
    from tui_irl.session import SessionError

    session = Session(SessionConfig(episodes=2))
    with pytest.raises(SessionError, match="not closed"):
        session.resume(1)


STUDY = {"name": "pilot", "participant": "P07", "condition": "veto", "position": 2,
         "protocol_sha256": "ab" * 32}


def test_a_study_header_is_written_and_its_types_are_checked(sessions):
    config = SessionConfig(episodes=1, seed=3)
    writer = open_log(config, sessions, study=STUDY)
    Session(config, sink=writer).close()
    assert read_log(writer.path).header["study"] == STUDY
    for bad, message in [({**STUDY, "position": "2"}, "'study.position' must be a whole number"),
                         ({**STUDY, "participant": 7}, "'study.participant' must be a string"),
                         ({**STUDY, "extra": 1}, "'study' has an unknown field 'extra'")]:
        forge(writer.path, lambda records, bad=bad: records[0].update(study=bad))
        with pytest.raises(LogFormatError, match=re.escape(message)):
            read_log(writer.path)


@pytest.mark.parametrize("changes", [dict(reward_size=0.0, mode="replace"), dict(step_reward=-0.0, mode="shape"),
                                     dict(reward_size=0.0, mode="veto")], ids=["size-0", "step-minus-0", "veto-0"])
def test_negative_zeros_are_written_as_negative_zeros(sessions, changes):
    config = SessionConfig(teacher="noisy:0.5", episodes=6, alpha=0.5, seed=4, **changes)
    writer = open_log(config, sessions)
    memory = MemoryLog(config)
    session = Session(config, sink=Tee(writer, memory))
    while not session.finished:
        session.teacher_step()
    session.close()
    on_disk = read_log(writer.path)
    signs = set()
    for disk, mem in zip(on_disk.records, memory.records, strict=True):
        for key in ("human_reward", "env_reward", "reward"):
            if key in mem:
                assert float(disk[key]).hex() == float(mem[key]).hex(), (key, disk, mem)
                signs.add(float(mem[key]).hex())
    assert "-0x0.0p+0" in signs  # the case this is about did occur
