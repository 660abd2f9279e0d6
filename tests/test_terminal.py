"""End to end in a real terminal: the app runs under tmux, keys are typed, the screen is read."""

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

from tui_irl.session import SessionConfig, read_log, verify

from conftest import BASE, run_logged, write_protocol


def wait_for(read, test, timeout: float = 30.0) -> str:
    deadline = time.monotonic() + timeout
    text = read()
    while not test(text) and time.monotonic() < deadline:
        time.sleep(0.05)
        text = read()
    assert test(text), f"the screen never showed what was expected:\n{text}"
    return text


def grid_rows(screen: str) -> list[str]:
    return [line[:34] for line in screen.splitlines()[:13]]


def proposal_line(screen: str) -> str:
    return next(line[:34].strip() for line in screen.splitlines() if re.match(r"\(\d,\d\) episode", line))


def test_the_app_in_a_real_terminal(tmux, tmp_path: Path):
    sessions = tmp_path / "sessions"
    command = (f"{sys.executable} -m tui_irl train --seed 5 --teacher oracle --episodes 50 "
               f"--sessions-dir {sessions}")
    tmux("new-session", "-d", "-s", "app", "-x", "80", "-y", "24", command)
    screen = lambda: tmux("capture-pane", "-p", "-t", "app")  # noqa: E731
    first = wait_for(screen, lambda s: "step 0" in s and "┌───────┬" in s and "reject" in s)
    assert "G" in first and "H" in first and "●" in first  # the warehouse is drawn
    assert "accept" in first and "reject" in first  # the footer offers the decision keys
    before_grid, before_proposal = grid_rows(first), proposal_line(first)

    tmux("send-keys", "-t", "app", "a")
    after = wait_for(screen, lambda s: "step 1" in s)
    assert "last: accept" in after
    assert grid_rows(after) != before_grid  # the robot moved or the proposal arrow changed
    assert proposal_line(after) != before_proposal

    tmux("send-keys", "-t", "app", "r")
    wait_for(screen, lambda s: "step 2" in s and "last: reject" in s)
    tmux("send-keys", "-t", "app", "q")
    deadline = time.monotonic() + 30
    while tmux("list-sessions") and time.monotonic() < deadline:  # the session ends with the app
        time.sleep(0.05)
    assert not tmux("list-sessions"), "the app did not quit"
    (path,) = sessions.glob("*.jsonl")
    log = read_log(path)
    assert [r["decision"] for r in log.steps] == ["accept", "reject"]
    assert {r["who"] for r in log.steps} == {"human"}
    assert log.end["reason"] == "quit"
    assert verify(log).ok


@pytest.mark.parametrize("term", ["dumb", "unknown"])
def test_the_app_answers_keys_in_a_terminal_that_says_it_is_dumb(tmux, tmp_path: Path, term: str):
    """rich guesses 80x25 for TERM=dumb; the app must take the terminal's own size, not swing
    between the two (which kept every key, Ctrl-C included, from getting through)."""
    sessions = tmp_path / "sessions"
    command = (f"env -u COLUMNS -u LINES TERM={term} {sys.executable} -m tui_irl train --seed 5 --episodes 50 "
               f"--sessions-dir {sessions}")
    tmux("new-session", "-d", "-s", "dumb", "-x", "100", "-y", "30", command)
    screen = lambda: tmux("capture-pane", "-p", "-t", "dumb")  # noqa: E731
    wait_for(screen, lambda s: "step 0" in s and "reject" in s)
    for _ in range(20):  # the picture holds still at the terminal's size: one footer, at 100 columns
        assert screen().count("^p palette") == 1, screen()
        time.sleep(0.1)
    for key, count in (("a", 1), ("r", 2), ("a", 3)):
        tmux("send-keys", "-t", "dumb", key)
        wait_for(screen, lambda s, c=count: f"step {c} " in s, timeout=20)
    tmux("send-keys", "-t", "dumb", "q")
    deadline = time.monotonic() + 30
    while tmux("list-sessions") and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not tmux("list-sessions"), "the app did not quit"
    (path,) = sessions.glob("*.jsonl")
    log = read_log(path)
    assert [r["decision"] for r in log.steps] == ["accept", "reject", "accept"]
    assert log.end["reason"] == "quit" and verify(log).ok


