"""``tui-irl serve`` in a real browser: Debian's chromium driven by Playwright.

The browser is the system's (``.ci/run`` installs chromium with apt-get; Playwright never
downloads one). Each test runs its own server on a free port, so the tests run in parallel.
``TUI_IRL_SERVE_SCREENSHOT=docs/serve.png`` saves the first test's page as the README's picture.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from playwright.sync_api import sync_playwright

from tui_irl.session import read_log, verify

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic"]
VIEWPORT = {"width": 1200, "height": 720}


@pytest.fixture(scope="module")
def browser():
    assert shutil.which(CHROMIUM), "chromium is needed for this test (.ci/run installs it with apt-get)"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


class Server:
    """``tui-irl serve`` on a free port, stopped (with Ctrl-C) at the end of the test."""

    def __init__(self, sessions: Path, *options: str) -> None:
        self.sessions = sessions
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tui_irl", "serve", "--port", "0", "--sessions-dir", str(sessions), *options],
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
    servers = []

    def start(*options: str) -> Server:
        servers.append(Server(tmp_path / "sessions", *options))
        return servers[-1]

    yield start
    for s in servers:
        s.stop()


class Visitor:
    """A browser tab on the served page; it records what the app's websocket sends."""

    def __init__(self, browser, url: str) -> None:
        self.page = browser.new_page(viewport=VIEWPORT)
        self.screen = bytearray()
        self.page.on("websocket", lambda ws: ws.on("framereceived", self._received))
        self.response = self.page.goto(url)

    def _received(self, payload) -> None:
        self.screen += payload if isinstance(payload, bytes) else payload.encode()

    def wait_for_app(self, timeout: float = 30.0) -> None:
        """Until the training screen has been drawn (its proposal line), and no longer."""
        deadline = time.monotonic() + timeout
        while b"episode 1" not in self.screen and time.monotonic() < deadline:
            self.page.wait_for_timeout(50)
        assert b"episode 1" in self.screen, "the app never showed in the page"

    def press(self, key: str, times: int = 1) -> None:
        for _ in range(times):
            self.page.keyboard.press(key)


def wait_until(condition, timeout: float = 30.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert condition(), what


def steps_in(path: Path) -> int:
    return len(read_log(path).steps)


def ended(path: Path) -> bool:
    return read_log(path).end is not None


def test_keys_work_without_a_click_and_the_log_verifies(browser, serve):
    server = serve("--seed", "7", "--episodes", "20")
    visitor = Visitor(browser, server.url)
    visitor.wait_for_app()
    focused = visitor.page.evaluate("document.activeElement.classList.contains('xterm-helper-textarea')")
    assert focused, "the terminal does not hold the keyboard focus"
    visitor.press("a", 6)  # no click anywhere first
    (path,) = server.logs()
    wait_until(lambda: steps_in(path) == 6, what="the six accepts did not reach the log")
    visitor.page.wait_for_timeout(300)  # the screen catches up with the last step
    picture = os.environ.get("TUI_IRL_SERVE_SCREENSHOT")
    if picture:
        visitor.page.screenshot(path=picture)
    visitor.page.close()  # the tab is closed
    wait_until(lambda: ended(path), what="the log was not closed after the tab was")
    log = read_log(path)
    assert [r["decision"] for r in log.steps] == ["accept"] * 6
    assert {r["who"] for r in log.steps} == {"human"}
    assert log.header["seed"] == 7
    assert log.end["reason"] == "disconnected"
    assert verify(log).ok
    done = subprocess.run([sys.executable, "-m", "tui_irl", "replay", "--verify", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    status, console = server.stop()
    assert status == 0
    assert f"session log: {path}" in console
    assert "only this machine can open it" in console


def test_two_pages_at_once_are_two_sessions_with_two_logs(browser, serve):
    server = serve("--preset", "fast")
    first, second = Visitor(browser, server.url), Visitor(browser, server.url)
    first.wait_for_app()
    second.wait_for_app()
    wait_until(lambda: len(server.logs()) == 2, what="two pages did not make two logs")
    first.press("a", 2)
    second.press("r", 3)
    wait_until(lambda: sorted(steps_in(p) for p in server.logs()) == [2, 3], what="the keys did not reach both logs")
    first.page.close()
    second.page.close()
    wait_until(lambda: all(ended(p) for p in server.logs()))
    logs = {tuple(r["decision"] for r in read_log(p).steps): read_log(p) for p in server.logs()}
    assert set(logs) == {("accept", "accept"), ("reject",) * 3}  # each tab's keys in its own log
    assert all(log.header["config"]["preset"] == "fast" for log in logs.values())
    assert {log.end["reason"] for log in logs.values()} == {"disconnected"}


def fetch(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode()


def test_a_full_server_says_so_and_takes_the_next_visitor_when_a_session_ends(browser, serve):
    server = serve("--max-sessions", "1")
    first = Visitor(browser, server.url)
    first.wait_for_app()
    status, text = fetch(server.url)
    assert status == 503 and "The server is full" in text
    second = Visitor(browser, server.url)  # the page answers at once; it does not hang
    assert second.response.status == 503
    assert "The server is full" in second.page.inner_text("h1")
    assert "Every session this server runs at once is taken (it runs at most 1)" in second.page.inner_text("main")
    first.press("q")  # the first visitor quits: the log says so, the slot is free again
    (path,) = server.logs()
    wait_until(lambda: ended(path))
    assert read_log(path).end["reason"] == "quit"
    wait_until(lambda: fetch(server.url)[0] == 200, what="the slot did not become free")
    second.page.reload()
    second.wait_for_app()
    wait_until(lambda: len(server.logs()) == 2)


def test_stopping_the_server_closes_every_open_session(browser, serve):
    server = serve()
    visitor = Visitor(browser, server.url)
    visitor.wait_for_app()
    visitor.press("a")
    (path,) = server.logs()
    wait_until(lambda: steps_in(path) == 1)
    status, console = server.stop()
    assert status == 0, console
    log = read_log(path)
    assert log.end["reason"] == "interrupted" and len(log.steps) == 1
    assert verify(log).ok
    visitor.page.wait_for_selector("#ended", state="visible")  # the page says the session has ended
