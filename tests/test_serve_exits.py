"""How served sessions end when things go wrong: a browser that leaves while its session starts,
a server that is killed or hung up, and messages no browser sends.

Each test runs its own ``tui-irl serve`` on a free port of 127.0.0.1 and talks to it with
aiohttp's websocket client, as textual-serve's page does: ``/ws``, then JSON messages.
"""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import aiohttp
import pytest
from test_signals import alive, children

from tui_irl.session import read_log, verify
from tui_irl.web.messages import MAX_CELLS, browser_message, terminal_size


class Server:
    """``tui-irl serve`` (or ``study serve``) on a free port, stopped with Ctrl-C at the end of the test."""

    def __init__(self, sessions: Path, *options: str, command: tuple[str, ...] | None = None) -> None:
        self.sessions = sessions
        command = command or ("serve", "--sessions-dir", str(sessions))
        self.proc = subprocess.Popen([sys.executable, "-m", "tui_irl", *command, "--port", "0", *options],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first = self.proc.stdout.readline()
        assert first.startswith("tui-irl serve: open http://127.0.0.1:"), first + self.proc.stderr.read()
        self.url = first.split()[3]
        self.console = [first]
        while "Ctrl-C stops the server" not in self.console[-1]:  # the rest of what it says on start
            self.console.append(self.proc.stdout.readline())

    def stop(self) -> tuple[int, str]:
        """Ctrl-C; the exit status and everything the server printed."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        out, err = self.proc.communicate(timeout=30)
        return self.proc.returncode, "".join(self.console) + out + err

    def logs(self) -> list[Path]:
        return sorted(self.sessions.glob("*.jsonl"))


@pytest.fixture
def serve(tmp_path):
    servers: list[Server] = []

    def start(*options: str) -> Server:
        servers.append(Server(tmp_path / "sessions", *options))
        return servers[-1]

    yield start
    for s in servers:
        if s.proc.poll() is None:
            s.proc.kill()
        s.proc.communicate(timeout=30)


def wait_until(condition, what: str, timeout: float = 60.0) -> None:
    """Until ``condition()`` holds (checked every 50 ms, for at most ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert condition(), what


def ended(path: Path) -> bool:
    return read_log(path).end is not None


async def open_session(client: aiohttp.ClientSession, server: Server) -> aiohttp.ClientWebSocketResponse:
    """A websocket on the server's session page's address, as the page opens it."""
    return await client.ws_connect(f"{server.url.replace('http', 'ws', 1)}ws?width=100&height=30")


async def read_until(ws: aiohttp.ClientWebSocketResponse, text: bytes, timeout: float = 60.0) -> bytes:
    """The session's screen until it has drawn ``text``."""
    screen = b""
    deadline = time.monotonic() + timeout
    while text not in screen:
        message = await ws.receive(timeout=max(0.1, deadline - time.monotonic()))
        assert message.type in (aiohttp.WSMsgType.BINARY, aiohttp.WSMsgType.TEXT), f"the socket ended: {message}"
        if message.type == aiohttp.WSMsgType.BINARY:
            screen += message.data
    return screen


async def wait_closed(ws: aiohttp.ClientWebSocketResponse, timeout: float = 60.0) -> None:
    """Until the server closes the socket (or drops the connection)."""
    deadline = time.monotonic() + timeout
    while not ws.closed and time.monotonic() < deadline:
        try:
            await ws.receive(timeout=max(0.1, deadline - time.monotonic()))
        except asyncio.TimeoutError:
            break
    assert ws.closed, "the server did not close the session's socket"


def assert_no_crash(server: Server, console: str) -> None:
    assert "Traceback" not in console and "crashed" not in console, console
    assert not list(server.sessions.glob("*.traceback.txt"))


# --- a browser that leaves while its session starts ------------------------------------------------
LEAVE_AFTER = (0.0, 0.2, 0.5, 1.0, 2.0, 3.5)
"""Seconds between opening the session's socket and closing it: from before the app runs its
first line to when its first screen is up (on a loaded machine)."""


def test_a_browser_that_leaves_during_start_up_ends_its_session_as_disconnected(serve):
    server = serve("--max-sessions", str(len(LEAVE_AFTER)))

    async def visit(client, delay: float) -> None:
        ws = await open_session(client, server)
        await asyncio.sleep(delay)
        await ws.close()

    async def visits() -> None:
        async with aiohttp.ClientSession() as client:
            await asyncio.gather(*(visit(client, delay) for delay in LEAVE_AFTER))

    asyncio.run(visits())
    wait_until(lambda: len(server.logs()) == len(LEAVE_AFTER), "not every visit started a session")
    wait_until(lambda: all(ended(p) for p in server.logs()), "a session's log was not closed")
    status, console = server.stop()
    assert status == 0, console
    assert [read_log(p).end["reason"] for p in server.logs()] == ["disconnected"] * len(LEAVE_AFTER)
    assert_no_crash(server, console)
    for path in server.logs():
        assert f"session log: {path}" in console  # each session's last line reached the console


# --- a server that is killed or hung up -------------------------------------------------------------
SESSIONS = 2


async def run_sessions(server: Server, then) -> list[int]:
    """:data:`SESSIONS` sessions, each with one accept in its log; ``then(pids)`` while they run;
    then until the server has closed every socket. The sessions' process ids."""
    async with aiohttp.ClientSession() as client:
        sockets = [await open_session(client, server) for _ in range(SESSIONS)]
        for ws in sockets:
            await read_until(ws, b"episode 1")
            await ws.send_str(json.dumps(["stdin", "a"]))
        await asyncio.to_thread(wait_until, lambda: len(server.logs()) == SESSIONS
                                and all(len(read_log(p).steps) == 1 for p in server.logs()),
                                "the accepts did not reach the logs")
        pids = children(server.proc.pid)
        assert len(pids) == SESSIONS
        then(pids)
        for ws in sockets:
            await wait_closed(ws)
    return pids


def assert_all_ended(server: Server, pids: list[int], reason: str) -> None:
    wait_until(lambda: not any(alive(pid) for pid in pids), "a session's process is still running")
    logs = [read_log(p) for p in server.logs()]
    assert [log.end["reason"] for log in logs] == [reason] * SESSIONS
    assert all(len(log.steps) == 1 and verify(log).ok for log in logs)


def test_a_killed_server_leaves_its_sessions_disconnected_and_no_process(serve):
    server = serve()
    pids = asyncio.run(run_sessions(server, lambda pids: server.proc.kill()))
    assert server.proc.wait(timeout=30) == -signal.SIGKILL
    assert_all_ended(server, pids, "disconnected")  # each noticed that its server had gone, and ended
    assert not list(server.sessions.glob("*.traceback.txt"))


def test_a_hung_up_server_stops_as_on_sigterm(serve):
    server = serve()
    pids = asyncio.run(run_sessions(server, lambda pids: server.proc.send_signal(signal.SIGHUP)))
    status, console = server.stop()
    assert status == 0, console
    assert "tui-irl serve: stopping; every open session closes its log" in console
    assert_all_ended(server, pids, "interrupted")
    assert_no_crash(server, console)


# --- messages no browser sends -----------------------------------------------------------------------
BAD_MESSAGES = [
    "not json", '{"a":1}', '["stdin",5]', "[]", "[5]", '["stdin"]', '["nonsense", 1]', '["ping", {"x": 1}]',
    '["resize", 7]', '["resize", {"width": "x", "height": 30}]', '["resize", {"width": 1e400, "height": 30}]',
    '["resize", {"width": 100, "height": -5}]', '["resize", {"width": 10000000000, "height": 30}]',
    '["resize", {"width": true, "height": 30}]', '["resize", {"width": 80.5, "height": 30}]',
    "[" * 100_000, "",
]
KEYLESS = ['["stdin", "\\ud800"]', '["stdin", ""]']
"""Valid messages without a key in them (a lone surrogate is no text UTF-8 can carry)."""


def test_messages_no_browser_sends_are_dropped_without_a_word(serve):
    server = serve()

    async def visit() -> str:
        async with aiohttp.ClientSession() as client:
            ws = await open_session(client, server)
            await read_until(ws, b"episode 1")
            for text in [*BAD_MESSAGES, *KEYLESS]:
                await ws.send_str(text)
            await ws.send_bytes(b"\xff\x00 not text")
            await ws.send_str(json.dumps(["ping", "still there?"]))
            while (message := await ws.receive(timeout=60)).type != aiohttp.WSMsgType.TEXT:
                assert message.type == aiohttp.WSMsgType.BINARY, message
            await ws.send_str(json.dumps(["stdin", "a"]))
            (path,) = server.logs()
            await asyncio.to_thread(wait_until, lambda: len(read_log(path).steps) == 1,
                                    "the session stopped taking keys")
            await ws.close()
            return message.data

    assert json.loads(asyncio.run(visit())) == ["pong", "still there?"]
    (path,) = server.logs()
    wait_until(lambda: ended(path), "the session's log was not closed")
    status, console = server.stop()
    assert status == 0, console
    assert read_log(path).end["reason"] == "disconnected"
    assert_no_crash(server, console)
    assert console.count("\n") == len(server.console) + 2, console  # only the log's path and the stop line


@pytest.mark.parametrize("text", BAD_MESSAGES, ids=lambda text: text[:40] or "empty")  # "[" * 100_000: cut
def test_a_message_no_browser_sends_is_refused(text):
    assert browser_message(text) is None


def test_the_messages_the_page_sends():
    assert browser_message('["stdin", "a"]') == ("stdin", "a")
    assert browser_message('["resize", {"width": 120, "height": 40}]') == ("resize", (120, 40))
    assert browser_message('["ping", "17"]') == ("ping", "17")
    assert browser_message('["blur"]') == ("blur", None) and browser_message('["focus"]') == ("focus", None)
    assert terminal_size(MAX_CELLS, 1) == (MAX_CELLS, 1)
    assert terminal_size(MAX_CELLS + 1, 1) is None and terminal_size(0, 24) is None
