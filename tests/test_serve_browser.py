"""``tui-irl serve`` in a real browser: Debian's chromium driven by Playwright.

The browser is the system's (``.ci/run`` installs chromium with apt-get; Playwright never
downloads one). Each test runs its own server on a free port, so the tests run in parallel.
``TUI_IRL_SERVE_SCREENSHOT=docs/serve.png`` saves the first test's page as the README's picture.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pyte
import pytest
from playwright.sync_api import sync_playwright
from test_serve_exits import Server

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
    """A browser tab on the served page; it records what the app's websocket sends, and the
    terminal size the page asks for."""

    def __init__(self, browser, url: str, viewport: dict | None = None) -> None:
        self.page = browser.new_page(viewport=viewport or VIEWPORT)
        self.screen = bytearray()
        self.seen = 0
        self.size: tuple[int, int] | None = None
        self.page.on("websocket", self._opened)
        self.response = self.page.goto(url)

    def _opened(self, ws) -> None:
        ws.on("framereceived", self._received)
        ws.on("framesent", self._sent)

    def _received(self, payload) -> None:
        if isinstance(payload, bytes):  # the screen; text frames are the server's own (pong)
            self.screen += payload

    def _sent(self, payload) -> None:
        message = json.loads(payload)
        if message[0] == "resize":
            self.size = (message[1]["width"], message[1]["height"])

    def terminal_lines(self) -> list[str]:
        """The rows of the page's terminal: what the app has sent, played on a terminal of its size."""
        width, height = self.size or (80, 24)
        screen = pyte.Screen(width, height)
        pyte.ByteStream(screen).feed(bytes(self.screen))
        return screen.display

    def wait_for_app(self, text: str = "episode 1", timeout: float = 30.0) -> None:
        """Until the app has drawn ``text`` (by default the training screen's proposal line) since
        the last wait, and no longer."""
        wanted = text.encode()
        deadline = time.monotonic() + timeout
        while wanted not in self.screen[self.seen:] and time.monotonic() < deadline:
            self.page.wait_for_timeout(50)
        assert wanted in self.screen[self.seen:], f"the app never showed {text!r} in the page"
        self.seen = self.screen.index(wanted, self.seen) + len(wanted)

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


# --- study serve ------------------------------------------------------------------------------------
PROTOCOL = """
[study]
name = "web"
order = "fixed"
instructions = "Teach the robot to reach the goal."

[[conditions]]
name = "first"
preset = "fast"
episodes = 5

[[conditions]]
name = "second"
preset = "fast"
episodes = 5

[[questions]]
text = "How well did the robot learn?"
scale = [1, 5]
"""


@pytest.fixture
def study_serve(tmp_path):
    protocol = tmp_path / "web.toml"
    protocol.write_text(PROTOCOL)
    studies = tmp_path / "studies"
    servers = []

    def start(*options: str) -> Server:
        servers.append(Server(studies / "web", *options,
                              command=("study", "serve", str(protocol), "--studies-dir", str(studies))))
        return servers[-1]

    yield start
    for s in servers:
        s.stop()


def progress(server: Server, participant: str) -> dict:
    import json

    return json.loads((server.sessions / participant / "progress.json").read_text())


def test_a_study_visitor_is_a_participant_who_resumes_after_closing_the_tab(browser, study_serve):
    server = study_serve()
    visitor = Visitor(browser, server.url + "?participant=p1")
    visitor.wait_for_app("Instructions")
    visitor.press("Enter")
    visitor.wait_for_app("Condition 1 of 2")
    visitor.press("Enter")
    visitor.wait_for_app()
    visitor.press("a", 2)
    (path,) = (server.sessions / "p1").glob("*.jsonl")
    wait_until(lambda: steps_in(path) == 2)

    other = Visitor(browser, server.url + "?participant=p1")  # the same id cannot run twice at once
    assert other.response.status == 409
    assert "Participant p1 is taking part right now" in other.page.inner_text("h1")
    other.page.close()

    visitor.page.close()  # the participant's tab closes mid-condition
    wait_until(lambda: ended(path))
    log = read_log(path)
    assert log.end["reason"] == "disconnected" and len(log.steps) == 2
    assert log.header["study"]["participant"] == "p1" and log.header["study"]["condition"] == "first"
    wait_until(lambda: not (server.sessions / ".locks" / "p1.lock").exists(), what="the participant's lock stayed")
    wait_until(lambda: fetch(server.url + "?participant=p1")[0] == 200, what="the server still runs p1")
    first = progress(server, "p1")["sessions"][0]
    assert first["status"] == "todo"
    assert [i["reason"] for i in first["interrupted"]] == ["disconnected"]

    back = Visitor(browser, server.url + "?participant=p1")  # the next visit: the condition again
    back.wait_for_app("Instructions")
    back.press("Enter")
    back.wait_for_app("Welcome back")
    assert b"Condition 1 of 2" in back.screen
    back.press("Enter")
    back.wait_for_app()
    back.press("r")
    wait_until(lambda: len(list((server.sessions / "p1").glob("*.jsonl"))) == 2)
    (again,) = set((server.sessions / "p1").glob("*.jsonl")) - {path}
    wait_until(lambda: steps_in(again) == 1)
    assert read_log(again).header["study"]["condition"] == "first"
    back.page.close()


