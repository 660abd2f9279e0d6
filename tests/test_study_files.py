"""A study's files under damage: progress files, cut logs, full disks, folders that cannot be folders.

Every refusal is one line naming the file (and for a damaged file the field, by its path in the
file) with exit status 2, and the files stay as they were.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_orphans import _limit_file_size, full_disk

from tui_irl.cli.main import main
from tui_irl.session.study import Study, cut_short, load_protocol, study_status

from conftest import BASE, forge, write_protocol

ENV = {k: v for k, v in os.environ.items() if k not in ("TUI_IRL_SESSIONS", "TUI_IRL_STUDIES")}


def tui(*args: str, cwd: Path, preexec=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env={**ENV, "COLUMNS": "200"},
                          capture_output=True, text=True, timeout=60, preexec_fn=preexec)


def _as_people(studies: Path) -> None:
    """Record the simulated participants as people, so that every report analyses them."""
    for progress in studies.glob("demo/*/progress.json"):
        data = json.loads(progress.read_text())
        data["simulated"] = False
        progress.write_text(json.dumps(data, indent=2))


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A protocol and a study of two participants who finished it (in ``studies/demo``)."""
    root = tmp_path_factory.mktemp("study")
    proto = write_protocol(root)
    for i, pid in enumerate(["p1", "p2"]):
        assert main(["study", "run", str(proto), "--participant", pid, "--headless", "--seed", str(10 * i),
                     "--studies-dir", str(root / "studies"), "--no-progress"]) == 0
    _as_people(root / "studies")
    return root


@pytest.fixture
def study(finished, tmp_path, monkeypatch) -> Path:
    """A copy of the finished study in ``tmp_path`` (the current folder)."""
    shutil.copy(finished / "demo.toml", tmp_path / "demo.toml")
    shutil.copytree(finished / "studies", tmp_path / "studies")
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("TUI_IRL_STUDIES", raising=False)
    return tmp_path


def status_of(argv: list[str]) -> int:
    """``main(argv)``'s exit status, also where the parser ends it."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def one_line_error(capsys, status: int) -> str:
    """The one line of stderr of a command that ended with ``status`` 2."""
    err = capsys.readouterr().err
    assert status == 2, err
    assert "Traceback" not in err and err.endswith("\n") and err.count("\n") == 1, err
    return err


# --- damaged progress files -----------------------------------------------------------------------
def _edit(change):
    def damage(text: str) -> str:
        data = json.loads(text)
        change(data)
        return json.dumps(data, indent=2)
    return damage


def _set(*path_and_value):
    *path, value = path_and_value

    def change(data):
        for key in path[:-1]:
            data = data[key]
        data[path[-1]] = value
    return _edit(change)


def _raw(field: str, token: str):
    """The first session's ``field`` set to the JSON text ``token`` (NaN, 1e400: no Python value writes them)."""
    def damage(text: str) -> str:
        return _set("sessions", 0, field, "RAW")(text).replace('"RAW"', token)
    return damage


def _delete(*path):
    def change(data):
        for key in path[:-1]:
            data = data[key]
        del data[path[-1]]
    return _edit(change)


