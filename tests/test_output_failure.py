"""Output that cannot be written: a full disk under a redirect, a reader that went away, and
an output encoding without the characters tui-irl prints.

``tui-irl compare … > out.txt`` on a full disk ends with one line and status 2, never a
traceback; ``tui-irl … | head`` ends quietly with status 141, as ``cat`` does. Either way a
session log that was being written is complete and verifies. Under Latin-1 or ASCII output the
characters the encoding lacks are written as ``?``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tui_irl.session import SessionConfig
from tui_irl.session.log import read_log

from conftest import run_logged

ENV = {**{k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}, "COLUMNS": "250"}
FULL = "tui-irl: error: cannot write the output: the disk is full"


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """A sessions folder with two finished logs."""
    sessions = tmp_path_factory.mktemp("out") / "sessions"
    for seed in (1, 2):
        run_logged(SessionConfig(episodes=30, seed=seed, teacher="oracle"), sessions)
    return sessions


def commands(sessions: Path) -> dict[str, list[str]]:
    log = str(sorted(sessions.glob("*.jsonl"))[0])
    return {
        "help": ["--help"],
        "version": ["--version"],
        "train help": ["train", "--help"],
        "replay headless": ["replay", "--headless", log],
        "replay verify": ["replay", "--verify", log],
        "compare": ["compare", str(sessions), "--no-charts"],
        "compare csv": ["compare", str(sessions), "--format", "csv"],
        "compare json": ["compare", str(sessions), "--format", "json"],
        "sessions": ["sessions", "--sessions-dir", str(sessions)],
        "sessions json": ["sessions", "--sessions-dir", str(sessions), "--format", "json"],
        "replay verify json": ["replay", "--verify", log, "--format", "json"],
        "replay headless json": ["replay", "--headless", log, "--format", "json"],
        "sweep": ["sweep", "--seeds", "2", "--episodes", "5", "--no-progress"],
    }


NAMES = ["help", "version", "train help", "replay headless", "replay verify", "compare", "compare csv",
         "compare json", "sessions", "sweep", "sessions json", "replay verify json", "replay headless json"]


def errors(err: str) -> list[str]:
    """stderr without the line a sweep always prints there (its size and speed)."""
    return [line for line in err.splitlines() if not line.startswith("2 runs: 1 combinations")]


def run(args: list[str], cwd: Path, stdout) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=ENV, stdout=stdout,
                          stderr=subprocess.PIPE, text=True, timeout=120)


@pytest.mark.parametrize("name", NAMES)
def test_output_to_a_full_disk_is_one_line_and_status_2(folder, tmp_path, name):
    with open("/dev/full", "w") as full:
        done = run(commands(folder)[name], tmp_path, full)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert errors(done.stderr) == [FULL], done.stderr


@pytest.mark.parametrize("name", NAMES)
def test_a_reader_that_goes_away_ends_quietly_with_status_141(folder, tmp_path, name):
    proc = subprocess.Popen([sys.executable, "-m", "tui_irl", *commands(folder)[name]], cwd=tmp_path, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader is gone before the first byte
    err = proc.stderr.read()
    status = proc.wait(timeout=120)
    # --help and --version fit in the pipe's buffer: they are written whole before anyone reads
    assert status in ((0, 141) if name in ("help", "version", "train help") else (141,)), err
    assert errors(err) == [], err


@pytest.mark.parametrize("stdout", ["full", "closed"])
def test_a_headless_run_whose_output_fails_keeps_its_whole_log(tmp_path, stdout):
    sessions = tmp_path / "sessions"
    args = [sys.executable, "-m", "tui_irl", "train", "--headless", "--episodes", "300", "--seed", "4",
            "--teacher", "oracle", "--sessions-dir", str(sessions)]
    if stdout == "full":
        with open("/dev/full", "w") as full:
            done = subprocess.run(args, cwd=tmp_path, env=ENV, stdout=full, stderr=subprocess.PIPE, text=True,
                                  timeout=120)
        status, err = done.returncode, done.stderr
        assert (status, err.splitlines()) == (2, [FULL])
    else:
        proc = subprocess.Popen(args, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        proc.stdout.close()
        err = proc.stderr.read()
        status = proc.wait(timeout=120)
        assert (status, err) == (141, "")
    (log,) = sessions.glob("*.jsonl")
    data = read_log(log)
    assert data.end is not None and data.end["reason"] == "completed"
    assert len(data.episodes) == 300
    verify = run(["replay", "--verify", str(log)], tmp_path, subprocess.PIPE)
    assert verify.returncode == 0 and "identical" in verify.stdout


def test_an_error_that_cannot_be_printed_still_exits_2(tmp_path):
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "tui_irl", "train", "--bogus"], cwd=tmp_path, env=ENV,
                              stdout=subprocess.PIPE, stderr=full, timeout=60)
    assert done.returncode == 2


@pytest.mark.parametrize("encoding", ["latin-1", "ascii"])
@pytest.mark.parametrize("name", ["replay headless", "replay verify", "compare", "compare csv", "sessions",
                                  "train help"])
def test_an_output_encoding_without_the_characters_shows_them_as_question_marks(folder, tmp_path, encoding,
                                                                                  name):
    """A Latin-1 locale (or PYTHONIOENCODING=ascii) lacks ε, — and ·: they print as ?, nothing ends."""
    done = subprocess.run([sys.executable, "-m", "tui_irl", *commands(folder)[name]], cwd=tmp_path,
                          env={**ENV, "PYTHONIOENCODING": encoding}, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr.decode(errors="replace")[-2000:]
    assert b"Traceback" not in done.stderr
    out = done.stdout.decode(encoding)  # what was written is text of that encoding
    expected = {"replay headless": "Success rate", "replay verify": "identical", "compare": "Success rate",
                "compare csv": "success_rate", "sessions": "jsonl", "train help": "usage:"}[name]
    assert expected in out


@pytest.mark.parametrize("encoding", ["latin-1", "ascii"])
def test_a_headless_run_under_a_narrow_encoding_prints_its_summary(tmp_path, encoding):
    done = subprocess.run([sys.executable, "-m", "tui_irl", "train", "--headless", "--episodes", "5", "--seed", "2",
                           "--sessions-dir", str(tmp_path / "s")], cwd=tmp_path,
                          env={**ENV, "PYTHONIOENCODING": encoding}, capture_output=True, timeout=120)
    assert done.returncode == 0 and b"Traceback" not in done.stderr, done.stderr[-2000:]
    out = done.stdout.decode(encoding)
    assert "Success rate" in out and "session log:" in out
