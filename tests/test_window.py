"""The pygame window, run with SDL's dummy video driver: pixels, keys, failures, snapshots."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from tui_irl.analysis.snapshot import png_bytes, read_png
from tui_irl.app.app import make_app, make_replay_app
from tui_irl.core.draw import BLACK, BLUE, GREEN, MAGENTA, ORANGE
from tui_irl.core.layout import Layout
from tui_irl.session import SessionConfig, read_log
from tui_irl.window.client import WindowClient, unavailable
from tui_irl.window.protocol import state_message

from conftest import run_logged, run_until

os.environ["SDL_VIDEODRIVER"] = "dummy"


def pixel(image: np.ndarray, cell: tuple[int, int], size: int, dy: float = 0.5, dx: float = 0.5) -> tuple:
    return tuple(int(v) for v in image[int((cell[0] + dy) * size), int((cell[1] + dx) * size)])


def test_render_draws_the_study_view_scaled_to_the_window():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    from tui_irl.window.process import render

    pygame.display.init()
    try:
        surface = pygame.display.set_mode((500, 400))  # 4x4 cells of 100 px fit, centred
        render(pygame, surface, state_message(Layout(), (3, 0), 3, False))
        image = pygame.surfarray.array3d(surface).swapaxes(0, 1)
        left = 50  # (500 - 400) / 2

        def at(r, c, dy=0.5, dx=0.5):
            return tuple(int(v) for v in image[int((r + dy) * 100), left + int((c + dx) * 100)])

        assert at(3, 0) == BLUE  # the robot's cell centre
        assert at(2, 2) == GREEN and at(1, 2) == BLACK and at(3, 2) == BLACK
        assert at(3, 0, dx=0.85) == ORANGE  # a greedy RIGHT: the arrow right of the robot
        assert at(3, 0, dx=0.15) != ORANGE
        render(pygame, surface, state_message(Layout(), (3, 0), 0, True))  # an exploring UP
        image = pygame.surfarray.array3d(surface).swapaxes(0, 1)
        assert at(3, 0, dy=0.1) == MAGENTA and at(3, 0, dy=0.9) != MAGENTA
    finally:
        pygame.display.quit()


def wait(predicate, limit: float = 20.0):
    deadline = time.monotonic() + limit
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert predicate(), "timed out"


def test_the_window_process_draws_what_it_is_sent(tmp_path):
    messages = []
    client = WindowClient(messages.append)
    client.open()
    try:
        client.show(state_message(Layout(), (0, 3), 1, False, title="test", cell_size=40))
        wait(lambda: {"type": "ready"} in messages)
        target = tmp_path / "window.png"
        client.command({"type": "save", "path": str(target)})
        wait(lambda: any(m.get("type") == "saved" for m in messages))
        import pygame

        image = pygame.surfarray.array3d(pygame.image.load(str(target))).swapaxes(0, 1)
        assert image.shape == (160, 160, 3)  # 4 cells of the layout's 40 px
        assert pixel(image, (0, 3), 40) == BLUE
        assert pixel(image, (2, 2), 40) == GREEN
        assert pixel(image, (0, 3), 40, dy=0.85) == ORANGE  # DOWN
    finally:
        client.close()


def notices(app) -> list[str]:
    return [n.message for n in app._notifications]


async def test_the_windows_keys_decide_through_the_same_call(sessions):
    app = make_app(SessionConfig(seed=3, episodes=5), sessions_dir=sessions, window=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: app.window is not None and app.window.alive)
        session = app.controller.session
        first = session.propose()
        app.window.command({"type": "key", "key": "a"})  # as if pressed in the window
        await run_until(pilot, lambda: session.step_count == 1)
        app.window.command({"type": "key", "key": "r"})
        await run_until(pilot, lambda: session.step_count == 2)
        await pilot.press("q")
    steps = read_log(app.controller.log_path).steps
    assert [(s["decision"], s["who"]) for s in steps] == [("accept", "human"), ("reject", "human")]
    assert steps[0]["state"] == first.state and steps[0]["response_ms"] is not None


async def test_a_killed_window_leaves_the_session_running(sessions):
    app = make_app(SessionConfig(seed=3, episodes=5), sessions_dir=sessions, window=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: app.window is not None and app.window.alive)
        app.window.proc.kill()
        await run_until(pilot, lambda: app.window is None)
        assert any("stopped; the session goes on" in n for n in notices(app))
        await pilot.press("a")
        assert app.controller.session.step_count == 1
        await pilot.press("w")  # the key opens it again
        await run_until(pilot, lambda: app.window is not None and app.window.alive)
        app.window.command({"type": "key", "key": "escape"})  # the person closes it
        await run_until(pilot, lambda: app.window is None)
        assert any("was closed; w opens it again" in n for n in notices(app))
        await pilot.press("a")
        assert app.controller.session.step_count == 2


async def test_no_display_is_a_notice_and_the_session_goes_on(sessions, monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(name, raising=False)
    app = make_app(SessionConfig(seed=3, episodes=5), sessions_dir=sessions, window=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert app.window is None
        assert any("no display" in n and "the session goes on" in n for n in notices(app))
        await pilot.press("a")
        assert app.controller.session.step_count == 1


def test_without_pygame_the_reason_names_it(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pygame" else real(name, *a))
    assert "needs pygame (pip install pygame)" in unavailable()


def test_the_window_process_reports_a_missing_pygame():
    code = ("import sys; sys.modules['pygame'] = None\n"
            "from tui_irl.window.process import main\nsys.exit(main())")
    done = subprocess.run([sys.executable, "-c", code], input="", capture_output=True, text=True, timeout=60)
    assert done.returncode == 3
    assert '"error"' in done.stdout and "pygame is not installed" in done.stdout


def test_sdl_failing_is_an_error_message_not_a_traceback():
    env = {**os.environ, "SDL_VIDEODRIVER": "no-such-driver"}
    line = state_message(Layout(), (0, 0), None, False)
    import json

    done = subprocess.run([sys.executable, "-m", "tui_irl.window.process"], input=json.dumps(line) + "\n",
                          capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 3
    assert "the window cannot open" in done.stdout and "Traceback" not in done.stderr


async def test_the_window_follows_a_replay(sessions, tmp_path):
    log = read_log(run_logged(SessionConfig(teacher="oracle", alpha=0.5, episodes=3, seed=1), sessions))
    app = make_replay_app(log, window=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await run_until(pilot, lambda: app.window is not None and app.window.alive)
        for _ in range(4):
            await pilot.press("right")
        screen = app.main_screen
        robot = log.config.layout.cell(screen.timeline.robot(4))
        messages = []
        original = app.window.on_message
        app.window.on_message = lambda m: (messages.append(m), original(m))
        target = tmp_path / "replay.png"
        app.window.command({"type": "save", "path": str(target)})
        await run_until(pilot, lambda: any(m.get("type") == "saved" for m in messages))
        import pygame

        image = pygame.surfarray.array3d(pygame.image.load(str(target))).swapaxes(0, 1)
        assert pixel(image, robot, 100) == BLUE


def test_png_round_trip():
    image = np.random.default_rng(0).integers(0, 256, size=(7, 9, 3), dtype=np.uint8)
    assert np.array_equal(read_png(png_bytes(image)), image)


def test_snapshot_command_saves_a_logged_state(sessions, tmp_path):
    log = read_log(run_logged(SessionConfig(teacher="oracle", alpha=0.5, episodes=3, seed=1), sessions))
    from tui_irl.session.timeline import Timeline

    tl = Timeline(log)
    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
    done = subprocess.run([sys.executable, "-m", "tui_irl", "window", "--snapshot", "s.png", str(log.path),
                           "--frame", "6", "--cell-size", "50"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    image = read_png((tmp_path / "s.png").read_bytes())
    assert image.shape == (200, 200, 3)
    assert pixel(image, log.config.layout.cell(tl.robot(6)), 50) == BLUE
    again = subprocess.run([sys.executable, "-m", "tui_irl", "window", "--snapshot", "s.png", str(log.path)],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "exists already; add --force" in again.stderr
    bad = subprocess.run([sys.executable, "-m", "tui_irl", "window", "--snapshot", "t.png", str(log.path),
                          "--frame", "99999"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--frame must be between 0 and" in bad.stderr


def test_the_window_draws_the_heat_map_and_skips_arrows_where_actions_tie(tmp_path):
    messages = []
    client = WindowClient(messages.append)
    client.open()
    try:
        values = [float(s) for s in range(16)]
        policy = [None] * 16
        policy[0] = 3  # RIGHT in (0,0); every other cell ties
        client.show(state_message(Layout(), (3, 3), None, False, values=values, policy=policy, cell_size=40))
        target = tmp_path / "heat.png"
        client.command({"type": "save", "path": str(target)})
        wait(lambda: any(m.get("type") == "saved" for m in messages))
        assert not any(m.get("type") == "error" for m in messages)
        import pygame

        image = pygame.surfarray.array3d(pygame.image.load(str(target))).swapaxes(0, 1)
        from tui_irl.core.draw import POLICY, WHITE

        assert pixel(image, (0, 0), 40, dx=0.75) == POLICY  # the greedy arrow
        assert pixel(image, (0, 1), 40, dx=0.75) != POLICY  # a tie: no arrow
        assert pixel(image, (3, 1), 40, dy=0.1) != WHITE  # a high value: tinted green
    finally:
        client.close()
