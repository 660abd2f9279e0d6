"""The Textual app: live interactive training, replay and comparison in the terminal.

The app holds screens: :class:`~tui_irl.app.train.TrainScreen` (a session being trained),
:class:`~tui_irl.app.replay.ReplayScreen` (a recorded one), :class:`~tui_irl.app.compare.
CompareScreen` (several side by side). It owns what outlives a screen: closing every session's
log on the way out (on ``q``, Ctrl-C, ``SIGTERM`` or a closed terminal), the garbage collector's
and the interpreter's settings for a smooth frame rate, and the command palette.
"""

from __future__ import annotations

import asyncio
import gc
import signal
import sys
import traceback
from collections.abc import Callable, Iterator
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, cast

from textual import on
from textual.app import App, SystemCommand
from textual.driver import Driver
from textual.message import Message
from textual.notifications import SeverityLevel
from textual.screen import Screen
from textual.worker import WorkerFailed

from tui_irl.app.controller import Controller
from tui_irl.app.exit_guard import ExitGuard
from tui_irl.app.served import served_driver
from tui_irl.app.text import printable
from tui_irl.app.textual_private import CrashHookedApp, HangupSafeDriver, app_driver
from tui_irl.base.errors import UserError
from tui_irl.session.config import SessionConfig
from tui_irl.web.messages import served
from tui_irl.window.client import WindowClient, unavailable

if TYPE_CHECKING:  # a replay's log is read before the app is made
    from tui_irl.session.log import SessionLog

SWITCH_INTERVAL = 0.001
"""How often Python hands the GIL between the event loop and a chart being drawn in a thread
(the default 5 ms would let a drawing hold keys back for several frames)."""


FREEZE_AFTER = 0.5
"""Seconds after the app's start when the heap made by its first screen is frozen."""


TEXTUAL_DUPLICATES = ("Keys", "Quit")
"""Textual's palette commands that the app's own help and quit replace."""


