"""A participant's study in a real terminal (tmux, 80×24): the Markdown instructions, the question
before leaving, and the line on the way out that says how to come back — which does."""

from __future__ import annotations

import shlex
import shutil
import sys
from pathlib import Path

from test_terminal import wait_for

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PROMPT = "tui-irl: to go on later: "


def test_leaving_asks_first_and_the_line_printed_on_the_way_out_brings_the_participant_back(tmux, tmp_path):
    folder = tmp_path / "my study"  # a space: the printed command quotes it
    folder.mkdir()
    for f in EXAMPLES.glob("q-vs-sarsa*"):
        shutil.copy(f, folder)
    run = [sys.executable, "-m", "tui_irl", "study", "run", str(folder / "q-vs-sarsa.toml"), "--participant", "p01",
           "--studies-dir", str(tmp_path / "studies")]
    screen = lambda: tmux("capture-pane", "-p", "-J", "-t", "study")  # noqa: E731

    def start(argv: list[str]) -> None:
        # The shell stays after the app so that what it printed can be read.
        line = f"{shlex.join(argv)}; echo \"exit status $?\"; sleep 60"
        wait_for(lambda: tmux("new-session", "-d", "-s", "study", "-x", "80", "-y", "24", line) or tmux(
            "list-sessions"), lambda s: "study" in s)

    start(run)
    wait_for(screen, lambda s: "Consent" in s and "I agree" in s)
    tmux("send-keys", "-t", "study", "y")
    text = wait_for(screen, lambda s: "hazards H" in s and "⏎ start" in s)  # the text and the footer
    assert "**" not in text and "`" not in text and "• a or enter: accept the move" in text
    assert "enter start · q leave" in text
    tmux("send-keys", "-t", "study", "Enter")
    wait_for(screen, lambda s: "Practice" in s)
    tmux("send-keys", "-t", "study", "Enter")
    wait_for(screen, lambda s: "step 0" in s and "reject" in s)
    tmux("send-keys", "-t", "study", "q")
    text = wait_for(screen, lambda s: "Leave the study?  y / n" in s and "n stay" in s)
    assert "y leave the study" in text and "To come back later, run:" in text
    tmux("send-keys", "-t", "study", "n")
    wait_for(screen, lambda s: "Leave the study?" not in s and "step 0" in s)
    tmux("send-keys", "-t", "study", "a")
    wait_for(screen, lambda s: "step 1" in s)
    tmux("send-keys", "-t", "study", "q")
    wait_for(screen, lambda s: "Leave the study?" in s)
    tmux("send-keys", "-t", "study", "y")
    text = wait_for(screen, lambda s: "exit status" in s)
    assert "exit status 0" in text
    printed = [line for line in text.splitlines() if line.startswith(PROMPT)]
    assert len(printed) == 1, text
    command = shlex.split(printed[0].removeprefix(PROMPT))
    assert command[:3] == ["tui-irl", "study", "run"] and command[3:] == run[5:]
    tmux("kill-session", "-t", "study")

    start([*run[:3], *command[1:]])  # the command as printed (tui-irl being this Python's)
    wait_for(screen, lambda s: "Instructions" in s)  # consent was given already
    tmux("send-keys", "-t", "study", "Enter")
    text = wait_for(screen, lambda s: "Practice" in s)
    assert "Welcome back" in text
