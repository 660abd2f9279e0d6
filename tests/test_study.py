"""Studies: protocol validation, counterbalancing, participants, resume after a kill, status."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from tui_irl.cli.main import main
from tui_irl.session import read_log, verify
from tui_irl.session.study import (
    ProtocolError,
    Study,
    StudyError,
    balanced_latin_square,
    condition_order,
    load_protocol,
    study_status,
)

from conftest import BASE, write_protocol


def cli(*args: str, cwd: Path, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("TUI_IRL_SESSIONS", "TUI_IRL_STUDIES")}
    env["COLUMNS"] = "160"
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout, **kw)


def progress(tmp_path: Path, participant: str, study: str = "demo") -> dict:
    return json.loads((tmp_path / "studies" / study / participant / "progress.json").read_text())


# --- protocol validation ------------------------------------------------------------------------
VALID = BASE.format(episodes=3)
BAD = [
    # (what is changed, the line named, a part of the message)
    (VALID.replace('order = "latin"', 'order = "zigzag"'), 3, "study.order must be one of fixed, latin, random"),
    (VALID.replace('name = "demo"', 'name = "my study"'), 2, "study.name must be a name of 1-64 letters"),
    (VALID.replace('instructions = "Teach the robot."', 'instructions = "missing.md"'), 4, "cannot be read"),
    (VALID.replace('instructions = "Teach the robot."', ""), 1, "study.instructions is missing (the instructions"),
    (VALID.replace('preset = "fast"\nalgo', 'preset = "quick"\nalgo'), 14, "unknown preset 'quick'"),
    (VALID.replace("episodes = 3\nmax_steps = 20\n\n[[questions]]", "episodes = 0\nmax_steps = 20\n\n[[questions]]"),
     16, "episodes must be at least 1"),
    (VALID.replace('algo = "sarsa"', 'algo = "dqn"'), 15, "algorithm must be one of"),
    (VALID.replace('algo = "sarsa"', 'algo = "sarsa"\nteacher = "wizard"'), 16, "unknown teacher 'wizard'"),
    (VALID.replace('algo = "sarsa"', 'algo = "sarsa"\ngoal = "x,y"'), 16, "goal must look like ROW,COL"),
    (VALID.replace('algo = "sarsa"', 'algo = "sarsa"\ncolour = "red"'), 16, "conditions[1] has an unknown key 'colour' (allowed: name, preset, algo,"),
    (VALID.replace('name = "b"', 'name = "a"'), 13, "condition name 'a' is used twice"),
    (VALID.replace('name = "b"', 'name = "practice"'), 13,
     "conditions[1].name must be a name of 1-64 letters, digits, '.', '_' or '-' other than 'practice'"),
    (VALID.replace("scale = [1, 7]", "scale = [1, 12]"), 21, "questions[0].scale must be [LOW, HIGH], whole numbers with 0 <= LOW < HIGH <= 9, "
     "not [1, 12]"),
    (VALID.replace('text = "How well?"', 'text = ""'), 20, "questions[0].text must be a text that is not blank, not ''"),
    (VALID.replace("scale = [1, 7]", "scale = [1, 7]\nlabels = [\"low\"]"), 22, "questions[0].labels must be two texts [LOW, HIGH], not ['low']"),
    (VALID.replace('episodes = 3\nmax_steps = 20\n\n[[conditions]]', 'episodes = 3\nmax_steps = 20 20\n\n[[conditions]]'),
     10, "not valid TOML"),
    (VALID + "\n[extras]\nx = 1\n", 23, "the file has an unknown key 'extras' (allowed: study, conditions, questions)"),
    (VALID.split("[[conditions]]")[0], 1, "conditions is missing (at least one [[conditions]] table)"),
    (VALID.replace("[study]\n", "[study]\nmood = 1\n"), 2, "study has an unknown key 'mood' (allowed: name, order, instructions, consent, "
     "practice, completion)"),
]


@pytest.mark.parametrize(("text", "line", "message"), BAD)
def test_a_bad_protocol_names_file_line_and_what_is_wrong(tmp_path, text, line, message):
    path = write_protocol(tmp_path, text)
    with pytest.raises(ProtocolError) as err:
        load_protocol(path)
    assert str(err.value).startswith(f"{path}:{line}: "), str(err.value)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_a_bad_protocol_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    path = write_protocol(tmp_path, VALID.replace('order = "latin"', 'order = "zigzag"'))
    done = cli("study", "run", str(path), "--participant", "p1", "--headless", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"tui-irl: error: {path}:3: study.order must be one of fixed, latin, random, "
                                                "not 'zigzag'"]
    assert not (tmp_path / "studies").exists()


def test_a_valid_protocol_gives_each_condition_its_configuration_and_files_relative_to_it(tmp_path):
    (tmp_path / "text.md").write_text("Read me.\n")
    text = VALID.replace('"Teach the robot."', '"text.md"').replace(
        'algo = "sarsa"', 'algo = "sarsa"\nhazards = [[1, 2], "3,2"]\ngoal = [2, 2]\nmode = "veto"')
    p = load_protocol(write_protocol(tmp_path, text))
    assert p.instructions == "Read me." and p.condition_names == ("a", "b")
    b = p.condition("b").config(5)
    assert (b.algo, b.mode, b.seed, b.name, b.episodes, b.alpha) == ("sarsa", "veto", 5, "b", 3, 0.5)
    assert b.layout.hazards == ((1, 2), (3, 2))
    before = p.sha256
    (tmp_path / "text.md").write_text("Read me twice.\n")
    assert load_protocol(tmp_path / "demo.toml").sha256 != before  # the hash covers named files


def test_the_example_protocol_is_valid():
    p = load_protocol(Path(__file__).resolve().parent.parent / "examples" / "q-vs-sarsa.toml")
    assert p.condition_names == ("iq", "isarsa") and p.consent and p.practice is not None and len(p.questions) == 2


# --- counterbalancing ---------------------------------------------------------------------------
@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 6, 7])
def test_the_balanced_latin_square_balances_positions_and_carry_over(k):
    rows = balanced_latin_square(k)
    assert len(rows) == (2 * k if k % 2 else k)
    reps = len(rows) // k
    for row in rows:
        assert sorted(row) == list(range(k))
    for pos in range(k):  # every condition at every position equally often
        assert Counter(r[pos] for r in rows) == {c: reps for c in range(k)}
    follows = Counter((r[i], r[i + 1]) for r in rows for i in range(k - 1))
    assert all(follows[(a, b)] == reps for a in range(k) for b in range(k) if a != b)  # carry-over
    for start in range(0, len(rows), k):  # each condition first once in every k participants
        assert sorted(r[0] for r in rows[start:start + k]) == list(range(k))


@pytest.mark.parametrize("k", [2, 3, 4])
def test_latin_orders_put_each_condition_first_equally_often_every_k_participants(tmp_path, k):
    text = "[study]\nname = \"s\"\norder = \"latin\"\ninstructions = \"x\"\n" + "".join(
        f"[[conditions]]\nname = \"c{i}\"\n" for i in range(k))
    p = load_protocol(write_protocol(tmp_path, text))
    orders = [condition_order(p, f"p{i}", i) for i in range(4 * k)]
    for start in range(0, 4 * k, k):
        assert Counter(o[0] for o in orders[start:start + k]) == {f"c{i}": 1 for i in range(k)}


def test_random_orders_are_seeded_by_the_participant_id_and_fixed_is_as_written(tmp_path):
    p = load_protocol(write_protocol(tmp_path, VALID.replace('"latin"', '"random"') + '[[conditions]]\nname = "c"\n'))
    assert condition_order(p, "p1", 0) == condition_order(p, "p1", 9)
    assert len({tuple(condition_order(p, f"p{i}", 0)) for i in range(30)}) > 1
    f = load_protocol(write_protocol(tmp_path, VALID.replace('"latin"', '"fixed"'), name="f.toml"))
    assert condition_order(f, "anyone", 3) == ["a", "b"]


def test_arrival_order_assigns_latin_rows_and_is_recorded(tmp_path):
    proto = write_protocol(tmp_path)
    for i, pid in enumerate(["zed", "amy", "bob", "cat"]):
        assert main(["study", "run", str(proto), "--participant", pid, "--headless", "--seed", str(i),
                     "--studies-dir", str(tmp_path / "studies"), "--no-progress"]) == 0
    registry = json.loads((tmp_path / "studies" / "demo" / "study.json").read_text())
    assert registry["participants"] == ["zed", "amy", "bob", "cat"]
    orders = [progress(tmp_path, p)["order"] for p in registry["participants"]]
    assert orders == [["a", "b"], ["b", "a"], ["a", "b"], ["b", "a"]]
    assert [progress(tmp_path, p)["index"] for p in registry["participants"]] == [0, 1, 2, 3]


# --- running participants -----------------------------------------------------------------------
def test_a_headless_participant_runs_every_condition_with_the_study_in_each_header(tmp_path):
    proto = write_protocol(tmp_path, VALID.replace("[[conditions]]", "[study.practice]\nepisodes = 1\n\n[[conditions]]", 1))
    done = cli("study", "run", str(proto), "--participant", "sim01", "--headless", "--teacher", "noisy:0.2",
               "--seed", "4", "--studies-dir", "studies", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "participant sim01 finished study demo" in done.stdout
    data = progress(tmp_path, "sim01")
    assert data["simulated"] is True and data["finished"] and data["order"] == ["a", "b"]
    assert [(e["condition"], e["position"], e["seed"]) for e in data["sessions"]] == [
        ("practice", 0, 4), ("a", 1, 5), ("b", 2, 6)]
    sha = load_protocol(proto).sha256
    for e in data["sessions"]:
        log = read_log(tmp_path / "studies" / "demo" / "sim01" / e["log"])
        assert log.study == {"name": "demo", "participant": "sim01", "condition": e["condition"],
                             "position": e["position"], "protocol_sha256": sha}
        assert log.config.teacher == "noisy:0.2" and log.config.seed == e["seed"]
        assert verify(log).ok
        assert e["answers"] == ([] if e["condition"] == "practice" else [None])  # left empty
    again = cli("study", "run", str(proto), "--participant", "sim01", "--headless", "--studies-dir", "studies",
                cwd=tmp_path)
    assert again.returncode == 0 and "has finished study demo already" in again.stdout
    assert len(list((tmp_path / "studies" / "demo" / "sim01").glob("*.jsonl"))) == 3  # no new logs


def test_the_studies_folder_comes_from_the_environment(tmp_path):
    proto = write_protocol(tmp_path)
    env = {**os.environ, "TUI_IRL_STUDIES": str(tmp_path / "elsewhere")}
    done = subprocess.run([sys.executable, "-m", "tui_irl", "study", "run", str(proto), "--participant", "p",
                           "--headless", "--no-progress"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "elsewhere" / "demo" / "p" / "progress.json").exists()


def test_a_changed_protocol_is_refused_unless_forced(tmp_path):
    proto = write_protocol(tmp_path)
    args = ["study", "run", str(proto), "--headless", "--studies-dir", "studies", "--no-progress"]
    assert cli(*args, "--participant", "p1", cwd=tmp_path).returncode == 0
    proto.write_text(BASE.format(episodes=4))
    refused = cli(*args, "--participant", "p2", cwd=tmp_path)
    assert refused.returncode == 2 and "has changed since participants started" in refused.stderr
    assert "--force" in refused.stderr and len(refused.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "studies" / "demo" / "p2").exists()
    forced = cli(*args, "--participant", "p2", "--force", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    registry = json.loads((tmp_path / "studies" / "demo" / "study.json").read_text())
    assert registry["protocol_sha256"] == load_protocol(proto).sha256 and len(registry["history"]) == 1


def test_bad_participant_ids_and_teachers_are_one_line_errors(tmp_path):
    proto = write_protocol(tmp_path)
    for extra, message in ((["--participant", "../x", "--headless"], "participant id must be"),
                           (["--participant", "p", "--headless", "--teacher", "model:nowhere/"], "no session logs"),
                           (["--participant", "p", "--teacher", "oracle"], "--teacher needs --headless"),
                           (["--participant", "p"], "needs a terminal")):
        done = cli("study", "run", str(proto), *extra, "--studies-dir", "studies", cwd=tmp_path)
        assert done.returncode == 2 and message in done.stderr and len(done.stderr.strip().splitlines()) == 1, extra


# --- nothing lost -------------------------------------------------------------------------------
def _wait_running(tmp_path: Path, participant: str, limit: float = 60.0) -> dict:
    """Wait until the participant's first condition is being written, with some steps on disk."""
    file = tmp_path / "studies" / "demo" / participant / "progress.json"
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            data = json.loads(file.read_text())
        except (OSError, ValueError):
            data = None
        if data:
            entry = next((e for e in data["sessions"] if e["status"] == "running"), None)
            if entry is not None:
                log = file.parent / entry["log"]
                if log.exists() and log.read_bytes().count(b"\n") > 20:
                    return entry
        time.sleep(0.02)
    raise AssertionError("the participant did not start a condition in time")


