"""Signals to the whole process group — Ctrl-C, a closed terminal, kill, timeout — close the log.

Every run here is a real process in its own process group, and the signal goes to the group, as
a shell's Ctrl-C, a terminal that closes (SIGHUP), ``kill -TERM -- -PGID`` and ``timeout`` send it.
Each must leave an ``end`` record with reason ``interrupted`` and every decision made before the
signal in the log, which then verifies.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tui_irl.session import read_log, verify

ENV = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
LONG_RUN = [sys.executable, "-m", "tui_irl", "train", "--headless", "--episodes", "100000000",
            "--seed", "9", "--no-progress"]


def _wait_for_steps(folder: Path, n: int, timeout: float = 60) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        files = list(folder.glob("*.jsonl"))
        if files and files[0].read_bytes().count(b"\n") >= n:
            return files[0]
        time.sleep(0.05)
    raise AssertionError(f"no log with {n} lines in {folder}")


def _check_interrupted(path: Path, stderr: str) -> None:
    log = read_log(path)
    assert log.warnings == []
    assert log.end is not None and log.end["reason"] == "interrupted"
    said = re.search(r"interrupted after (\d+) steps and (\d+) episodes", stderr)
    assert said, stderr
    assert int(said[1]) == log.end["steps"] == len(log.steps)  # every step it made is on disk
    assert int(said[2]) == len(log.episodes)
    report = verify(log)
    assert report.ok, report.message


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGHUP, signal.SIGTERM], ids=["INT", "HUP", "TERM"])
def test_a_signal_to_the_process_group_closes_a_headless_log(tmp_path, sig):
    proc = subprocess.Popen(LONG_RUN, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        path = _wait_for_steps(tmp_path / "sessions", 300)
        os.killpg(proc.pid, sig)  # the whole group, as the terminal sends it
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err
    _check_interrupted(path, err)


@pytest.mark.parametrize("how", [[], ["-s", "INT"], ["-s", "HUP"]], ids=["TERM", "INT", "HUP"])
def test_timeout_closes_a_headless_log(tmp_path, how):
    exe = shutil.which("timeout")
    assert exe, "coreutils' timeout is needed"
    done = subprocess.run([exe, *how, "3", *LONG_RUN], cwd=tmp_path, env=ENV, capture_output=True,
                          text=True, timeout=120, start_new_session=True)
    assert done.returncode == 124, done.stderr  # timeout's status: the time ran out
    (path,) = (tmp_path / "sessions").glob("*.jsonl")
    _check_interrupted(path, done.stderr)


@pytest.fixture
def tmux():
    exe = shutil.which("tmux")
    assert exe, "tmux is needed for this test (.ci/run installs it with apt-get)"
    socket = f"tui-irl-signals-{os.getpid()}"

    def call(*args: str) -> str:
        done = subprocess.run([exe, "-L", socket, *args], capture_output=True, text=True, timeout=30)
        return done.stdout if done.returncode == 0 else ""

    yield call
    subprocess.run([exe, "-L", socket, "kill-server"], capture_output=True, timeout=30)


def _wait(test, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not test() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert test()


def _ended(path: Path) -> bool:
    data = path.read_bytes()
    return data.endswith(b"\n") and b'"type":"end"' in data[data.rfind(b"\n", 0, len(data) - 1):]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGHUP, signal.SIGTERM, "close"],
                         ids=["INT", "HUP", "TERM", "terminal-closed"])
def test_a_signal_to_the_apps_process_group_closes_its_log(tmux, tmp_path, sig):
    sessions = tmp_path / "sessions"
    command = (f"exec {sys.executable} -m tui_irl train --seed 5 --teacher oracle --episodes 100000 "
               f"--sessions-dir {sessions}")
    tmux("new-session", "-d", "-s", "app", "-x", "100", "-y", "30", command)
    screen = lambda: tmux("capture-pane", "-p", "-t", "app")  # noqa: E731
    _wait(lambda: "step 0" in screen())
    tmux("send-keys", "-t", "app", "a")
    tmux("send-keys", "-t", "app", "r")
    _wait(lambda: "step 2" in screen())
    for _ in range(4):
        tmux("send-keys", "-t", "app", ">")
    tmux("send-keys", "-t", "app", "space")  # auto-run: the teacher decides, fast
    (path,) = sessions.glob("*.jsonl")
    _wait(lambda: path.read_bytes().count(b"\n") > 300)
    pid = int(tmux("display-message", "-p", "-t", "app", "#{pane_pid}").strip())
    if sig == "close":  # the terminal goes away: the kernel sends SIGHUP to its process group
        tmux("kill-session", "-t", "app")
        _wait(lambda: _ended(path))
    else:
        os.killpg(os.getpgid(pid), sig)  # the pane's whole process group
        _wait(lambda: not tmux("list-sessions"))
    log = read_log(path)
    assert log.warnings == []
    assert log.end is not None and log.end["reason"] == "interrupted"
    assert log.end["steps"] == len(log.steps) > 200
    assert [r["who"] for r in log.steps[:2]] == ["human", "human"]
    report = verify(log)
    assert report.ok, report.message
