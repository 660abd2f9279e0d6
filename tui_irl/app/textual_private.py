"""Every private name of Textual that tui-irl uses, and only here.

Textual's public API has no hook for what these do; each use is listed in :data:`PRIVATE_NAMES`
and guarded by ``tests/test_private_names.py``, which CI runs on the declared floor of Textual
and on its latest release (``.ci/run``). A Textual that renames one fails those tests, not a
person's session.

* :class:`HangupSafeDriver` — Textual's Linux terminal driver, made safe for a terminal that
  goes away under the app. When a terminal closes (its window, an SSH connection dropping,
  ``tmux kill-server``) the kernel sends the app ``SIGHUP`` and then ``SIGCONT``. Textual's own
  driver takes any ``SIGCONT`` for a return from ``Ctrl-Z`` and starts its application mode
  again: a second output thread on the dead terminal, whose first write fails and ends that
  thread; its queue (30 writes) then fills and the next write blocks the event loop for good, so
  the app never gets to close its logs or release its locks. The driver resumes only after a
  suspension of its own, and drops output the terminal can no longer take. It also asks the
  terminal for its size at the start, where Textual would take rich's guess (80x25 under
  ``TERM=dumb``, which then fights the real size for good).
* :class:`CrashHookedApp` — an app whose uncaught exceptions reach :meth:`CrashHookedApp.crashed`
  before Textual ends the app, and whose exit prints nothing of Textual's own.
* :class:`GuardedCommandPalette` — Textual's command palette, whose search and page keys do not
  end the app while the palette is set up or taken down.
* :func:`app_driver`, :func:`driver_app`, :func:`send_packets_through` — the driver an app runs
  on, the app a driver serves, and the function a web driver's packets go out through.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from textual import work
from textual.app import App
from textual.command import CommandList, CommandPalette
from textual.css.query import NoMatches
from textual.driver import Driver
from textual.drivers.linux_driver import LinuxDriver
from textual.drivers.web_driver import WebDriver

PRIVATE_NAMES = (
    "textual.drivers.linux_driver.LinuxDriver._file",
    "textual.drivers.linux_driver.LinuxDriver._size",
    "textual.drivers.linux_driver.LinuxDriver._auto_restart",
    "textual.drivers.linux_driver.LinuxDriver._get_terminal_size",
    "textual.drivers.linux_driver.LinuxDriver._sigtstp_application",
    "textual.drivers.linux_driver.LinuxDriver._sigcont_application",
    "textual.drivers.web_driver.WebDriver._write",
    "textual.driver.Driver._app",
    "textual.app.App._driver",
    "textual.app.App._handle_exception",
    "textual.app.App._exit_renderables",
    "textual.command.CommandPalette._gather_commands",
    "textual.command.CommandPalette._GATHER_COMMANDS_GROUP",
    "textual.command.CommandPalette._action_command_list",
)
"""Each private name of Textual used here, as ``module.Class.name``."""


def app_driver(app: App) -> Driver | None:
    """The driver ``app`` runs on (None before it runs)."""
    return app._driver


def driver_app(driver: Driver) -> App:
    """The app ``driver`` serves."""
    return driver._app


def send_packets_through(driver: WebDriver, write: Callable[[bytes], int]) -> None:
    """Make every packet Textual's web driver sends go through ``write`` (one call per packet)."""
    driver._write = write  # type: ignore[assignment]


ResultT = TypeVar("ResultT")
"""What the app's ``run()`` returns."""


class CrashHookedApp(App[ResultT]):
    """An app told of every exception no handler caught, before Textual ends the app for it."""

    def crashed(self, error: Exception) -> None:
        """Called first with each exception no handler caught (Textual then ends the app)."""

    def _handle_exception(self, error: Exception) -> None:
        self.crashed(error)
        super()._handle_exception(error)
        self._exit_renderables.clear()  # Textual's own print of the traceback is left out


PAGE_ENDS = {"page_down": "last", "page_up": "first"}
"""Where a page move goes in a list of commands that has no size yet."""

_TEXTUAL_GATHER = CommandPalette._gather_commands.__wrapped__  # type: ignore[attr-defined]
"""Textual's own search coroutine, without its worker decorator (:class:`GuardedCommandPalette` runs it in one)."""


class GuardedCommandPalette(CommandPalette):
    """Textual's command palette, whose search and page moves never end the app."""

    @work(exclusive=True, group=CommandPalette._GATHER_COMMANDS_GROUP)
    async def _gather_commands(self, search_value: str) -> None:
        """Textual's search for the commands that match, which stops once the palette is gone.

        Keys typed fast can take the palette down while its search runs; Textual's search then
        fails to find the list it fills (``NoMatches: CommandList``), and a failed worker ends
        the app. The list is only ever missing from a palette being taken down.
        """
        try:
            await _TEXTUAL_GATHER(self, search_value)
        except NoMatches:
            return

    def _action_command_list(self, action: str) -> None:
        """A move in the list of commands: Textual's ``pagedown``, ``pageup``, ``ctrl+home``….

        The list is filled a frame before it is first laid out; Textual's page move on it then
        looks up lines it has not counted yet (``KeyError: 0``, which ended the app). Until the
        list has a size, a page move goes to the last or the first command, as Textual's own page
        move does when nothing is highlighted. A list already taken down takes no move.
        """
        try:
            commands = self.query_one(CommandList)
        except NoMatches:
            return
        if action in PAGE_ENDS and not commands.scrollable_content_region:
            action = PAGE_ENDS[action]
        super()._action_command_list(action)


class QuietTerminal:
    """A text stream whose writes are dropped once the terminal behind it has gone.

    Args:
        stream: the terminal's stream (Textual writes to ``sys.__stderr__``).
    """

    def __init__(self, stream) -> None:
        self.stream = stream
        self.gone = False
        """Whether a write or flush failed (the terminal is closed)."""

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                return self.stream.write(text)
            except (OSError, ValueError):  # EIO from a hung-up terminal, or a closed stream
                self.gone = True
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self.stream.flush()
            except (OSError, ValueError):
                self.gone = True

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


class HangupSafeDriver(LinuxDriver):
    """The Linux driver; a ``SIGCONT`` resumes only after its own ``SIGTSTP`` (Ctrl-Z)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._file = QuietTerminal(self._file)  # type: ignore[assignment]
        self._suspended = False
        if self._size is None:
            # Without it the app takes its first size from rich, which says 80x25 for any
            # TERM=dumb terminal: the screen then swings between that and the real size, a
            # resize after a resize, and no key gets through (not even Ctrl-C).
            self._size = self._get_terminal_size()

    def _sigtstp_application(self, *args) -> None:
        self._suspended = self._auto_restart
        super()._sigtstp_application(*args)

    def _sigcont_application(self, *args) -> None:
        if self._suspended:  # back from Ctrl-Z; a SIGCONT after a hangup is not a resume
            self._suspended = False
            super()._sigcont_application(*args)