def test_a_study_visitor_who_leaves_is_asked_first_and_given_the_link_back(browser, study_serve):
    server = study_serve()
    visitor = Visitor(browser, server.url + "?participant=p1")
    visitor.wait_for_app("Instructions")
    visitor.press("q")
    visitor.wait_for_app("Leave the study?")
    comeback = "open this page again with participant id p1"  # how to come back, in the question
    deadline = time.monotonic() + 20
    words = lambda: " ".join(" ".join(visitor.terminal_lines()).replace("│", " ").split())  # noqa: E731
    while comeback not in words() and time.monotonic() < deadline:
        visitor.page.wait_for_timeout(50)  # the page's frames arrive while Playwright waits
    assert comeback in words()
    visitor.press("y")
    visitor.page.wait_for_selector("#ended", state="visible")
    link = visitor.page.locator("#resume a")
    assert link.inner_text() == link.get_attribute("href") == server.url + "?participant=p1"
    visitor.page.close()

    back = Visitor(browser, server.url + "?participant=p1")  # the link brings the participant back
    back.wait_for_app("Instructions")
    back.page.close()
    assert progress(server, "p1")["finished"] is None


def test_the_first_page_asks_for_the_participant_id(browser, study_serve):
    server = study_serve()
    visitor = Visitor(browser, server.url)
    assert visitor.response.status == 200
    # The id field takes the focus by itself (autofocus): wait for it, then type without a click.
    visitor.page.wait_for_function("document.activeElement && document.activeElement.id === 'participant'")
    visitor.page.keyboard.type("p2")
    visitor.press("Enter")
    visitor.wait_for_app("Instructions")
    assert visitor.page.url.endswith("/?participant=p2")
    wait_until(lambda: (server.sessions / ".locks" / "p2.lock").exists())
    status, text = fetch(server.url + "?participant=..%2Fx")
    assert status == 400 and "cannot be a participant id" in text
    visitor.page.close()


def test_two_visitors_at_once_for_the_last_session_one_gets_it_and_one_the_full_page(browser, serve):
    server = serve("--max-sessions", "1")
    pages = [browser.new_page(viewport=VIEWPORT) for _ in range(2)]
    for page in pages:  # both pages may be served before either session starts
        page.goto(server.url, wait_until="commit")
    full = []
    deadline = time.monotonic() + 30
    while len(full) != 1 and time.monotonic() < deadline:
        pages[0].wait_for_timeout(100)
        full = [p for p in pages if p.locator("h1", has_text="The server is full").count()]
    assert len(full) == 1, "not exactly one of the two visitors was told the server is full"
    wait_until(lambda: len(server.logs()) == 1)
    for page in pages:
        page.close()


# --- the first frame ----------------------------------------------------------------------------------
FIRST_FRAME = {"serve": ("", "episode 1", ("a accept", "r reject", "q quit")),
               "study serve": ("?participant=p1", "Instructions", ("start", "leave"))}
"""Per command: the page's query, what its first screen shows, and the keys its footer names."""


def footer_shows(visitor: Visitor, keys: tuple[str, ...]) -> bool:
    footer = visitor.terminal_lines()[-1]
    return all(key in footer for key in keys)


@pytest.mark.parametrize("viewport", [{"width": 800, "height": 500}, {"width": 1366, "height": 768}],
                         ids=lambda v: f"{v['width']}x{v['height']}")
@pytest.mark.parametrize("command", FIRST_FRAME)
def test_the_first_served_screen_shows_its_keys_before_any_key_is_pressed(browser, request, command, viewport):
    server = request.getfixturevalue("study_serve" if command == "study serve" else "serve")()
    query, first, keys = FIRST_FRAME[command]
    visitor = Visitor(browser, server.url + query, viewport)
    visitor.wait_for_app(first)
    deadline = time.monotonic() + 20
    while not footer_shows(visitor, keys) and time.monotonic() < deadline:
        visitor.page.wait_for_timeout(50)  # the page's frames arrive while Playwright waits
    assert footer_shows(visitor, keys), f"the footer is {visitor.terminal_lines()[-1].strip()!r} with no key pressed"
    assert visitor.size is not None and visitor.size[0] >= 80  # the page's own size, not the 80x24 default
    visitor.page.close()