DAMAGED = [
    # (case, damage of p1's progress.json text, what the message says)
    ("sessions not a list", _set("sessions", "x"), "sessions must be a list of at most 100,000 items, not 'x'"),
    ("a session without status", _delete("sessions", 0, "status"), "sessions[0].status is missing"),
    ("100,000 nested [", lambda text: "[" * 100_000, "not valid JSON (nested too deeply)"),
    ("seed NaN", _raw("seed", "NaN"), "sessions[0].seed must be null or a whole number from 0 to 2**63-1, not NaN"),
    ("seed 1e400", _raw("seed", "1e400"),
     "sessions[0].seed must be null or a whole number from 0 to 2**63-1, not Infinity"),
    ("position 1.0", _raw("position", "1.0"), "sessions[0].position must be a whole number from 0 to"),
    ("seed 2**64", _set("sessions", 0, "seed", 2**64), "sessions[0].seed must be null or a whole number"),
    ("an unknown status", _set("sessions", 1, "status", "paused"),
     "sessions[1].status must be one of todo, running, done, not 'paused'"),
    ("a session not an object", _set("sessions", [1]), "sessions[0] must be an object, not 1"),
    ("a list, not an object", lambda text: "[]", "not a tui-irl-study-participant file"),
    ("cut in half", lambda text: text[:len(text) // 2], "not valid JSON"),
    ("not UTF-8", lambda text: "\udcff" + text, "not valid JSON"),
    ("interrupted null", _set("sessions", 0, "interrupted", None), "sessions[0].interrupted must be a list"),
    ("an answer not a number", _set("sessions", 0, "answers", ["x"]),
     "sessions[0].answers[0] must be null or a whole number from 0 to 9, not 'x'"),
    ("an answer off its scale", _set("sessions", 0, "answers", [8]),
     "sessions[0].answers[0] must be null or on its question's scale 1-7, not 8"),
    ("too many answers", _set("sessions", 0, "answers", [1, 2]), "sessions[0].answers must hold 1 answers"),
    ("a log in another folder", _set("sessions", 0, "log", "../../p2/x.jsonl"),
     "sessions[0].log must be null or a file name (no folder)"),
    ("done without a log", _set("sessions", 0, "log", None),
     "sessions[0].log must be a file name while status is done, not null"),
    ("another participant", _set("participant", "p2"), "participant is 'p2', but the file is in the folder of 'p1'"),
    ("a participant id that is a path", _set("participant", "../x"), "participant must be a name of 1-64"),
    ("a huge scale", _set("questions", 0, "high", 10**12), "questions[0].high must be a whole number from 0 to 9"),
    ("index true", _set("index", True), "index must be a whole number from 0 to 1,000,000,000, not true"),
    ("position negative", _set("sessions", 1, "position", -1), "sessions[1].position must be a whole number"),
    ("version 2", _set("version", 2), "version must be 1, not 2"),
    ("order missing", _delete("order"), "order is missing"),
    ("finished a number", _set("finished", 5), "finished must be null or a time, not 5"),
]
COMMANDS = {
    "status": ["study", "status", "studies/demo"],
    "run": ["study", "run", "demo.toml", "--participant", "p1", "--headless", "--studies-dir", "studies",
            "--no-progress"],
    "report": ["study", "report", "studies/demo", "--format", "json"],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize(("case", "damage", "message"), DAMAGED, ids=[c for c, _, _ in DAMAGED])
def test_a_damaged_progress_file_is_one_line_naming_the_file_and_field(study, capsys, command, case, damage,
                                                                        message):
    progress = study / "studies" / "demo" / "p1" / "progress.json"
    progress.write_bytes(damage(progress.read_text()).encode("utf-8", "surrogateescape"))
    before = {p: p.read_bytes() for p in (study / "studies").rglob("*") if p.is_file()}
    err = one_line_error(capsys, main(COMMANDS[command]))
    assert err.startswith(f"tui-irl: error: {Path('studies/demo/p1/progress.json')}: "), err
    assert message in err, err
    after = {p: p.read_bytes() for p in (study / "studies").rglob("*") if p.is_file()}
    assert after == before  # nothing written, nothing lost


def test_a_folder_where_a_progress_file_belongs_is_one_line(study, capsys):
    progress = study / "studies" / "demo" / "p1" / "progress.json"
    progress.unlink()
    progress.mkdir()
    for command in COMMANDS.values():
        err = one_line_error(capsys, main(command))
        assert "progress.json: cannot read: it is a folder" in err


@pytest.mark.parametrize(("damage", "message"), [
    (_set("participants", "x"), "participants must be a list"),
    (_delete("name"), "name is missing"),
    (_set("participants", ["p1", "../p2"]), "participants[1] must be a name"),
    (lambda text: "[" * 100_000, "not valid JSON (nested too deeply)"),
])
def test_a_damaged_study_file_is_one_line_naming_the_field(study, capsys, damage, message):
    registry = study / "studies" / "demo" / "study.json"
    registry.write_text(damage(registry.read_text()))
    for command in COMMANDS.values():
        err = one_line_error(capsys, main(command))
        assert err.startswith(f"tui-irl: error: {Path('studies/demo/study.json')}: ") and message in err, err


def test_a_damaged_progress_file_in_a_process_is_one_line(study):
    """The same in a process of its own (the 100,000 nested [ with the interpreter's own stack)."""
    (study / "studies" / "demo" / "p1" / "progress.json").write_text("[" * 100_000)
    for command in COMMANDS.values():
        done = tui(*command, cwd=study)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert done.stderr.strip().splitlines() == [
            f"tui-irl: error: {Path('studies/demo/p1/progress.json')}: not valid JSON (nested too deeply)"]


# --- a condition's log cut short --------------------------------------------------------------------
def _log_of(study: Path, participant: str, condition: str) -> Path:
    data = json.loads((study / "studies" / "demo" / participant / "progress.json").read_text())
    entry = next(e for e in data["sessions"] if e["condition"] == condition)
    return study / "studies" / "demo" / participant / entry["log"]


@pytest.fixture(scope="module")
def finished30(tmp_path_factory) -> Path:
    """Two participants who finished a study of two conditions of 30 episodes each."""
    root = tmp_path_factory.mktemp("study30")
    proto = write_protocol(root, episodes=30)
    for i, pid in enumerate(["p1", "p2"]):
        assert main(["study", "run", str(proto), "--participant", pid, "--headless", "--seed", str(10 * i),
                     "--studies-dir", str(root / "studies"), "--no-progress"]) == 0
    _as_people(root / "studies")
    return root


@pytest.mark.parametrize("cut", ["at a line's end", "mid-line"])
def test_a_condition_log_cut_in_half_is_left_out_listed_as_interrupted_and_run_again(finished30, tmp_path,
                                                                                     monkeypatch, capsys, cut):
    shutil.copy(finished30 / "demo.toml", tmp_path / "demo.toml")
    shutil.copytree(finished30 / "studies", tmp_path / "studies")
    monkeypatch.chdir(tmp_path)
    log = _log_of(tmp_path, "p1", "a")
    lines = log.read_bytes().splitlines(keepends=True)
    half = b"".join(lines[:len(lines) // 2])
    log.write_bytes(half if cut == "at a line's end" else half + lines[len(lines) // 2][:40])
    reason = "cut short: its log " + ("has no end record" if cut == "at a line's end" else "ends in the middle of a line")
    assert cut_short(log) == reason

    assert main(["study", "report", "studies/demo", "--format", "json"]) == 0
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert report["complete"] == ["p2"] and report["per_condition"]["a"]["success_rate"]["n"] == 1
    assert report["interrupted"] == [{"participant": "p1", "condition": "a", "position": 1,
                                      "log": f"p1/{log.name}", "reason": reason}]
    assert f"{log.relative_to(tmp_path)}: {reason}; left out" in err and err.count("\n") == 1

    rows = study_status("studies/demo")
    assert [(r["participant"], r["conditions"], r["interrupted"], bool(r["finished"])) for r in rows] == [
        ("p1", {"a": "interrupted", "b": "done"}, 1, False), ("p2", {"b": "done", "a": "done"}, 0, True)]
    assert main(["study", "status", "studies/demo"]) == 0
    assert "1 of 2 finished" in capsys.readouterr().out

    cut_bytes = log.read_bytes()
    assert main(["study", "run", "demo.toml", "--participant", "p1", "--headless", "--seed", "0",
                 "--studies-dir", "studies", "--no-progress"]) == 0
    assert f"{log.name} was interrupted" in capsys.readouterr().err
    again = _log_of(tmp_path, "p1", "a")
    assert again != log and cut_short(again) is None and log.read_bytes() == cut_bytes  # kept as it was
    assert main(["study", "report", "studies/demo", "--format", "json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["complete"] == ["p1", "p2"] and report["interrupted"][0]["log"] == f"p1/{log.name}"


def test_a_log_with_fewer_episodes_than_its_header_asks_is_cut_short(finished, tmp_path):
    log = tmp_path / "a.jsonl"
    shutil.copy(_log_of(finished, "p1", "a"), log)
    assert cut_short(log) is None
    forge(log, lambda records: records[0]["config"].update(episodes=60))  # the chain computed afresh
    assert cut_short(log) == "cut short: its log holds 3 of 60 episodes"


def test_a_condition_log_that_is_a_fifo_is_not_waited_for(study):
    """status and run look at the end of each done condition's log: a FIFO there must not block them."""
    log = _log_of(study, "p1", "a")
    log.unlink()
    os.mkfifo(log)
    status = tui("study", "status", "studies/demo", cwd=study)  # before, the open of the FIFO waited for ever
    assert status.returncode == 0 and "2 of 2 finished" in status.stdout, status.stderr
    run = tui("study", "run", "demo.toml", "--participant", "p1", "--headless", "--studies-dir", "studies",
              cwd=study)
    assert run.returncode == 0 and "has finished study demo already" in run.stdout, run.stderr


# --- full disks -------------------------------------------------------------------------------------
def test_a_full_disk_at_the_start_of_a_run_names_the_lock_and_leaves_nothing(tmp_path):
    proto = write_protocol(tmp_path)
    with full_disk(tmp_path / "full") as folder:
        if folder is not None:
            done = tui("study", "run", str(proto), "--participant", "p1", "--headless", "--studies-dir", str(folder),
                       cwd=tmp_path)
            reason = "the disk is full"
        else:  # where mount is not permitted: a file size limit of 0 bytes
            folder = tmp_path / "full"
            done = tui("study", "run", str(proto), "--participant", "p1", "--headless", "--studies-dir", str(folder),
                       cwd=tmp_path, preexec=_limit_file_size)
            reason = "file size limit"
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert done.stderr.strip().splitlines() == [
            f"tui-irl: error: cannot write lock {folder / 'demo' / '.locks' / 'p1.lock'}: {reason}"
            + (" allows" if reason == "file size limit" else "")], done.stderr
        assert sorted(p.name for p in folder.iterdir()) in ([], ["filler"])  # no empty lock, no empty folders


def _long_first(tmp_path: Path) -> Path:
    return write_protocol(tmp_path, BASE.replace('preset = "fast"\nepisodes = {episodes}',
                                                 'preset = "paper-q"\nepisodes = 10000', 1).format(episodes=3))


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="the log's writes are told apart through /proc")
def test_a_log_that_cannot_be_written_mid_condition_sets_the_condition_aside(tmp_path, monkeypatch, capsys):
    """The disk fills under the condition's log (os.write fails as on a full disk; the progress file has room)."""
    proto = _long_first(tmp_path)
    real_write = os.write
    written = []

    studies = str(tmp_path / "studies")

    def full_under_logs(fd: int, data) -> int:  # the log's writes, not those of the JSON files' temporary files
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            target = ""
        if target.startswith(studies) and ".json." not in target:
            written.append(len(data))
            if len(written) > 20:  # the header and a few steps are on disk, then the disk is full
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", full_under_logs)
    status = main(["study", "run", str(proto), "--participant", "p1", "--headless", "--seed", "1",
                   "--studies-dir", str(tmp_path / "studies"), "--no-progress"])
    monkeypatch.setattr(os, "write", real_write)
    err = one_line_error(capsys, status)
    data = json.loads((tmp_path / "studies" / "demo" / "p1" / "progress.json").read_text())
    first = data["sessions"][0]
    [gone] = first["interrupted"]
    log = tmp_path / "studies" / "demo" / "p1" / gone["log"]
    assert err == (f"tui-irl: error: cannot write session log {log}: the disk is full; the session stopped; "
                   "the log is kept and set aside, and `study run` resumes at this condition\n")
    assert first["status"] == "todo" and first["log"] is None and gone["reason"] == "error"
    assert log.exists() and cut_short(log) is not None
    with Study(load_protocol(proto), tmp_path / "studies").participant("p1") as person:
        assert person.recovered == [] and person.next_item() == ("session", person.sessions[0])


def test_a_disk_that_fills_mid_condition_says_so_and_the_next_run_sets_the_condition_aside(tmp_path):
    """A real full disk: the progress file cannot be written either; the line says so, and the next run recovers."""
    proto = _long_first(tmp_path)
    with full_disk(tmp_path / "disk") as folder:
        if folder is None:
            pytest.skip("mount is not permitted here (the in-process case above covers the logic)")
        (folder / "filler").unlink()  # 64 KiB free: the first condition's log fills them
        done = tui("study", "run", str(proto), "--participant", "p1", "--headless", "--seed", "1",
                   "--studies-dir", str(folder), "--no-progress", cwd=tmp_path)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        progress = folder / "demo" / "p1" / "progress.json"
        [line] = done.stderr.strip().splitlines()
        assert line.startswith("tui-irl: error: cannot write session log ") and "the disk is full" in line
        assert line.endswith(f"; cannot write {progress}: the disk is full as well, so the next `study run` "
                             "sets the condition aside")
        data = json.loads(progress.read_text())  # the old version, whole
        assert data["sessions"][0]["status"] == "running"
        subprocess.run(["mount", "-o", "remount,size=4m", str(folder)], check=True)
        with Study(load_protocol(proto), folder).participant("p1") as person:
            assert person.recovered == [data["sessions"][0]["log"]]
            assert person.sessions[0]["status"] == "todo"


# --- folders that cannot be folders -----------------------------------------------------------------
LONG = "/tmp/" + "a" * 10_000


def _odd_folders(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "a-file").write_text("x")
    return {"10 KB": LONG, "/dev/full": "/dev/full", "/dev/zero": "/dev/zero", "a file": str(tmp_path / "a-file"),
            "under a file": str(tmp_path / "a-file" / "studies")}


ODD_REASONS = {"10 KB": "too long", "/dev/full": "not a folder", "/dev/zero": "not a folder",
               "a file": "not a folder", "under a file": "under a file, not a folder"}


@pytest.mark.parametrize("command", ["run", "status", "report", "serve"])
@pytest.mark.parametrize("odd", list(ODD_REASONS))
def test_a_studies_folder_that_cannot_be_one_is_one_line_naming_the_option(tmp_path, monkeypatch, capsys,
                                                                           command, odd):
    monkeypatch.delenv("TUI_IRL_STUDIES", raising=False)
    monkeypatch.setattr("tui_irl.web.study.serve_study", lambda args: pytest.fail("the study was served"))
    proto = write_protocol(tmp_path)
    path = _odd_folders(tmp_path)[odd]
    argv, option = {
        "run": (["run", str(proto), "--participant", "p1", "--headless", "--studies-dir", path], "--studies-dir"),
        "status": (["status", path], "STUDY_DIR"),
        "report": (["report", path], "STUDY_DIR"),
        "serve": (["serve", str(proto), "--studies-dir", path], "--studies-dir"),
    }[command]
    err = one_line_error(capsys, status_of(["study", *argv]))
    if odd == "10 KB":  # refused by the parser (any path option), or here
        assert option in err and path[:20] in err and "long" in err.lower(), err
    else:
        assert err == f"tui-irl: error: {option} {path}: {ODD_REASONS[odd]}\n"


def test_a_studies_folder_from_the_environment_is_named_so(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("TUI_IRL_STUDIES", "/dev/zero")
    err = one_line_error(capsys, main(["study", "run", str(write_protocol(tmp_path)), "--participant", "p1",
                                       "--headless"]))
    assert err == "tui-irl: error: $TUI_IRL_STUDIES /dev/zero: not a folder\n"


@pytest.mark.parametrize("path", [LONG, "/dev/full"], ids=["10 KB", "/dev/full"])
def test_an_odd_studies_folder_in_a_process_is_one_line(tmp_path, path):
    done = tui("study", "run", str(write_protocol(tmp_path)), "--participant", "p1", "--headless",
               "--studies-dir", path, cwd=tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr and len(done.stderr.splitlines()) == 1
    assert "--studies-dir" in done.stderr and path[:20] in done.stderr


def test_a_path_that_grows_too_long_inside_the_study_names_the_file(tmp_path, monkeypatch, capsys):
    """The folder itself is fine, the study's files under it are past the system's limit of a path."""
    monkeypatch.chdir(tmp_path)
    deep = "d/" * 2030  # 4,060 characters, 2,030 folders to make: the system takes it, until a log's name is added
    try:
        err = one_line_error(capsys, main(["study", "run", str(write_protocol(tmp_path)), "--participant", "p1",
                                           "--headless", "--studies-dir", deep]))
        assert err.startswith("tui-irl: error: cannot create session log d/d/d/") and "File name too long" in err
        data = json.loads(Path(deep, "demo", "p1", "progress.json").read_text())
        assert [e["status"] for e in data["sessions"]] == ["todo", "todo"]  # nothing recorded as running
    finally:  # shutil.rmtree (and so pytest's clean-up) recurses once per folder: remove them one by one
        shutil.rmtree(Path(deep, "demo"), ignore_errors=True)
        for depth in range(2030, 0, -1):
            with contextlib.suppress(FileNotFoundError):
                os.rmdir("d/" * depth)