def alive(pid: int) -> bool:
    """Whether process ``pid`` is still running (a zombie has ended)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def wait_gone(pid: int, timeout: float = 30.0) -> None:
    """Wait for process ``pid`` to end; kill it and fail if it does not."""
    deadline = time.monotonic() + timeout
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    if alive(pid):
        os.kill(pid, signal.SIGKILL)
        pytest.fail(f"the app (pid {pid}) did not end after its terminal closed")


@pytest.mark.parametrize("end", ["hangup", "kill"])
def test_a_participant_whose_terminal_closes_mid_condition_resumes_there(tmux, tmp_path: Path, end: str):
    """A study in a real terminal; the terminal goes away (SIGHUP, as when SSH drops) or the app is
    killed (SIGKILL: nothing can be settled), then a second run resumes at the interrupted condition."""
    proto = write_protocol(tmp_path, BASE.format(episodes=2).replace(
        'instructions = "Teach the robot."', 'instructions = "Teach the robot."\nconsent = "You agree."'))
    command = f"{sys.executable} -m tui_irl study run {proto} --participant p1 --studies-dir {tmp_path / 'studies'}"
    screen = lambda: tmux("capture-pane", "-p", "-t", "study")  # noqa: E731
    start = lambda: tmux("new-session", "-d", "-s", "study", "-x", "80", "-y", "24", command) or tmux(  # noqa: E731
        "list-sessions")  # a server still going down refuses the new session: try again
    wait_for(start, lambda s: "study" in s)
    wait_for(screen, lambda s: "You agree." in s and "I agree" in s)
    tmux("send-keys", "-t", "study", "y")
    wait_for(screen, lambda s: "Teach the robot." in s)
    tmux("send-keys", "-t", "study", "Enter")
    wait_for(screen, lambda s: "Condition 1 of 2" in s)
    tmux("send-keys", "-t", "study", "Enter")
    wait_for(screen, lambda s: "step 0" in s and "reject" in s)
    tmux("send-keys", "-t", "study", "a")
    wait_for(screen, lambda s: "step 1" in s)
    lock = tmp_path / "studies" / "demo" / ".locks" / "p1.lock"
    pid = json.loads(lock.read_text())["pid"]
    progress = tmp_path / "studies" / "demo" / "p1" / "progress.json"
    first = lambda: json.loads(progress.read_text())["sessions"][0]  # noqa: E731
    if end == "kill":
        os.kill(pid, signal.SIGKILL)
    tmux("kill-server")  # the terminal is gone: the app gets SIGHUP
    wait_gone(pid)
    if end == "hangup":  # the app closed the log, set the condition aside and let go of the lock
        assert first()["status"] == "todo" and [g["reason"] for g in first()["interrupted"]] == ["interrupted"]
        cut = read_log(progress.parent / first()["interrupted"][0]["log"])
        assert cut.end["reason"] == "interrupted" and [s["decision"] for s in cut.steps] == ["accept"]
        assert not lock.exists()
    else:  # nothing settled: the next run finds the condition running under a dead lock holder
        assert first()["status"] == "running" and lock.exists()
        running_log = first()["log"]

    wait_for(start, lambda s: "study" in s)
    wait_for(screen, lambda s: "Teach the robot." in s)  # consent was given already
    tmux("send-keys", "-t", "study", "Enter")
    text = wait_for(screen, lambda s: "Condition 1 of 2" in s)
    assert "Welcome back" in text
    if end == "kill":  # the second run set the killed run's condition aside, its log kept
        assert first()["status"] == "todo"
        assert [(g["log"], g["reason"]) for g in first()["interrupted"]] == [(running_log, "interrupted")]
        assert (progress.parent / running_log).exists() and json.loads(lock.read_text())["pid"] != pid
    tmux("send-keys", "-t", "study", "q")
TRAIN_KEYS = ["a", "a", "r", "u", ".", ".", "+", "-", "[", "]", "h", "v", "<", ">", "?", "Escape", "Space"]
REPLAY_KEYS = ["Right", "Right", "Left", "Home", "End", ".", ",", "h", "v", "<", ">", "Space", "?", "Escape"]
NAMED = {"Escape", "Space", "Enter", "Right", "Left", "Home", "End"}


class Pane:
    """One tmux window running the app: keys in, the screen out (with its colours)."""

    def __init__(self, tmux, name: str, size: tuple[int, int]) -> None:
        self.tmux, self.name, self.size = tmux, name, size

    def send(self, key: str) -> None:
        if key in NAMED:
            self.tmux("send-keys", "-t", self.name, key)
        else:
            self.tmux("send-keys", "-t", self.name, "-l", key)

    def capture(self) -> str:
        return self.tmux("capture-pane", "-p", "-e", "-t", self.name)

    def text(self) -> str:
        return self.tmux("capture-pane", "-p", "-t", self.name)

    def settled(self, limit: float = 15.0) -> str:
        """The screen once it stopped changing (the same for 1 s: the app answers a resize or
        a key within that even on a busy machine)."""
        deadline = time.monotonic() + limit
        last, since = self.capture(), time.monotonic()
        while time.monotonic() < deadline:
            time.sleep(0.2)
            now = self.capture()
            if now != last:
                last, since = now, time.monotonic()
            elif time.monotonic() - since >= 1.0:
                return now
        raise AssertionError(f"the screen never settled:\n{self.text()}")

    def resize(self, width: int, height: int) -> None:
        self.tmux("resize-window", "-t", self.name, "-x", str(width), "-y", str(height))

    def checkpoint(self, where: str) -> str:
        """The screen as drawn step by step must equal the screen after a full repaint."""
        drawn, drawn_text = self.settled(), self.text()
        width, height = self.size
        self.resize(width - 9, height - 3)
        self.settled()
        mid = self.text()
        self.resize(width, height)
        repainted = self.settled()
        assert drawn == repainted, f"{where}: stale cells on screen\n{drawn_text}\n---\n{mid}\n---\n{self.text()}"
        return self.text()

    def pause(self) -> None:
        """Stop auto-run or playback if it runs (the status line shows ``▶ N/s``)."""
        time.sleep(0.5)  # the keys typed are answered first
        for _ in range(3):
            if not re.search(r"▶ \d+/s", self.text()):
                return
            self.send("Space")
            time.sleep(0.5)
        assert not re.search(r"▶ \d+/s", self.text()), self.text()


def logged_steps(path: Path) -> int:
    """Step records minus undo records in the log on disk (a line being written is left out)."""
    count = 0
    for line in path.read_text().splitlines():
        try:
            kind = json.loads(line).get("type")
        except json.JSONDecodeError:
            continue
        count += {"step": 1, "undo": -1}.get(kind, 0)
    return count


def status_step(pane: Pane) -> int:
    text = pane.text()
    found = re.findall(r"· step (\d+) ·", text)
    assert found, text
    return int(found[-1])


@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
def test_the_terminal_shows_what_the_app_drew(tmux, tmp_path: Path, size):
    """Seeded random keys on the train, summary and replay screens; at each checkpoint the pane
    equals the pane after a forced full repaint, and the status line's step count is the log's
    (steps minus undos)."""
    import numpy as np

    rng = np.random.default_rng(size[0])
    sessions = tmp_path / "sessions"
    width, height = size
    tmux("new-session", "-d", "-s", "train", "-x", str(width), "-y", str(height),
         f"{sys.executable} -m tui_irl train --seed 7 --teacher oracle --episodes 30 --sessions-dir {sessions}")
    pane = Pane(tmux, "train", size)
    wait_for(pane.text, lambda s: "step 0" in s)
    (path,) = sessions.glob("*.jsonl")
    for checkpoint in range(2):
        for _ in range(int(rng.integers(8, 16))):
            pane.send(TRAIN_KEYS[rng.integers(len(TRAIN_KEYS))])
        pane.pause()
        if "tui-irl help" in pane.text():  # the help is open: a checkpoint on it, then close it
            pane.checkpoint(f"help {checkpoint}")
            pane.send("Escape")
        pane.checkpoint(f"train {checkpoint}")
        steps = status_step(pane)
        wait_for(lambda: str(logged_steps(path)), lambda s, steps=steps: s == str(steps), timeout=10)
    for _ in range(8):
        pane.send(">")
    pane.send("Space")  # auto-run to the end of the budget: the summary
    wait_for(pane.text, lambda s: "Summary:" in s, timeout=30)
    pane.checkpoint("summary")
    pane.send("Escape")  # back to the finished session
    wait_for(pane.text, lambda s: "Summary:" not in s)
    pane.checkpoint("after the summary")
    assert status_step(pane) == logged_steps(path)
    pane.send("q")
    wait_for(lambda: tmux("list-sessions"), lambda s: "train" not in s)

    tmux("new-session", "-d", "-s", "replay", "-x", str(width), "-y", str(height),
         f"{sys.executable} -m tui_irl replay {path}")
    pane = Pane(tmux, "replay", size)
    wait_for(pane.text, lambda s: "replay ·" in s)
    for checkpoint in range(2):
        for _ in range(int(rng.integers(8, 16))):
            pane.send(REPLAY_KEYS[rng.integers(len(REPLAY_KEYS))])
        pane.pause()
        if "tui-irl help" in pane.text():
            pane.send("Escape")
        pane.checkpoint(f"replay {checkpoint}")
    pane.send("q")


# Reading and replaying made slow on purpose, and the thresholds for "long" set to nothing.
SLOW_LOG = """
import sys, time
from tui_irl.session import log, replay
read, check = log.read_log, replay.verify
log.read_log = lambda path: (time.sleep(1.5), read(path))[1]
replay.verify = lambda data: (time.sleep(1.5), check(data))[1]
from tui_irl.cli import common, replay as replay_command  # after the patches: they import the two by name
common.BIG_LOG_BYTES = replay_command.LONG_REPLAY_STEPS = 0
from tui_irl.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def test_long_reading_and_replaying_say_so_on_a_terminal_and_only_there(tmux, tmp_path: Path):
    path = run_logged(SessionConfig(episodes=20, seed=2, teacher="oracle"), tmp_path / "sessions")
    wrapper = tmp_path / "slow.py"
    wrapper.write_text(SLOW_LOG)
    command = f"env -u COLUMNS -u LINES {sys.executable} {wrapper} replay --verify {path}; echo done; sleep 30"
    tmux("new-session", "-d", "-s", "slow", "-x", "200", "-y", "10", command)
    screen = lambda: tmux("capture-pane", "-p", "-t", "slow")  # noqa: E731
    wait_for(screen, lambda s: f"reading {path}" in s and "MB)…" in s)
    wait_for(screen, lambda s: "replaying" in s and "steps…" in s)
    final = wait_for(screen, lambda s: "done" in s)
    assert "identical" in final and "MB)…" not in final and "steps…" not in final  # the spinner goes
    piped = subprocess.run([sys.executable, str(wrapper), "replay", "--verify", str(path)], capture_output=True,
                           text=True, timeout=60)
    assert piped.returncode == 0 and "identical" in piped.stdout
    assert piped.stderr == ""  # off a terminal: no spinner, no stray line