# --- online recruitment, and the console of a served study ----------------------------------------------
ONLINE = """
[study]
name = "online"
order = "fixed"
instructions = "Teach the robot to reach the goal."

[study.completion]
url = "https://app.prolific.com/submissions/complete?cc=C0DE42"
code = "C0DE42"

[[conditions]]
name = "first"
preset = "fast"
episodes = 1
max_steps = 2

[[conditions]]
name = "second"
preset = "fast"
episodes = 1
max_steps = 2
"""


def through_a_condition(visitor: Visitor, then: str) -> None:
    """Accept the robot's moves until the condition's single short episode is over and ``then`` shows."""
    visitor.wait_for_app()
    deadline = time.monotonic() + 60
    while then.encode() not in visitor.screen[visitor.seen:] and time.monotonic() < deadline:
        visitor.press("a")
        visitor.page.wait_for_timeout(200)
    visitor.wait_for_app(then)


def test_an_online_participant_is_recorded_with_the_platforms_parameters_resumes_and_gets_the_completion_link(
        browser, tmp_path):
    protocol = tmp_path / "online.toml"
    protocol.write_text(ONLINE)
    studies = tmp_path / "studies"
    server = Server(studies / "online", "--id-param", "PROLIFIC_PID",
                    command=("study", "serve", str(protocol), "--studies-dir", str(studies)))
    try:
        address = server.url + "?PROLIFIC_PID=abc123&STUDY_ID=s1&SESSION_ID=x"
        visitor = Visitor(browser, address)
        visitor.wait_for_app("Instructions")
        visitor.press("Enter")
        visitor.wait_for_app("Condition 1 of 2")
        visitor.press("Enter")
        through_a_condition(visitor, "Condition 2 of 2")
        data = progress(server, "abc123")
        assert data["participant"] == "abc123"
        assert [v["query"] for v in data["visits"]] == [{"STUDY_ID": "s1", "SESSION_ID": "x"}]
        assert [s["status"] for s in data["sessions"]] == ["done", "todo"]

        # The researcher looks at the study while the participant runs: no wait, no failure.
        status = subprocess.run([sys.executable, "-m", "tui_irl", "study", "status", str(studies / "online")],
                                capture_output=True, text=True, timeout=60, env={**os.environ, "COLUMNS": "200"})
        assert status.returncode == 0, status.stderr
        assert "abc123" in status.stdout and "running now" in status.stdout

        visitor.page.close()  # the participant leaves before the second condition
        wait_until(lambda: fetch(address)[0] == 200, what="the participant was not let go")
        back = Visitor(browser, address.replace("SESSION_ID=x", "SESSION_ID=y"))  # the same id: resumes
        back.wait_for_app("Instructions")
        back.press("Enter")
        back.wait_for_app("Welcome back")
        assert b"Condition 2 of 2" in back.screen
        back.press("Enter")
        through_a_condition(back, "Thank you")
        back.wait_for_app("C0DE42")  # the thank-you page in the terminal gives the code and the address
        assert b"https://app.prolific.com/submissions/complete?cc=C0DE42" in back.screen
        back.press("Enter")  # the app ends; the page then links to the platform
        link = back.page.wait_for_selector("a#completion", timeout=30_000)
        assert link.get_attribute("href") == "https://app.prolific.com/submissions/complete?cc=C0DE42"
        assert back.page.inner_text("#code") == "C0DE42"
        data = progress(server, "abc123")
        assert data["finished"] is not None
        assert [v["query"]["SESSION_ID"] for v in data["visits"]] == ["x", "y"]

        status_code, text = fetch(server.url + "?PROLIFIC_PID=..%2Fx&STUDY_ID=s1")
        assert status_code == 400 and "cannot be a participant id" in text
        back.page.close()
    finally:
        _, console = server.stop()
    events = [line.split(" ", 3)[3] for line in console.splitlines() if line.startswith("tui-irl serve: ")
              and line[15:17].isdigit()]
    assert events == [
        "abc123 arrived (STUDY_ID=s1; SESSION_ID=x): a new participant",
        "abc123 started the study (order: first → second)",
        "abc123 finished condition 1 of 2 (first)",
        "abc123 left at condition 2 of 2 (second); the same id resumes there",
        "abc123 came back (STUDY_ID=s1; SESSION_ID=y), at condition 2 of 2 (second)",
        "abc123 finished condition 2 of 2 (second)",
        "abc123 finished the study",
    ], console
