"""A signal ends the process even when the app cannot stop.

The app stops on ``SIGTERM``, ``SIGHUP`` and ``SIGINT`` through its event loop: it closes every
log with the end reason ``interrupted`` and exits. An event loop that never gets to that
callback (a message that keeps posting itself, a handler that never returns) would leave the
process running for ever — after a closed terminal, unseen, using the CPU. :class:`ExitGuard`
is the Python-level handler of those signals (asyncio still hears of them through its wake-up
pipe, so the app's own handler runs as before): it starts a timer, and a process still running
:data:`GRACE` seconds later puts the terminal back as far as it can, says so in one line and
ends with status 130. Its logs are then valid up to their last complete line, as after
``SIGKILL``.
"""

from __future__ import annotations

import os
import signal
import threading

GRACE = 10.0
"""Seconds the app has to stop after a signal before the process ends without it."""

STATUS = 130
"""The exit status of a process the guard ends (that of an interruption)."""

RESET = ("\x1b[?2004l\x1b[?1000l\x1b[?1003l\x1b[?1015l\x1b[?1006l"  # paste and mouse modes off
         "\x1b[<u\x1b[?1049l\x1b[?25h\x1b[?1004l\x1b[?7h")       # keyboard, main screen, cursor, wrap
"""What Textual writes when it leaves application mode."""


class ExitGuard:
    """Ends the process :data:`GRACE` seconds after a signal, unless :meth:`cancel` comes first.

    Args:
        driver: the app's terminal driver (its saved terminal modes are put back), or None.
        grace: seconds to wait (default :data:`GRACE`).
    """

    def __init__(self, driver=None, grace: float | None = None) -> None:
        self.driver = driver
        self.grace = GRACE if grace is None else grace
        self._timer: threading.Timer | None = None

    def install(self, signals) -> None:
        """Become the Python-level handler of ``signals`` (after asyncio's ``add_signal_handler``)."""
        for sig in signals:
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame) -> None:
        if self._timer is None:
            self._timer = threading.Timer(self.grace, self._end, args=(signum,))
            self._timer.daemon = True
            self._timer.start()

    def cancel(self) -> None:
        """The app stopped: no ending needed."""
        if self._timer is not None:
            self._timer.cancel()

    def _end(self, signum: int) -> None:
        try:
            attrs = getattr(self.driver, "attrs_before", None)
            fileno = getattr(self.driver, "fileno", None)
            if attrs is not None and fileno is not None:
                import termios  # POSIX only: there is no terminal to restore elsewhere

                termios.tcsetattr(fileno, termios.TCSANOW, attrs)
            os.write(2, RESET.encode())
        except Exception:  # the terminal may be gone: nothing to put back
            pass
        try:
            name = signal.Signals(signum).name
            os.write(2, (f"\ntui-irl: error: the app did not stop within {self.grace:g} s of {name}; "
                         "the process ended without it (its logs are valid up to their last complete "
                         "line)\n").encode())
        except Exception:
            pass
        os._exit(STATUS)
