"""The app served to a browser, without the browser: the web driver's protocol on a pipe, the
glyphs the browser's font draws, and the serve command's options."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import time
from pathlib import Path

import matplotlib
import pytest
from fontTools.ttLib import TTFont
from rich.cells import cell_len

from tui_irl.app.app import make_app
from tui_irl.app.served import GLYPHS, in_browser
from tui_irl.cli.common import config_from_args
from tui_irl.cli.parser import build_parser as _parser
from tui_irl.cli.serve import train_argv
from tui_irl.session import SessionConfig, read_log, verify
from tui_irl.web.server import page_url

from conftest import run_until

WEB_DRIVER = "textual.drivers.web_driver:WebDriver"  # what textual-serve sets for the app it runs
QUIT = json.dumps({"type": "quit"}).encode()  # textual-serve's word to the app: the websocket closed


def packet(kind: bytes, payload: bytes) -> bytes:
    return kind + len(payload).to_bytes(4, "big") + payload


class ServedApp:
    """``tui-irl train`` run as textual-serve runs it: web driver, packets on stdin and stdout."""

    def __init__(self, sessions: Path, *args: str) -> None:
        env = {**os.environ, "TEXTUAL_DRIVER": WEB_DRIVER, "COLUMNS": "100", "ROWS": "30"}
        self.proc = subprocess.Popen([sys.executable, "-m", "tui_irl", "train", "--sessions-dir", str(sessions), *args],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                                     bufsize=0)
        self.screen = b""
        self.started = False

    def _read(self, n: int, deadline: float) -> bytes:
        """``n`` bytes of the app's output (fewer if it ends, or at the deadline)."""
        data = b""
        while len(data) < n and select.select([self.proc.stdout], [], [], max(0.0, deadline - time.monotonic()))[0]:
            chunk = os.read(self.proc.stdout.fileno(), n - len(data))
            if not chunk:
                break
            data += chunk
        return data

    def read_until(self, text: bytes, timeout: float = 30.0) -> None:
        """Read the app's screen packets until ``text`` has been drawn (at most ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        if not self.started:  # the web driver's greeting comes first
            greeting = b""
            while not greeting.endswith(b"__GANGLION__\n") and (byte := self._read(1, deadline)):
                greeting += byte
            assert greeting.endswith(b"__GANGLION__\n"), f"the app did not start: {greeting!r}"
            self.started = True
        while text not in self.screen and time.monotonic() < deadline:
            head = self._read(5, deadline)
            if len(head) < 5:
                break
            payload = self._read(int.from_bytes(head[1:], "big"), deadline)
            if head[:1] == b"D":
                self.screen += payload
        assert text in self.screen, f"the app never drew {text!r}"

    def send(self, kind: bytes, payload: bytes) -> None:
        self.proc.stdin.write(packet(kind, payload))
        self.proc.stdin.flush()

    def finish(self) -> tuple[int, str]:
        """Read the screen to its end (the app's exit), then its exit status and standard error."""
        while self.proc.stdout.read(65536):
            pass
        return self.proc.wait(timeout=30), self.proc.stderr.read().decode()


def wait_for_steps(app: ServedApp, path: Path, n: int) -> None:
    """Until the log at ``path`` holds ``n`` steps (at most 20 s, and no longer than the app runs)."""
    deadline = time.monotonic() + 20
    while len(read_log(path).steps) < n and time.monotonic() < deadline and app.proc.poll() is None:
        time.sleep(0.05)
    assert len(read_log(path).steps) == n, f"the log does not hold {n} steps"


@pytest.fixture
def served(tmp_path):
    """Start served apps (logs in ``tmp_path``); any still running at the end is killed."""
    apps: list[ServedApp] = []

    def start(*args: str) -> ServedApp:
        apps.append(ServedApp(tmp_path, *args))
        return apps[-1]

    yield start
    for app in apps:
        if app.proc.poll() is None:
            app.proc.kill()
            app.proc.wait()


def test_a_served_app_starts_without_a_terminal_and_closes_its_log_when_the_browser_goes(tmp_path, served):
    app = served("--seed", "3")
    app.read_until(b"episode 1")
    screen = app.screen.decode()
    assert "‖ 10/s" in screen and "⏸" not in screen  # auto-run's pause sign, in the browser's font
    for _ in range(3):
        app.send(b"D", b"a")
    (path,) = tmp_path.glob("*.jsonl")
    wait_for_steps(app, path, 3)
    app.send(b"M", QUIT)
    status, err = app.finish()
    assert status == 0, err
    assert f"session log: {path}" in err  # on the server's console; stdout is the browser's screen
    log = read_log(path)
    assert [r["decision"] for r in log.steps] == ["accept"] * 3
    assert log.end["reason"] == "disconnected"
    assert verify(log).ok


def test_a_served_app_opens_no_pygame_window_on_the_server(served):
    app = served("--seed", "6")
    app.read_until(b"episode 1")
    app.send(b"D", b"w")
    app.read_until(b"pygame window does")  # a notice (wrapped in its toast), no window on the server
    app.send(b"M", QUIT)
    status, err = app.finish()
    assert status == 0, err


@pytest.mark.parametrize("when", ["before it starts", "as it starts", "input ends at once"])
def test_a_served_app_whose_browser_leaves_during_start_up_closes_its_log_as_disconnected(tmp_path, served, when):
    """textual-serve's quit (or the end of the input) before the first screen is up."""
    app = served("--seed", "5")
    if when == "input ends at once":
        app.proc.stdin.close()
    else:
        if when == "as it starts":
            app.read_until(b"")  # the web driver's greeting: the app is starting its screen
        app.send(b"M", QUIT)
    status, err = app.finish()
    assert status == 0, err
    assert "crashed" not in err and "Traceback" not in err
    (path,) = tmp_path.glob("*.jsonl")
    assert read_log(path).end["reason"] == "disconnected"
    assert not list(tmp_path.glob("*.traceback.txt"))


@pytest.mark.parametrize("gone", ["input ends", "output fails"])
def test_a_served_app_whose_server_is_gone_closes_its_log(tmp_path, served, gone):
    """A killed server: the app's input ends, or a write to its output fails (whichever comes first)."""
    app = served("--seed", "4")
    app.read_until(b"episode 1")
    app.send(b"D", b"a")
    (path,) = tmp_path.glob("*.jsonl")
    wait_for_steps(app, path, 1)
    if gone == "input ends":
        app.proc.stdin.close()
        status, err = app.finish()
        assert status == 0, err
    else:
        app.proc.stdout.close()  # nothing reads the app's output any more; its input stays open
        app.proc.stderr.close()
        app.send(b"D", b"r")  # a key: the app draws its answer, and that write fails (EPIPE)
        app.proc.wait(timeout=30)
    log = read_log(path)
    assert log.end["reason"] == "disconnected" and log.steps[0]["decision"] == "accept"
    assert verify(log).ok
    assert not list(tmp_path.glob("*.traceback.txt"))


def test_a_served_app_ignores_a_terminal_size_no_browser_sends(tmp_path, served):
    app = served("--seed", "8")
    app.read_until(b"episode 1")
    sizes = (('"x"', "30"), ("1e400", "30"), ("100", "-5"), ("100000000", "9"), ("true", "9"))
    for n, (width, height) in enumerate(sizes, start=1):
        app.send(b"M", f'{{"type": "resize", "width": {width}, "height": {height}}}'.encode())
        app.send(b"D", b"a")
        (path,) = tmp_path.glob("*.jsonl")
        wait_for_steps(app, path, n)  # drawn at a size it cannot take, the app would end before the key
    app.send(b"M", QUIT)
    status, err = app.finish()
    assert status == 0, err
    assert read_log(path).end["reason"] == "disconnected"


def test_without_a_terminal_and_not_served_train_still_refuses(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "TEXTUAL_DRIVER"}
    done = subprocess.run([sys.executable, "-m", "tui_irl", "train", "--sessions-dir", str(tmp_path)],
                          capture_output=True, text=True, stdin=subprocess.DEVNULL, env=env, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == "tui-irl: error: the app needs a terminal; use --headless in scripts"


# --- glyphs -----------------------------------------------------------------------------------------
BROWSER_FONT = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
"""Debian's default monospace font (matplotlib carries a copy, so the test needs no system font)."""


def drawn_by_xterm(ch: str) -> bool:
    """xterm.js draws box drawing and block elements itself, whatever the font."""
    return 0x2500 <= ord(ch) <= 0x259F


def test_every_fallback_is_as_wide_as_its_glyph_and_in_the_browser_font():
    font = TTFont(BROWSER_FONT).getBestCmap()
    for code, text in GLYPHS.items():
        assert cell_len(text) == cell_len(chr(code)), chr(code)
        assert all(ord(c) in font or drawn_by_xterm(c) or c == " " for c in text), chr(code)
    assert in_browser("auto ⏸ 10/s ⠿⣿") == "auto ‖ 10/s ██"


async def screen_glyphs(pilot) -> set[str]:
    await pilot.pause(0.3)
    return {ch for strip in pilot.app.screen._compositor.render_strips() for ch in strip.text}


async def test_every_glyph_the_app_shows_is_drawn_by_the_browser(tmp_path):
    """Train (narrow and wide, with charts), help, the command palette, the summary and the sessions list."""
    config = SessionConfig(episodes=3, teacher="oracle", seed=2, alpha=0.5)
    app = make_app(config, sessions_dir=tmp_path)
    seen: set[str] = set()
    async with app.run_test(size=(150, 45)) as pilot:
        seen |= await screen_glyphs(pilot)
        await pilot.press("h", "space")
        await run_until(pilot, lambda: app.controller.session.finished)
        seen |= await screen_glyphs(pilot)  # the summary over the board with values, curves drawn
        await pilot.press("c")
        await pilot.press("question_mark")
        seen |= await screen_glyphs(pilot)
        await pilot.press("escape", "ctrl+p")
        seen |= await screen_glyphs(pilot)
        await pilot.press("escape", "s")
        seen |= await screen_glyphs(pilot)
        await pilot.resize_terminal(80, 24)
        await pilot.press("escape")
        seen |= await screen_glyphs(pilot)
    assert_browser_draws(seen)
    assert any(0x2800 <= ord(ch) <= 0x28FF for ch in seen)  # the charts were drawn (in braille)


def assert_browser_draws(seen: set[str]) -> None:
    font = TTFont(BROWSER_FONT).getBestCmap()
    shown = set(in_browser("".join(seen)))
    missing = sorted(ch for ch in shown if not (ch.isascii() or ord(ch) in font or drawn_by_xterm(ch)))
    assert not missing, f"glyphs the browser's monospace font lacks: {missing}"


async def test_every_glyph_of_a_study_is_drawn_by_the_browser(tmp_path):
    """Consent, instructions, break, the training screen, the questionnaire, thank-you."""
    from tui_irl.app.study import StudyApp, StudyTrainScreen, ThankYouScreen
    from tui_irl.session.study import Study, load_protocol

    (tmp_path / "s.toml").write_text(
        '[study]\nname = "g"\norder = "fixed"\ninstructions = "Teach it."\nconsent = "Agree?"\n'
        '[[conditions]]\nname = "c"\npreset = "fast"\nepisodes = 1\nmax_steps = 3\n'
        '[[questions]]\ntext = "How well?"\nscale = [1, 5]\n')
    person = Study(load_protocol(tmp_path / "s.toml"), tmp_path / "studies").participant("p1")
    app = StudyApp(person, lambda entry: 5)
    seen: set[str] = set()
    async with app.run_test(size=(100, 30)) as pilot:
        for key in ("y", "enter", "enter"):  # consent, instructions, the break before the condition
            seen |= await screen_glyphs(pilot)
            await pilot.press(key)
        await run_until(pilot, lambda: isinstance(app.screen, StudyTrainScreen))
        while isinstance(app.screen, StudyTrainScreen):
            seen |= await screen_glyphs(pilot)
            await pilot.press("a")
        seen |= await screen_glyphs(pilot)  # the questionnaire
        await pilot.press("4")
        await run_until(pilot, lambda: isinstance(app.screen, ThankYouScreen))
        seen |= await screen_glyphs(pilot)
    person.close()
    assert "⏎" in seen  # the footer's enter key, among others
    assert_browser_draws(seen)


# --- the serve command's options --------------------------------------------------------------------
def test_serve_passes_its_train_options_on_to_every_session():
    options = ["--preset", "paper-sarsa", "--teacher", "noisy:0.1", "--alpha", "0.25", "--hazards",
               "--name", "lab", "--size", "5", "--goal", "3,3"]
    served = _parser().parse_args(["serve", "--port", "0", "--max-sessions", "3", *options])
    argv = train_argv(served)
    assert not any(a.startswith(("--port", "--max-sessions", "--host")) for a in argv)
    trained = _parser().parse_args(["train", *argv, "--seed", "9"])
    served.seed = 9
    assert config_from_args(trained) == config_from_args(served)


@pytest.mark.parametrize(("options", "message"), [
    (["--port", "70000"], "argument --port: must be at most 65535, not 70000"),
    (["--max-sessions", "0"], "argument --max-sessions: must be at least 1, not 0"),
    (["--host", " "], "argument --host: must not be empty"),
    (["--episodes", "0"], None),
])
def test_bad_serve_options_are_one_line_errors(tmp_path, options, message):
    done = subprocess.run([sys.executable, "-m", "tui_irl", "serve", "--sessions-dir", str(tmp_path), *options],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    if message:
        assert f"error: {message}" in done.stderr


def test_a_port_in_use_is_a_one_line_error(tmp_path):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([sys.executable, "-m", "tui_irl", "serve", "--port", str(port),
                               "--sessions-dir", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.startswith(f"tui-irl: error: cannot listen on 127.0.0.1 port {port}: ")
    assert len(done.stderr.strip().splitlines()) == 1


def test_the_url_to_open():
    import socket

    assert page_url("127.0.0.1", 8000) == "http://127.0.0.1:8000/"
    assert page_url("::1", 8000) == "http://[::1]:8000/"
    assert page_url("0.0.0.0", 80) == f"http://{socket.gethostname()}:80/"
    assert page_url("lab.example.org", 9000) == "http://lab.example.org:9000/"


@pytest.mark.parametrize(("options", "message"), [
    (["missing.toml"], "missing.toml: cannot read: No such file or directory"),
    (["{protocol}", "--max-sessions", "-1"], "argument --max-sessions: must be at least 1, not -1"),
])
def test_bad_study_serve_options_are_one_line_errors(tmp_path, options, message):
    protocol = tmp_path / "p.toml"
    protocol.write_text('[study]\nname = "p"\ninstructions = "x"\n[[conditions]]\nname = "c"\n')
    argv = [o.format(protocol=protocol) for o in options]
    done = subprocess.run([sys.executable, "-m", "tui_irl", "study", "serve", *argv, "--port", "0",
                           "--studies-dir", str(tmp_path / "studies")],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and f"error: {message}" in done.stderr
