"""Shared fixtures: sessions run to the end with a log, and the folders they write to."""

from __future__ import annotations

import itertools
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from tui_irl.session import Session, SessionConfig, open_log, read_log
from tui_irl.session.logline import digest, json_line, split_hash

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


def run_logged(config: SessionConfig, folder: Path, *, undo_every: int = 0) -> Path:
    """Run ``config``'s teacher to the end with a log in ``folder``; undo two steps every
    ``undo_every`` decisions (0: never). Returns the log's path."""
    writer = open_log(config, folder)
    session = Session(config, sink=writer)
    k = 0
    while not session.finished:
        session.teacher_step()
        k += 1
        if undo_every and k % undo_every == 0:
            session.undo()
            session.undo()
    session.close()
    return writer.path


def finish_and_resume(session: Session, episodes: int = 1) -> None:
    """Let the teacher finish ``session``, close it, resume it for ``episodes`` more and finish again."""
    while not session.finished:
        session.teacher_step()
    session.close()
    session.resume(episodes)
    while not session.finished:
        session.teacher_step()
    session.close()


def forge(path: Path, edit) -> None:
    """Rewrite a log as a forger would: ``edit(records)`` changes the list of parsed records
    (header first) in place, then every line is written again with its hash chain computed
    afresh — so only the checks of the content can find the edit."""
    records = [json.loads(line) for line in path.read_text().splitlines()]
    for rec in records:
        rec.pop("hash", None)
    edit(records)
    lines, previous = [], b""
    for rec in records:  # NaN and Infinity are written as a forger's JSON library would
        body = json.dumps(rec, separators=(",", ":"))[:-1]
        previous = digest(previous, body.encode()).encode()
        lines.append(f'{body},"hash":"{previous.decode()}"}}\n')
    path.write_text("".join(lines))


def as_older_schema(path: Path, schema: int = 2) -> Path:
    """Make the log of a session run with ``Session(config, schema=2)`` the file tui-irl wrote
    before schema 3: the header says ``schema`` and has no ``teacher_model``; every other line
    keeps its text, with the hash chain computed again (schema 1 has no ``hash`` at all)."""
    bodies = [split_hash(line)[0] for line in path.read_bytes().splitlines()]
    header = json.loads(bodies[0] + b"}")
    header["schema"] = schema
    header.pop("teacher_model", None)
    bodies[0] = json_line(header)[:-2].encode()  # without its closing brace and newline
    lines, previous = [], b""
    for body in bodies:
        if schema == 1:
            lines.append(body + b"}\n")
            continue
        previous = digest(previous, body).encode()
        lines.append(body + b',"hash":"' + previous + b'"}\n')
    path.write_bytes(b"".join(lines))
    return path


async def run_until(pilot, condition, limit: float = 20.0) -> None:
    """Let the app run until ``condition()`` holds (failing after ``limit`` seconds)."""
    waited = 0.0
    while not condition() and waited < limit:
        await pilot.pause(0.05)
        waited += 0.05
    assert condition(), "the app did not get there in time"


# A study protocol with two quick conditions and a question ({episodes} each).
BASE = """\
[study]
name = "demo"
order = "latin"
instructions = "Teach the robot."

[[conditions]]
name = "a"
preset = "fast"
episodes = {episodes}
max_steps = 20

[[conditions]]
name = "b"
preset = "fast"
algo = "sarsa"
episodes = {episodes}
max_steps = 20

[[questions]]
text = "How well?"
scale = [1, 7]
"""


def write_protocol(folder: Path, text: str | None = None, *, episodes: int = 3, name: str = "demo.toml") -> Path:
    path = folder / name
    path.write_text(text if text is not None else BASE.format(episodes=episodes))
    return path


@pytest.fixture
def sessions(tmp_path: Path) -> Path:
    """An empty sessions folder."""
    folder = tmp_path / "sessions"
    folder.mkdir()
    return folder


@pytest.fixture
def logged(sessions: Path):
    """Run a config to the end with a log; returns the parsed SessionLog."""

    def make(**changes):
        config = SessionConfig(**{"episodes": 20, "alpha": 0.5, "seed": 11, **changes})
        return read_log(run_logged(config, sessions))

    return make


_SERVERS = itertools.count()


@pytest.fixture
def tmux():
    """A private tmux server for one test; yields a function that runs tmux commands on it.

    Each test gets a server of its own (a socket named after the process and a counter): a test
    that starts right after another in the same worker never reaches the server that is still
    shutting down behind it. A session that cannot be made fails the test with tmux's words.
    """
    exe = shutil.which("tmux")
    assert exe, "tmux is needed for this test (.ci/run installs it with apt-get)"
    socket = f"tui-irl-test-{os.getpid()}-{next(_SERVERS)}"

    def call(*args: str) -> str:
        done = subprocess.run([exe, "-L", socket, *args], capture_output=True, text=True, timeout=30)
        if args and args[0] == "new-session":
            # Right after a kill-server on this socket the old server may still be going down and
            # refuse the session ("server exited unexpectedly"): try again for a few seconds.
            deadline = time.monotonic() + 10
            while done.returncode != 0 and time.monotonic() < deadline:
                time.sleep(0.1)
                done = subprocess.run([exe, "-L", socket, *args], capture_output=True, text=True, timeout=30)
            assert done.returncode == 0, f"tmux could not start the session: {done.stderr.strip()}"
        return done.stdout if done.returncode == 0 else ""

    yield call
    subprocess.run([exe, "-L", socket, "kill-server"], capture_output=True, timeout=30)
