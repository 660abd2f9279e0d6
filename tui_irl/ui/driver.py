"""Textual's Linux terminal driver, made safe for a terminal that goes away under the app.

When a terminal closes (its window, an SSH connection dropping, ``tmux kill-server``) the
kernel sends the app ``SIGHUP`` and then ``SIGCONT``. Textual's own driver takes any
``SIGCONT`` for a return from ``Ctrl-Z`` and starts its application mode again: a second
output thread on the dead terminal, whose first write fails and ends that thread; its queue
(30 writes) then fills and the next write blocks the event loop for good, so the app never
gets to close its logs or release its locks. :class:`HangupSafeDriver` resumes only after a
suspension of its own, and drops output the terminal can no longer take. It also asks the
terminal for its size at the start, where Textual would take rich's guess (80x25 under
``TERM=dumb``, which then fights the real size for good).
"""

from __future__ import annotations

from textual.drivers.linux_driver import LinuxDriver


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
        self._file = QuietTerminal(self._file)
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
