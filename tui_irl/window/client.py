"""The app's side of the window: start the process, feed it states, hear its keys.

Nothing here ever waits for the window: a sender thread writes the latest state (older ones are
dropped if the window is slow), and a reader thread hands every message from the window to a
callback — from that thread, so the callback must be thread-safe (the app posts a message).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import IO

from tui_irl.window.protocol import encode
from tui_irl.window.pygame_check import broken, spec_problem


def unavailable() -> str | None:
    """Why the window cannot open here, or None if it can try.

    Without pygame, or on Linux with no display to draw on (over SSH, say), the window is not
    even started, and the person gets this reason as a notice.
    """
    try:
        spec = importlib.util.find_spec("pygame")
    except (ImportError, ValueError) as exc:
        return broken(f"{type(exc).__name__}: {exc}")
    if spec is None:
        return "the pygame window needs pygame (pip install pygame)"
    problem = spec_problem(spec)
    if problem:
        return problem
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("SDL_VIDEODRIVER")
    ):
        return "no display to open the pygame window on (DISPLAY is not set; over SSH?)"
    return None


class WindowClient:
    """One window process.

    Args:
        on_message: called with every message the window sends (see
            :mod:`tui_irl.window.protocol`), from the reader thread; ``{"type": "gone"}`` when the
            process ended without saying why.
    """

    def __init__(self, on_message: Callable[[dict], object]) -> None:
        self.on_message = on_message
        self.proc: subprocess.Popen[bytes] | None = None
        self._latest: bytes | None = None
        self._queue: list[bytes] = []
        self._wake = threading.Condition()
        self._stopping = False

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def open(self) -> None:
        """Start the window process.

        Raises:
            OSError: if the process cannot start.
        """
        env = {**os.environ, "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
        self.proc = proc = subprocess.Popen(
            [sys.executable, "-m", "tui_irl.window.process"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
        )
        if proc.stdin is None or proc.stdout is None:  # never: both are pipes (the type cannot say so)
            raise OSError("the window process has no pipes")
        threading.Thread(target=self._read, args=(proc, proc.stdout), daemon=True, name="window-reader").start()
        threading.Thread(target=self._write, args=(proc.stdin,), daemon=True, name="window-writer").start()

    def show(self, state: dict) -> None:
        """Have the window draw ``state`` (replacing any state not yet sent)."""
        with self._wake:
            self._latest = encode(state)
            self._wake.notify()

    def command(self, message: dict) -> None:
        """Send a ``key`` or ``save`` message (after the states before it)."""
        with self._wake:
            self._queue.append(encode(message))
            self._wake.notify()

    def close(self) -> None:
        """Close the window (its process ends when its input closes)."""
        with self._wake:
            self._stopping = True
            self._wake.notify()
        proc = self.proc
        if proc is not None and proc.stdin is not None:
            try:
                proc.stdin.close()
            except OSError:
                pass
            try:
                proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                proc.kill()

    def _write(self, stdin: IO[bytes]) -> None:
        while True:
            with self._wake:
                while self._latest is None and not self._queue and not self._stopping:
                    self._wake.wait()
                if self._stopping:
                    return
                data = (self._latest or b"") + b"".join(self._queue)
                self._latest, self._queue = None, []
            try:
                stdin.write(data)
                stdin.flush()
            except (OSError, ValueError):  # the window is gone; the reader says so
                return

    def _read(self, proc: subprocess.Popen[bytes], stdout: IO[bytes]) -> None:
        said_why = False
        for line in stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            said_why = said_why or msg.get("type") in ("closed", "error")
            self.on_message(msg)
        proc.wait()
        if not said_why and not self._stopping:
            self.on_message({"type": "gone", "status": proc.returncode})