def _settled(path: Path, quiet: float = 0.5, limit: float = 30.0) -> bytes:
    """The file's bytes once it has not changed for ``quiet`` seconds."""
    data, since, deadline = path.read_bytes(), time.monotonic(), time.monotonic() + limit
    while time.monotonic() - since < quiet and time.monotonic() < deadline:
        time.sleep(0.05)
        now = path.read_bytes()
        if now != data:
            data, since = now, time.monotonic()
    return data


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGHUP, signal.SIGTERM])
def test_a_participant_killed_mid_condition_resumes_there_and_the_cut_log_is_set_aside(tmp_path, sig):
    """SIGKILL leaves the condition running; a stop signal ends it as train --headless ends: 130, one line."""
    long_first = BASE.replace('preset = "fast"\nepisodes = {episodes}', 'preset = "paper-q"\nepisodes = 10000',
                              1).format(episodes=3)
    proto = write_protocol(tmp_path, long_first)  # the first condition (a) takes a while
    args = ["-m", "tui_irl", "study", "run", str(proto), "--participant", "p1", "--headless", "--seed", "1",
            "--studies-dir", "studies", "--no-progress"]
    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_STUDIES"}
    proc = subprocess.Popen([sys.executable, *args], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        entry = _wait_running(tmp_path, "p1")
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == (-signal.SIGKILL if sig == signal.SIGKILL else 130)
    if sig != signal.SIGKILL:
        assert stderr.strip().splitlines() == ["interrupted in condition 1 of 2; the log is kept and set aside, "
                                               "and `study run` resumes here"]
    cut = tmp_path / "studies" / "demo" / "p1" / entry["log"]
    cut_bytes = _settled(cut)  # the log writer process writes what it had received, then ends
    log = read_log(cut)  # valid up to its last complete step
    assert len(log.steps) > 0 and len(log.episodes) < 10000
    if sig != signal.SIGKILL:
        assert log.end["reason"] == "interrupted"
        assert progress(tmp_path, "p1")["sessions"][0]["interrupted"][0]["reason"] == "interrupted"
    status = cli("study", "status", "studies/demo", cwd=tmp_path)
    assert status.returncode == 0 and "interrupted" in status.stdout

    resumed = cli("study", "run", str(proto), "--participant", "p1", "--headless", "--seed", "1",
                  "--studies-dir", "studies", "--no-progress", cwd=tmp_path, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    if sig == signal.SIGKILL:  # found running by the next run, which says so
        assert f"{entry['log']} was interrupted" in resumed.stderr
    data = progress(tmp_path, "p1")
    first = data["sessions"][0]
    assert first["status"] == "done" and first["log"] != entry["log"]
    assert [g["log"] for g in first["interrupted"]] == [entry["log"]]
    assert cut.read_bytes() == cut_bytes  # kept as it was
    assert data["finished"] and all(e["status"] == "done" for e in data["sessions"])
    report = json.loads(cli("study", "report", "studies/demo", "--format", "json", cwd=tmp_path).stdout)
    assert report["interrupted"] == [{"participant": "p1", "condition": first["condition"], "position": 1,
                                      "log": f"p1/{entry['log']}", "reason": first["interrupted"][0]["reason"]}]
    assert report["per_condition"]["a"]["success_rate"]["n"] == 1  # the cut log is not analysed


def started(tmp_path: Path, log: str):
    """A study with participant p1 whose first condition is being written to ``log``."""
    proto = write_protocol(tmp_path)
    study = Study(load_protocol(proto), tmp_path / "studies")
    with study.participant("p1") as person:
        person.begin()
        kind, entry = person.next_item()
        person.running(entry, person.folder / log)
    return proto, study, person, entry


def test_status_tells_done_interrupted_and_to_do(tmp_path):
    proto, study, _, _ = started(tmp_path, "x.jsonl")
    with study.participant("p1") as person:  # found running: set aside
        assert person.recovered == ["x.jsonl"]
    assert main(["study", "run", str(proto), "--participant", "p2", "--headless", "--studies-dir",
                 str(tmp_path / "studies"), "--no-progress"]) == 0
    rows = study_status(tmp_path / "studies" / "demo")
    assert [(r["participant"], r["conditions"], r["interrupted"], bool(r["finished"])) for r in rows] == [
        ("p1", {"a": "interrupted", "b": "to do"}, 1, False),
        ("p2", {"b": "done", "a": "done"}, 0, True)]
    done = cli("study", "status", "studies/demo", cwd=tmp_path)
    assert done.returncode == 0 and "1 of 2 finished" in done.stdout
    missing = cli("study", "status", "studies/nothing", cwd=tmp_path)
    assert missing.returncode == 2 and "no such study folder" in missing.stderr


def test_a_questionnaire_left_half_way_is_asked_again_and_answers_are_checked(tmp_path):
    proto, study, person, entry = started(tmp_path, "a.jsonl")
    person.complete(entry, 3)
    assert person.next_item() == ("questions", entry)
    with study.participant("p1") as person:  # the questionnaire was not answered: asked again
        kind, entry = person.next_item()
        assert kind == "questions" and entry["status"] == "done"
        with pytest.raises(StudyError, match="not on its scale 1-7"):
            person.answer(entry, [8])
        with pytest.raises(StudyError, match="1 answers expected, not 2"):
            person.answer(entry, [1, 2])
        person.answer(entry, [None])  # skipped
        assert person.next_item()[0] == "session"
    assert [p.name for p in (tmp_path / "studies" / "demo" / "p1").iterdir()] == ["progress.json"]  # no temporaries


def test_a_forced_protocol_without_a_participants_condition_is_a_one_line_error(tmp_path):
    proto = write_protocol(tmp_path)
    study = Study(load_protocol(proto), tmp_path / "studies")
    with study.participant("p1") as person:
        person.begin()
    proto.write_text(BASE.format(episodes=3).replace('name = "b"', 'name = "c"'))
    done = cli("study", "run", str(proto), "--participant", "p1", "--headless", "--force", "--studies-dir", "studies",
               cwd=tmp_path)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "participant p1's condition 'b' is not in" in done.stderr


def test_participants_arriving_at_once_get_distinct_indices(tmp_path):
    proto = write_protocol(tmp_path)
    procs = [subprocess.Popen([sys.executable, "-m", "tui_irl", "study", "run", str(proto), "--participant", f"q{i}",
                               "--headless", "--studies-dir", "studies", "--no-progress"], cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for i in range(4)]
    errors = [p.communicate(timeout=120)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0, 0], errors
    registry = json.loads((tmp_path / "studies" / "demo" / "study.json").read_text())
    assert sorted(registry["participants"]) == ["q0", "q1", "q2", "q3"]
    assert sorted(progress(tmp_path, p)["index"] for p in registry["participants"]) == [0, 1, 2, 3]
    assert [progress(tmp_path, p)["index"] for p in registry["participants"]] == [0, 1, 2, 3]


HOSTILE = "[red]x\x1b[2J"
"""Markup and a control sequence (clear the screen), as a name or a text may hold them."""


def test_study_output_shows_names_and_texts_as_text(tmp_path):
    """run --headless, status and report (table and md) show markup literally and escape controls."""
    text = BASE.format(episodes=2).replace('text = "How well?"', 'text = "How well? [red]x\\u001b[2J"')
    proto = write_protocol(tmp_path, text)
    studies = tmp_path / HOSTILE  # the studies folder's name reaches every path printed
    done = cli("study", "run", str(proto), "--participant", "p1", "--headless", "--seed", "1", "--no-progress",
               "--studies-dir", str(studies), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    folder = studies / "demo"
    edited = tmp_path / "edited" / HOSTILE  # a study folder so named, whose progress file names a condition so
    shutil.copytree(folder, edited)
    data = json.loads((edited / "p1" / "progress.json").read_text())
    data["sessions"][0]["condition"] = HOSTILE
    (edited / "p1" / "progress.json").write_text(json.dumps(data))
    empty = tmp_path / "empty" / HOSTILE  # a study with no participants yet
    empty.mkdir(parents=True)
    shutil.copy(folder / "study.json", empty / "study.json")
    outputs = {
        "run": done.stdout,
        "status of an edited folder": cli("study", "status", str(edited), cwd=tmp_path).stdout,
        "status of an empty folder": cli("study", "status", str(empty), cwd=tmp_path).stdout,
        "report": cli("study", "report", str(folder), cwd=tmp_path).stdout,
        "report --format md": cli("study", "report", str(folder), "--format", "md", cwd=tmp_path).stdout,
    }
    for what, out in outputs.items():
        assert "\x1b" not in out, what
        assert "[red]x\\x1b[2J" in out, (what, out)
    assert outputs["status of an edited folder"].count("[red]x\\x1b[2J") == 2  # the title and the condition
    assert "How well? [red]x\\x1b[2J" in outputs["report"] and "How well? [red]x\\x1b[2J" in outputs["report --format md"]
