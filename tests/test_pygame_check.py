"""A broken pygame (the pygame / pygame-ce clash) is reported clearly, with the fix."""

from __future__ import annotations

import importlib.machinery
import json
import os
import subprocess
import sys
import threading
import types

from tui_irl.window.client import WindowClient
from tui_irl.window.pygame_check import FIX, module_problem, spec_problem


def _broken_pygame(tmp_path):
    """A pygame package whose import fails half-way, as after uninstalling pygame-ce over pygame."""
    pkg = tmp_path / "pygame"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from pygame.base import *  # the compiled base module is gone\n")
    return str(tmp_path)


def _says_broken_with_the_fix(message: str) -> None:
    assert "pygame is installed but broken" in message
    assert "pygame-ce" in message
    assert FIX in message
    assert "pygame.base" in message  # what went wrong, for the curious


def test_the_window_process_reports_a_broken_pygame(tmp_path):
    env = {**os.environ, "PYTHONPATH": _broken_pygame(tmp_path), "SDL_VIDEODRIVER": "dummy"}
    out = subprocess.run([sys.executable, "-m", "tui_irl.window.process"], input=b"", capture_output=True,
                         env=env, timeout=60)
    assert out.returncode == 3
    messages = [json.loads(line) for line in out.stdout.splitlines()]
    assert [m["type"] for m in messages] == ["error"]
    _says_broken_with_the_fix(messages[0]["message"])
    assert b"Traceback" not in out.stderr


def test_the_app_side_hears_the_broken_pygame_as_an_error_message(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", _broken_pygame(tmp_path))
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    got, done = [], threading.Event()

    def hear(msg):
        got.append(msg)
        done.set()

    client = WindowClient(hear)
    client.open()
    try:
        assert done.wait(60)
    finally:
        client.close()
    assert got[0]["type"] == "error"
    _says_broken_with_the_fix(got[0]["message"])


def test_a_pygame_folder_without_init_is_named_broken(tmp_path):
    (tmp_path / "pygame" / "_sdl2").mkdir(parents=True)  # what an uninstall leaves behind
    spec = importlib.machinery.PathFinder.find_spec("pygame", [str(tmp_path)])
    assert spec is not None  # Python would import it as an empty namespace package
    message = spec_problem(spec)
    assert message is not None and "no __init__.py" in message and FIX in message


def test_a_real_pygame_is_not_named_broken():
    import pygame

    spec = importlib.machinery.PathFinder.find_spec("pygame")
    assert spec_problem(spec) is None
    assert module_problem(pygame) is None
    assert module_problem(types.ModuleType("pygame")) is not None