class IRLApp(CrashHookedApp[int]):
    """tui-irl in the terminal; ``first`` makes the screen it opens on; ``run()`` returns the exit status."""

    CSS_PATH = "app.tcss"
    TITLE = "tui-irl"
    ENABLE_COMMAND_PALETTE = True

    class WindowMessage(Message):
        """Something the pygame window said (posted from its reader thread)."""

        def __init__(self, data: dict) -> None:
            super().__init__()
            self.data = data

    def __init__(self, first: Callable[[], Screen], *, window: bool = False) -> None:
        super().__init__(driver_class=served_driver())
        self._first = first
        self.controllers: list[Controller] = []
        """Every session trained in this run of the app (the last one is the live one)."""
        self.exit_status = 0
        self._switch_interval = sys.getswitchinterval()
        self.window: WindowClient | None = None
        """The pygame window, while it is open."""
        self._window_at_start = window
        self.crash: BaseException | None = None
        """The exception that ended the app, if one did (:meth:`_handle_exception`)."""
        self.crash_traceback = ""
        """Its traceback, for the command line to save beside the log."""
        self.end_reason = "quit"
        """Why the sessions still open close when the app ends (``disconnected``: the browser left)."""
        self.exit_guard = ExitGuard()
        """Ends the process if a signal cannot stop the app (the command cancels it once run returns)."""

    @property
    def controller(self) -> Controller | None:
        """The session being trained (None in a replay that has not branched)."""
        return self.controllers[-1] if self.controllers else None

    def get_driver_class(self) -> type[Driver]:
        """Textual's driver; on Linux one safe for a terminal that closes (:class:`.HangupSafeDriver`)."""
        driver = super().get_driver_class()
        if driver.__name__ == "LinuxDriver":
            return HangupSafeDriver
        return driver

    def get_default_screen(self) -> Screen:
        return self._first()

    @property
    def main_screen(self) -> Screen:
        """The screen the app opened on (below any dialog)."""
        return self.screen_stack[0]

    def on_mount(self) -> None:
        sys.setswitchinterval(SWITCH_INTERVAL)
        # Everything made by the first screen (Textual's widgets and styles, the modules) lives as
        # long as the app: keep it out of the collector's full sweeps, which would otherwise stall
        # a frame. Done once that screen is up (its footer's keys come a few frames after its
        # first paint), so the first usable picture does not wait for the collection.
        self.set_timer(FREEZE_AFTER, self._freeze_heap)
        if self._window_at_start:
            self.call_after_refresh(self.toggle_window)
        loop = asyncio.get_running_loop()
        handled = []
        for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):  # kill, a closed terminal, kill -INT
            try:
                loop.add_signal_handler(sig, self._on_signal)
            except (NotImplementedError, RuntimeError, ValueError):
                continue  # not in the main thread (tests) or not on this platform
            handled.append(sig)
        # Should the event loop never get to _on_signal, the process still ends (exit_guard.py).
        self.exit_guard.driver = app_driver(self)
        self.exit_guard.install(handled)

    @staticmethod
    def _freeze_heap() -> None:
        gc.collect()
        gc.freeze()
        gc.enable()  # the command turns the collector off until now (tui_irl.cli.main.main)

    def _on_signal(self) -> None:
        self.exit_status = 130
        for c in self.controllers:
            self.close_quietly(c, "interrupted")
        self.exit(self.exit_status)

    def close_quietly(self, controller: Controller, reason: str) -> None:
        """Close a session's log; a failure is remembered for the command line to report."""
        try:
            controller.close(reason)
        except UserError as exc:
            controller.failure = str(exc)
            self.exit_status = 2

    def crashed(self, error: Exception) -> None:
        """An exception no handler caught; Textual then ends the app.

        Every session's log is closed at once with the end reason ``error`` (a session stopped
        half-way through a step gets no end record: see :meth:`Session.close`). The traceback
        is kept for the command line, which saves it to a file and prints one line; Textual's
        own print of it is left out.
        """
        if self.crash is None:
            self.crash = error
            # A failed worker's own exception has no traceback: the one to keep is its error's.
            cause = error.error if isinstance(error, WorkerFailed) else None
            where = cause if isinstance(cause, BaseException) else error
            self.crash_traceback = "".join(traceback.format_exception(type(where), where, where.__traceback__))
            if where is not error:
                self.crash_traceback = f"{type(error).__name__}: a worker of the app failed:\n{self.crash_traceback}"
            for c in self.controllers:
                try:
                    self.close_quietly(c, "error")
                except Exception:  # the first error is the one to report
                    self.crash_traceback += "\nClosing the log failed too:\n" + traceback.format_exc()

    def close_and_exit(self, controller: Controller, reason: str) -> None:
        self.close_quietly(controller, reason)
        self.exit(self.exit_status)

    def notify(self, message: str, *, title: str = "", severity: SeverityLevel = "information",
               timeout: float | None = None, markup: bool = True) -> None:
        """A notice; its text (a file name, a log's warning) is shown as text, never as markup."""
        super().notify(printable(message), title=printable(title), severity=severity, timeout=timeout,
                       markup=False)

    # --- the pygame window ------------------------------------------------------------------------
    def toggle_window(self) -> None:
        """Open the pygame window, or close it if it is open; a notice says why it cannot open."""
        if self.window is not None:
            window, self.window = self.window, None
            window.close()
            self.notify("the pygame window is closed; w opens it again", timeout=4)
            return
        if served():  # it would open on the server's display, not the visitor's
            self.notify("the pygame window does not open in a browser; the session goes on here",
                        severity="warning", timeout=8)
            return
        reason = unavailable()
        if reason is not None:
            self.notify(f"{reason}; the session goes on in the terminal", severity="warning", timeout=8)
            return
        window = WindowClient(lambda data: self.post_message(self.WindowMessage(data)))
        try:
            window.open()
        except OSError as exc:
            self.notify(f"the pygame window cannot start: {exc.strerror or exc}", severity="warning")
            return
        self.window = window
        redraw = getattr(self.main_screen if self.screen.is_modal else self.screen, "redraw", None)
        if redraw is not None:  # the board sends the window its first picture
            redraw()

    @on(WindowMessage)
    def _window_said(self, message: WindowMessage) -> None:
        data = message.data
        kind = data.get("type")
        if kind == "decide":
            screen = self.screen
            handler = getattr(screen, "window_decision", None)
            if handler is not None:
                handler(data["decision"])
            return
        if kind in ("closed", "error", "gone") and self.window is not None:
            self.window.close()
            self.window = None
            severity: SeverityLevel
            if kind == "closed":
                text, severity = "the pygame window was closed; w opens it again", "information"
            elif kind == "error":
                text, severity = f"{data.get('message', 'the pygame window failed')}; the session goes on", "warning"
            else:
                text, severity = "the pygame window stopped; the session goes on (w opens it again)", "warning"
            self.notify(text, severity=severity, timeout=8)

    def on_unmount(self) -> None:
        if self.window is not None:
            self.window.close()
            self.window = None
        sys.setswitchinterval(self._switch_interval)
        gc.unfreeze()
        for c in self.controllers:
            self.close_quietly(c, self.end_reason)

    def action_command_palette(self) -> None:
        """The command palette (one that typed-ahead keys cannot pop twice).

        Unlike Textual's, it has no id: ``ctrl+p`` can come while the last palette, already
        dismissed, is still being taken down, and a second screen with its id would end the app
        (``DuplicateIds``).
        """
        from tui_irl.app.screens import Palette  # start-up time: not needed for the first screen

        # Textual types is_open's app as App[object], which an App[int] is not (App is invariant).
        if self.use_command_palette and not Palette.is_open(cast("App[object]", self)):
            self.push_screen(Palette())

    def search_themes(self) -> None:
        """Textual's theme picker (its palette command "Theme"), in the app's own palette."""
        from textual.theme import ThemeProvider  # start-up time: not needed for the first screen

        from tui_irl.app.screens import Palette  # start-up time: not needed for the first screen

        self.push_screen(Palette(providers=[ThemeProvider], placeholder="Search for themes…"))

    def get_system_commands(self, screen: Screen) -> Iterator[SystemCommand]:
        # One help and one quit: the screens' own (with the session's keys and a clean close)
        # stand in for Textual's "Keys" panel and its immediate "Quit".
        for command in super().get_system_commands(screen):
            if command.title not in TEXTUAL_DUPLICATES:
                yield command
        commands = getattr(screen, "commands", None)
        if commands is None:
            return
        for title, help_text, name, args in commands():
            if screen.check_action(name, args) is False:
                continue
            yield SystemCommand(title, help_text, partial(getattr(screen, f"action_{name}"), *args))


def make_app(config: SessionConfig, *, sessions_dir: str | Path | None = None, log: bool = True,
             window: bool = False) -> IRLApp:
    """The app training one session (tests use this factory as the command line does).

    Raises:
        UserError: if the log cannot be created.
    """
    from tui_irl.app.train import TrainScreen  # start-up time: a replay never loads the training screen

    controller = Controller(config, sessions_dir=sessions_dir, log=log)
    app = IRLApp(lambda: TrainScreen(controller), window=window)
    app.controllers.append(controller)
    return app


def make_replay_app(log: SessionLog, *, sessions_dir: str | Path | None = None, window: bool = False) -> IRLApp:
    """The app replaying a recorded session (a :class:`~tui_irl.session.log.SessionLog`)."""
    from tui_irl.app.replay import ReplayScreen  # start-up time: training never loads the replay screen

    return IRLApp(lambda: ReplayScreen(log, sessions_dir=sessions_dir), window=window)
