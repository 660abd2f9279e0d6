"""Output for people at 80 columns and ``--format json`` for scripts: study status, sessions, replay --verify,
train --headless and replay --headless.

Every command runs as a real process with ``COLUMNS=80`` and its output piped, as over SSH into a script.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tui_irl.cli.main import main
from tui_irl.session.study import Study, load_protocol

from conftest import forge, run_logged

ENV = {k: v for k, v in os.environ.items() if k not in ("TUI_IRL_SESSIONS", "TUI_IRL_STUDIES")}
HOSTILE = "[red]é\x1b[2J\u202e"
"""Markup, a letter past ASCII, a control sequence and a bidirectional override, as a file name may hold them."""


def cli(*args: str, cwd: Path, columns: int = 80, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd,
                          env={**ENV, "COLUMNS": str(columns), **(env_extra or {})}, capture_output=True, text=True,
                          timeout=120)


def wide(text: str) -> list[str]:
    return [line for line in text.splitlines() if len(line) > 80]


# --- study status -------------------------------------------------------------------------------
CONDITIONS = ("critique-with-replace-mode", "reward-shaping-by-a-person", "advice-under-a-budget-of-50")
LONG_ID = "participant-" + "x" * 50 + "-1"  # 64 characters, the longest an id may be


def protocol(conditions: tuple[str, ...]) -> str:
    text = '[study]\nname = "demo"\norder = "latin"\ninstructions = "Teach the robot."\n'
    for name in conditions:
        text += f'\n[[conditions]]\nname = "{name}"\npreset = "fast"\nepisodes = 1\nmax_steps = 10\n'
    return text + '\n[[questions]]\ntext = "How well?"\nscale = [1, 7]\n'


def make_study(folder: Path, conditions: tuple[str, ...]) -> Path:
    """A study: two simulated participants who finished (one with the longest id), and a person whose first
    condition was interrupted."""
    proto = folder / "demo.toml"
    proto.write_text(protocol(conditions))
    for person in ("p1", LONG_ID):
        assert main(["study", "run", str(proto), "--participant", person, "--headless", "--seed", "1",
                     "--studies-dir", str(folder / "studies"), "--no-progress"]) == 0
    study = Study(load_protocol(proto), folder / "studies")
    with study.participant("p3") as person:
        person.begin()
        _, entry = person.next_item()
        person.running(entry, person.folder / "cut.jsonl")
    with study.participant("p3") as person:  # found running: set aside as interrupted
        assert person.recovered == ["cut.jsonl"]
    return folder / "studies" / "demo"


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory) -> Path:
    return make_study(tmp_path_factory.mktemp("status"), CONDITIONS)


def table_rows(text: str) -> list[dict[str, str]]:
    """The rows of a table rich drew without borders: each column cut at its header's start, a cell that
    wrapped onto the next lines (blank under ``#``) joined back together."""
    lines = text.splitlines()
    at = next(i for i, line in enumerate(lines) if line.split()[:2] == ["#", "participant"])
    header = lines[at]
    starts = [m.start() for m in re.finditer(r"\S+", header)]
    names = header.split()
    rows: list[dict[str, str]] = []
    for line in lines[at + 2:]:
        if not line.strip():
            break
        cells = [line[a:b].strip() for a, b in zip(starts, [*starts[1:], len(line) + 1], strict=True)]
        if cells[0]:
            rows.append(dict(zip(names, cells, strict=True)))
        else:
            for name, cell in zip(names, cells, strict=True):
                rows[-1][name] += cell
    return rows


SHORT = {"intr": "interrupted", "run": "running", "quest": "questionnaire"}


def test_status_at_80_columns_letters_the_conditions_with_a_key_and_wraps_a_long_id(study_folder):
    done = cli("study", "status", str(study_folder), cwd=study_folder)
    assert done.returncode == 0, done.stderr
    assert wide(done.stdout) == [], done.stdout
    key = re.search(r"Conditions: (.*?)\. ", re.sub(r"\s+", " ", done.stdout))  # it may wrap, between names
    letters = dict(part.split(" = ") for part in key[1].split(", "))  # every condition's whole name, once
    assert sorted(letters.values()) == sorted(CONDITIONS)
    assert "intr = interrupted" in done.stdout and "sim = simulated" in done.stdout
    rows = table_rows(done.stdout)
    assert [r["participant"] for r in rows] == ["p1", LONG_ID, "p3"]  # the long id wrapped, whole
    doc = json.loads(cli("study", "status", str(study_folder), "--format", "json", cwd=study_folder).stdout)
    assert [p["participant"] for p in doc["participants"]] == ["p1", LONG_ID, "p3"]
    for row, p in zip(rows, doc["participants"], strict=True):  # the table and the document say the same
        assert int(row["#"]) == p["index"] + 1
        assert row["kind"] == ("sim" if p["simulated"] else "person")
        assert [letters[x] for x in row["order"].split()] == p["order"]
        assert {letters[x]: SHORT.get(row[x], row[x]) for x in letters} == p["conditions"]
        assert int(row["intr"]) == p["interrupted"]
        assert row["state"] == p["state"]
    assert [p["state"] for p in doc["participants"]] == ["finished", "finished", "unfinished"]
    assert doc["participants"][2]["interrupted"] == 1 and "interrupted" in doc["participants"][2]["conditions"].values()
    assert (doc["study"], doc["conditions"], doc["finished"], doc["people"], doc["simulated"]) == (
        "demo", [c for c in doc["participants"][0]["order"]], 2, 1, 2)
    assert f"{doc['finished']} of 3 finished; 1 person, 2 simulated" in done.stdout


def test_status_on_a_wide_terminal_keeps_the_full_names(study_folder):
    done = cli("study", "status", str(study_folder), cwd=study_folder, columns=400)
    assert done.returncode == 0 and "Conditions:" not in done.stdout
    rows = table_rows(done.stdout)
    assert [r["participant"] for r in rows] == ["p1", LONG_ID, "p3"]
    assert all(name in rows[0] for name in CONDITIONS) and rows[2]["interrupted"] == "1"


def test_status_of_many_conditions_at_80_columns_lists_each_on_its_own_line(tmp_path):
    conditions = tuple(f"condition-number-{i}-of-a-long-protocol" for i in range(8))
    folder = make_study(tmp_path, conditions)
    done = cli("study", "status", str(folder), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert wide(done.stdout) == [], done.stdout
    lines = done.stdout.splitlines()
    doc = json.loads(cli("study", "status", str(folder), "--format", "json", cwd=tmp_path).stdout)
    for p in doc["participants"]:
        head = next(i for i, line in enumerate(lines) if line.startswith(f"{p['index'] + 1}. "))
        said = " ".join(lines[head:head + 2])  # the long id's line wraps after it
        kind = "simulated" if p["simulated"] else "person"
        assert f"{p['index'] + 1}. {p['participant']} ({kind}): {p['state']}, {p['interrupted']} interrupted" in said
        listed = [line for line in lines[head + 1:] if line.startswith("   ")][:len(conditions)]
        assert listed == [f"   {i}. {name}: {p['conditions'][name]}" for i, name in enumerate(p["order"], start=1)]


def test_status_json_of_a_study_without_participants_and_of_a_missing_folder(tmp_path, study_folder):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "study.json").write_bytes((study_folder / "study.json").read_bytes())
    done = cli("study", "status", str(empty), "--format", "json", cwd=tmp_path)
    assert done.returncode == 0 and json.loads(done.stdout)["participants"] == []
    missing = cli("study", "status", str(tmp_path / "nothing"), "--format", "json", cwd=tmp_path)
    assert (missing.returncode, missing.stdout) == (2, "")
    assert missing.stderr.count("\n") == 1 and "no such study folder" in missing.stderr


# --- sessions -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sessions_folder(tmp_path_factory) -> Path:
    """Three logs: a plain name, a 200-character one and a hostile one."""
    from tui_irl.session.config import SessionConfig

    folder = tmp_path_factory.mktemp("logs") / "sessions"
    for seed, name in ((1, None), (2, "a" * 200), (3, HOSTILE)):
        path = run_logged(SessionConfig(episodes=3 + seed, seed=seed, teacher="oracle"), folder)
        if name is not None:
            path.rename(folder / f"{path.stem}-{name}.jsonl")
    return folder


def test_sessions_piped_is_one_line_per_log_however_long_its_name(sessions_folder):
    done = cli("sessions", "--sessions-dir", str(sessions_folder), cwd=sessions_folder)
    assert done.returncode == 0, done.stderr
    assert "\x1b" not in done.stdout and "\u202e" not in done.stdout
    lines = [line.split() for line in done.stdout.splitlines() if re.match(r"\s*\d{8}T\d{6}Z-", line)]
    doc = json.loads(cli("sessions", "--sessions-dir", str(sessions_folder), "--format", "json",
                         cwd=sessions_folder).stdout)
    assert len(lines) == len(doc["sessions"]) == 3, done.stdout
    shown = {HOSTILE: "[red]é\\x1b[2J\\u202e"}
    for words, s in zip(lines, doc["sessions"], strict=True):  # one line each, the same values as the document
        name = s["log"].replace(HOSTILE, shown[HOSTILE])
        assert words == [name, s["algo"], s["mode"], s["teacher"], str(s["episodes"]),
                         f"{100 * s['success_rate']:.0f}%", s["end"]]
        assert Path(s["file"]) == sessions_folder / f"{s['log']}.jsonl" and Path(s["file"]).is_file()
    assert any(s["log"].endswith("a" * 200) for s in doc["sessions"])
    assert any(s["log"].endswith(HOSTILE) for s in doc["sessions"])  # the name as data, read back whole
    assert doc["folder"] == str(sessions_folder) and doc["broken"] == []
    ascii_out = cli("sessions", "--sessions-dir", str(sessions_folder), "--format", "json", cwd=sessions_folder,
                    env_extra={"PYTHONIOENCODING": "ascii"})
    assert json.loads(ascii_out.stdout) == doc  # an output that cannot hold é: escaped, not lost


def test_sessions_json_names_a_broken_log_and_exits_2_as_the_table_does(sessions_folder, tmp_path):
    folder = tmp_path / "sessions"
    folder.mkdir()
    good = sorted(sessions_folder.glob("*.jsonl"))[0]
    (folder / good.name).write_bytes(good.read_bytes())
    (folder / "zz-broken.jsonl").write_text(good.read_text().splitlines()[0] + '\n{"type":"step"}\n')
    table = cli("sessions", "--sessions-dir", str(folder), cwd=tmp_path)
    done = cli("sessions", "--sessions-dir", str(folder), "--format", "json", cwd=tmp_path)
    assert table.returncode == done.returncode == 2 and done.stderr == table.stderr
    doc = json.loads(done.stdout)
    assert [s["log"] for s in doc["sessions"]] == [good.stem]
    assert doc["broken"] == [str(folder / "zz-broken.jsonl")]


# --- replay --verify, replay --headless, train --headless ----------------------------------------
def test_replay_verify_json_says_what_the_text_says(sessions_folder, tmp_path):
    path = sorted(sessions_folder.glob("*.jsonl"))[0]
    text = cli("replay", "--verify", str(path), cwd=tmp_path)
    done = cli("replay", "--verify", str(path), "--format", "json", cwd=tmp_path)
    assert text.returncode == done.returncode == 0
    doc = json.loads(done.stdout)
    said = re.fullmatch(r"(.*): identical — (\d+) steps, (\d+) episode summaries and (\d+) undos replayed bit for "
                        r"bit; (.*)\n", text.stdout)
    assert (doc["log"], doc["identical"], doc["steps"], doc["episodes"], doc["undos"], doc["notes"]) == (
        said[1], True, int(said[2]), int(said[3]), int(said[4]), [said[5]])
    assert doc["line"] is None and doc["difference"] is None
    forged = tmp_path / "forged.jsonl"
    forged.write_bytes(path.read_bytes())
    forge(forged, lambda records: records[3].update(reward=records[3]["reward"] + 1))
    text = cli("replay", "--verify", str(forged), cwd=tmp_path)
    done = cli("replay", "--verify", str(forged), "--format", "json", cwd=tmp_path)
    assert text.returncode == done.returncode == 1
    doc = json.loads(done.stdout)
    assert doc["identical"] is False and doc["line"] == 4
    assert text.stdout.startswith(f"{forged}:4: differs at {doc['difference']}")


LABELS = {"avg_total_reward": ("Average total reward per episode", lambda v: f"{v:.2f}"),
          "success_rate": ("Success rate", lambda v: f"{100 * v:.1f} %"),
          "avg_steps": ("Average steps per episode", lambda v: f"{v:.2f}"),
          "exploration_rate": ("Exploration rate", lambda v: f"{100 * v:.1f} %")}
"""The summary table's Table 2 rows: the label and how the value is written."""


def summary_cells(text: str) -> dict[str, str]:
    """Label and value of each row of the summary table (rich's box: ``│ label │ value │``)."""
    cells = {}
    for line in text.splitlines():
        parts = [p.strip() for p in line.split("│")]
        if len(parts) == 4:
            cells[parts[1]] = parts[2]
    return cells


def test_train_headless_json_holds_the_summarys_metrics_under_the_csv_names(tmp_path):
    args = ["train", "--headless", "--episodes", "12", "--seed", "5", "--teacher", "oracle", "--sessions-dir", "s"]
    text = cli(*args, cwd=tmp_path)
    done = cli(*args, "--format", "json", cwd=tmp_path)
    assert text.returncode == done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    cells = summary_cells(text.stdout)
    for name, (label, written) in LABELS.items():
        assert written(doc["metrics"][name]) == cells[label]
    assert doc["units"]["success_rate"] == "fraction" and doc["metrics"]["episodes"] == 12
    assert cells["Undone steps"] == str(doc["counts"]["undos"])
    from tui_irl.app.term import mean_q_row

    label, values = mean_q_row(doc["mean_q"])  # one factor, named in the label
    assert cells[label] == values
    csv = cli("compare", doc["log"], "--format", "csv", cwd=tmp_path).stdout.splitlines()
    exported = {row.split(",")[-6] for row in csv[1:]}  # the metric column
    assert set(doc["metrics"]) - {"episodes"} == exported
    assert (doc["end"], doc["config"]["seed"], doc["config"]["teacher"]) == ("completed", 5, "oracle")
    assert " ".join(doc["title"].split()) in " ".join(text.stdout.split())  # the table's title, however wrapped
    summary = json.loads(cli("replay", doc["log"], "--format", "json", cwd=tmp_path).stdout)  # no app: JSON
    assert (summary["metrics"], summary["counts"], summary["mean_q"], summary["end"]) == (
        doc["metrics"], doc["counts"], doc["mean_q"], "completed")
    assert summary["title"] == f"{Path(doc['log']).name}: {doc['title']}"


def test_train_format_json_without_headless_is_one_line_and_status_2(tmp_path):
    done = cli("train", "--format", "json", "--episodes", "2", cwd=tmp_path)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == "tui-irl: error: --format json goes with --headless (the app has no summary to print)\n"
    assert not (tmp_path / "sessions").exists()


def test_a_signal_to_train_headless_json_still_prints_one_document_and_exits_130(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "tui_irl", "train", "--headless", "--episodes", "100000000",
                             "--seed", "9", "--format", "json"], cwd=tmp_path, env={**ENV, "COLUMNS": "80"},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (logs := list((tmp_path / "sessions").glob("*.jsonl"))) or logs[0].read_bytes().count(b"\n") < 50:
            assert time.monotonic() < deadline, "no log with 50 lines"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err, err
    doc = json.loads(out)
    assert doc["end"] == "interrupted" and doc["log"] == str(Path("sessions") / logs[0].name)


def test_json_writes_what_is_not_finite_as_null_and_controls_as_escapes():
    from tui_irl.cli.jsonout import json_text

    text = json_text({"x": float("nan"), "y": [float("inf"), 1.5], "name": HOSTILE})
    assert "\x1b" not in text and "\u202e" not in text and "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"x": None, "y": [None, 1.5], "name": HOSTILE}


# --- in a terminal of 80 × 24 -------------------------------------------------------------------
def wait_for(read, test, timeout: float = 60.0) -> str:
    deadline = time.monotonic() + timeout
    while not test(text := read()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert test(text), f"the screen never showed what was expected:\n{text}"
    return text


def test_status_in_a_terminal_of_80_by_24(tmux, study_folder):
    tmux("new-session", "-d", "-s", "status", "-x", "80", "-y", "24",
         f"env -u COLUMNS -u LINES {sys.executable} -m tui_irl study status {study_folder}; echo done; sleep 30")
    screen = wait_for(lambda: tmux("capture-pane", "-p", "-t", "status"), lambda s: "\ndone" in s)
    text = re.sub(r"\s+", " ", screen)
    assert all(name in text for name in CONDITIONS) and "Conditions: A = " in text
    assert [r["participant"] for r in table_rows(screen)] == ["p1", LONG_ID, "p3"]
    assert "2 of 3 finished" in screen


def test_train_headless_json_with_its_bar_on_the_terminal_keeps_stdout_one_document(tmux, tmp_path):
    command = (f"cd {tmp_path} && {sys.executable} -m tui_irl train --headless --episodes 100000000 --seed 9 "
               "--format json > out.json; echo status $?; sleep 30")
    tmux("new-session", "-d", "-s", "train", "-x", "80", "-y", "24", command)
    screen = lambda: tmux("capture-pane", "-p", "-t", "train")  # noqa: E731
    wait_for(screen, lambda s: "training" in s and "episodes" in s)  # the bar, on the terminal (stderr)
    tmux("send-keys", "-t", "train", "C-c")
    final = wait_for(screen, lambda s: "status " in s)
    assert "status 130" in final
    out = (tmp_path / "out.json").read_text()
    assert "\x1b" not in out and "training" not in out
    doc = json.loads(out)
    assert doc["end"] == "interrupted" and (tmp_path / doc["log"]).is_file()
