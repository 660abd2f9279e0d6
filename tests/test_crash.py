"""A crash inside the app is reported as one: exit status, one line, a traceback file, the log."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from test_terminal import wait_for

from tui_irl.session import read_log, verify

# Runs tui-irl with a fault injected in the 4th decision: "between" steps (the controller raises
# before asking the session) or "mid-step" (the agent's update raises after changing the Q-table).
WRAPPER = '''
import sys
from tui_irl.cli.main import main
from tui_irl.core.agents import QLearning
from tui_irl.app.controller import Controller

fault, argv = sys.argv[1], sys.argv[2:]
if fault == "between":
    decide = Controller.decide
    def faulty_decide(self, decision):
        if self.session.step_count == 3:
            raise RuntimeError("injected fault before step 3")
        return decide(self, decision)
    Controller.decide = faulty_decide
else:
    update, calls = QLearning._update, []
    def faulty_update(self, *args):
        delta = update(self, *args)
        calls.append(delta)
        if len(calls) == 4:
            raise RuntimeError("injected fault inside step 3")
        return delta
    QLearning._update = faulty_update
sys.exit(main(argv))
'''


@pytest.mark.parametrize("fault", ["between", "mid-step"])
def test_a_crash_exits_1_with_one_line_a_traceback_file_and_a_closed_log(tmux, tmp_path: Path, fault):  # noqa: F811
    wrapper = tmp_path / "faulty.py"
    wrapper.write_text(WRAPPER)
    sessions = tmp_path / "sessions"
    command = (f"{sys.executable} {wrapper} {fault} train --seed 5 --teacher oracle --episodes 50 "
               f"--sessions-dir {sessions}; echo \"exit status $?\"; sleep 60")
    tmux("new-session", "-d", "-s", "app", "-x", "80", "-y", "24", command)
    screen = lambda: tmux("capture-pane", "-p", "-J", "-t", "app")  # noqa: E731
    wait_for(screen, lambda s: "step 0" in s and "reject" in s)
    for n in range(1, 4):
        tmux("send-keys", "-t", "app", "a")
        wait_for(screen, lambda s, n=n: f"step {n}" in s)
    tmux("send-keys", "-t", "app", "a")  # the 4th decision: the fault
    after = wait_for(screen, lambda s: "exit status" in s, timeout=60)
    lines = [line for line in after.splitlines() if line.strip()]
    assert lines[-1] == "exit status 1"
    (path,) = sessions.glob("*.jsonl")
    saved = Path(f"{path}.traceback.txt")
    log = read_log(path)
    if fault == "between":
        message = (f"tui-irl: error: the app crashed (RuntimeError: injected fault before step 3); "
                   f"session log {path} closed with end reason error; traceback in {saved}")
        assert log.end is not None and log.end["reason"] == "error"
    else:
        message = (f"tui-irl: error: the app crashed (RuntimeError: injected fault inside step 3); "
                   f"session log {path} kept up to its last complete step (the crash came half-way "
                   f"through one); traceback in {saved}")
        assert log.end is None  # its Q-table would contradict the recorded steps
    assert lines[-2:] == [message, "exit status 1"]  # one line, and nothing of Textual's traceback
    assert "Traceback" not in after
    assert len(log.steps) == 3
    assert verify(log).ok
    text = saved.read_text()
    assert text.startswith("Traceback (most recent call last):")
    assert re.search(r"RuntimeError: injected fault (before|inside) step 3\n\Z", text)
    assert "faulty_" in text  # the frames that raised are in it


@pytest.mark.asyncio
async def test_a_failed_worker_leaves_the_traceback_of_its_own_error(sessions):
    """Textual's WorkerFailed carries no traceback of its own: the saved one is its error's."""
    from textual.worker import WorkerFailed

    from tui_irl.app.app import make_app
    from tui_irl.session import SessionConfig

    app = make_app(SessionConfig(seed=3, episodes=4), sessions_dir=sessions)

    def failing_chart_drawing() -> None:
        raise RuntimeError("injected in a worker")

    with pytest.raises(WorkerFailed):  # the test harness raises what ended the app
        async with app.run_test(size=(100, 30)) as pilot:
            app.run_worker(failing_chart_drawing, thread=True)
            await pilot.pause(0.5)
    assert type(app.crash).__name__ == "WorkerFailed"
    assert app.crash_traceback.startswith("WorkerFailed: a worker of the app failed:\nTraceback")
    assert "in failing_chart_drawing" in app.crash_traceback
    assert app.crash_traceback.rstrip().endswith("RuntimeError: injected in a worker")
    (path,) = sessions.glob("*.jsonl")
    assert read_log(path).end["reason"] == "error"
