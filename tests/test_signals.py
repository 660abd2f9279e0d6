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
    assert proc.returncode == 130, err  # interrupted, whichever the signal
    assert "Traceback" not in err
    _check_interrupted(path, err)


# Run 1 (the oracle) is over in a moment; run 2 takes a minute: vetoed by a teacher that is always
# wrong, the robot never steps into the goal (on a grid without hazards), so every episode runs to
# its step limit. The signal comes while run 2 runs, with run 1's log finished.
SWEEP = [sys.executable, "-m", "tui_irl", "sweep", "--logs", "--mode", "veto", "--teacher", "oracle", "noisy:1",
         "--hazards", "--seeds", "1", "--seed-start", "4", "--episodes", "3000", "--no-progress", "--format", "csv",
         "--sessions-dir", "logs"]


def _wait_for_run(folder: Path, teacher: str, lines: int, timeout: float = 60) -> Path:
    """The log of the run with ``teacher`` once it holds ``lines`` lines."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for path in folder.glob("*.jsonl"):  # a log has its name once its header is written
            data = path.read_bytes()
            if f'"teacher":"{teacher}"'.encode() in data[:data.find(b"\n")] and data.count(b"\n") >= lines:
                return path
        time.sleep(0.05)
    raise AssertionError(f"no log of teacher {teacher} with {lines} lines in {folder}")


def _verified(path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "tui_irl", "replay", "--verify", str(path)], env=ENV,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "identical" in done.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGHUP, signal.SIGTERM], ids=["INT", "HUP", "TERM"])
def test_a_signal_to_the_process_group_closes_a_sweeps_log(tmp_path, sig):
    proc = subprocess.Popen(SWEEP, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        second = _wait_for_run(tmp_path / "logs", "noisy:1", 300)
        os.killpg(proc.pid, sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert out == ""  # no comparison of a sweep cut short
    (line,) = err.strip().splitlines()
    said = re.fullmatch(r"tui-irl: interrupted in run 2 of 2 after (\d+) steps and (\d+) episodes; its log (.+) "
                        r"is closed; the 1 finished before it is complete", line)
    assert said, line
    logs = {read_log(p).config.teacher: p for p in (tmp_path / "logs").glob("*.jsonl")}
    assert sorted(logs) == ["noisy:1", "oracle"] and logs["noisy:1"] == second
    first, last = read_log(logs["oracle"]), read_log(logs["noisy:1"])
    assert first.end["reason"] == "completed" and len(first.episodes) == 3000
    assert last.warnings == []
    assert last.end is not None and last.end["reason"] == "interrupted"
    assert said[3] == str(second.relative_to(tmp_path))
    assert int(said[1]) == last.end["steps"] == len(last.steps) >= 300  # every step it made is on disk
    assert int(said[2]) == len(last.episodes)
    for path in logs.values():
        _verified(path)


def test_a_signal_between_two_runs_of_a_sweep_starts_no_other(tmp_path):
    """The signal comes as run 1's last episode ends: run 1 completes, run 2 never opens a log."""
    from tui_irl.cli.sweep import _sweep_with_logs
    from tui_irl.session import SessionConfig

    config = SessionConfig(teacher="oracle", episodes=5)
    seen = []
    before = signal.getsignal(signal.SIGTERM)

    def report(done: int) -> None:
        seen.append(done)
        if done == 5:  # as a signal would arrive: through the handler in place
            signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)

    runs, interrupted = _sweep_with_logs([config], [1, 2], tmp_path, report)
    assert interrupted == "interrupted before run 2 of 2; the 1 finished before it is complete"
    assert len(runs) == 1 and max(seen) == 5
    (path,) = tmp_path.glob("*.jsonl")
    log = read_log(path)
    assert log.end["reason"] == "completed" and len(log.episodes) == 5
    assert verify(log).ok
    assert signal.getsignal(signal.SIGTERM) == before  # the sweep's handlers are gone again


@pytest.mark.parametrize("how", [[], ["-s", "INT"], ["-s", "HUP"]], ids=["TERM", "INT", "HUP"])
def test_timeout_closes_a_headless_log(tmp_path, how):
    exe = shutil.which("timeout")
    assert exe, "coreutils' timeout is needed"
    done = subprocess.run([exe, *how, "3", *LONG_RUN], cwd=tmp_path, env=ENV, capture_output=True,
                          text=True, timeout=120, start_new_session=True)
    assert done.returncode == 124, done.stderr  # timeout's status: the time ran out
    (path,) = (tmp_path / "sessions").glob("*.jsonl")
    _check_interrupted(path, done.stderr)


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


# The app's event loop made to stop for good at the third decision: the handler never returns.
STUCK = '''
import sys, time
from tui_irl.cli.main import main
from tui_irl.app import exit_guard
from tui_irl.app.controller import Controller

exit_guard.GRACE = float(sys.argv[1])
decide = Controller.decide
def stuck(self, decision):
    if self.session.step_count == 2:
        while True:
            time.sleep(1)
    return decide(self, decision)
Controller.decide = stuck
sys.exit(main(sys.argv[2:]))
'''


@pytest.mark.parametrize("sig", [signal.SIGTERM, "close"], ids=["TERM", "terminal-closed"])
def test_an_app_that_cannot_stop_is_ended_after_a_signal(tmux, tmp_path, sig):
    """A stuck event loop never runs the app's own handler: the guard ends the process anyway,
    puts the terminal back and says so; the log keeps every step taken."""
    wrapper = tmp_path / "stuck.py"
    wrapper.write_text(STUCK)
    sessions = tmp_path / "sessions"
    command = (f"{sys.executable} {wrapper} 2 train --seed 5 --episodes 50 --sessions-dir {sessions}; "
               "echo \"exit status $?\"; stty -a | grep -o ' -\\?echo ' | head -1; sleep 60")
    tmux("new-session", "-d", "-s", "app", "-x", "100", "-y", "30", command)
    screen = lambda: tmux("capture-pane", "-p", "-J", "-t", "app")  # noqa: E731
    _wait(lambda: "step 0" in screen())
    tmux("send-keys", "-t", "app", "a")
    tmux("send-keys", "-t", "app", "r")
    _wait(lambda: "step 2" in screen())
    tmux("send-keys", "-t", "app", "a")  # the third decision: the event loop stops here
    (path,) = sessions.glob("*.jsonl")
    shell = int(tmux("display-message", "-p", "-t", "app", "#{pane_pid}").strip())
    (app_pid,) = children(shell)
    time.sleep(1)
    assert alive(app_pid)
    try:
        if sig == "close":
            tmux("kill-session", "-t", "app")
        else:
            os.kill(app_pid, sig)
        _wait(lambda: not alive(app_pid), timeout=30)  # ended by the guard, 2 s after the signal
    finally:
        if alive(app_pid):  # left running, it would spin for ever
            os.kill(app_pid, signal.SIGKILL)
    if sig != "close":
        after = screen()
        lines = [line for line in after.splitlines() if line.strip()]
        assert "the app did not stop within 2 s of SIGTERM" in after, after
        assert "exit status 130" in lines, after
        assert " echo " in lines, after  # the terminal echoes again: its modes were put back
    log = read_log(path)
    assert [r["decision"] for r in log.steps] == ["accept", "reject"]
    assert log.end is None  # no end record: the app never got to write it
    assert verify(log).ok


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (read from /proc, as pgrep -P would)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:  # gone meanwhile
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """Whether the process runs (a zombie that nobody reaped yet does not)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
