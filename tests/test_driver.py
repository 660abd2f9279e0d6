"""The terminal driver when its terminal goes away: no resume on a hangup's SIGCONT, no blocked writes."""

from __future__ import annotations

import asyncio
import errno
import signal
import threading

from textual.drivers._writer_thread import WriterThread

from tui_irl.app.app import IRLApp
from tui_irl.app.textual_private import HangupSafeDriver, QuietTerminal


class DeadTerminal:
    """A terminal that has hung up: every write fails as a closed pty's does."""

    def write(self, text: str) -> int:
        raise OSError(errno.EIO, "Input/output error")

    def flush(self) -> None:
        raise OSError(errno.EIO, "Input/output error")

    def fileno(self) -> int:
        return 2


def writes_finish(stream, n: int = 100) -> bool:
    """Whether ``n`` writes through Textual's output thread to ``stream`` all return."""
    writer = WriterThread(stream)
    writer.start()
    writing = threading.Thread(target=lambda: [writer.write("frame") for _ in range(n)], daemon=True)
    writing.start()
    writing.join(10)  # a deadlock check, not a timing: the writes take microseconds
    return not writing.is_alive()


def test_writes_to_a_terminal_that_hung_up_are_dropped_instead_of_blocking():
    # Textual's output thread ends at the first failed write; then its queue (30 writes) fills and
    # the next write would block the event loop for good.
    quiet = QuietTerminal(DeadTerminal())
    assert writes_finish(quiet) and quiet.gone


def test_a_sigcont_without_a_suspension_does_not_restart_the_terminal(monkeypatch):
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGTSTP, signal.SIGCONT)}
    resumed: list[bool] = []

    async def make() -> HangupSafeDriver:
        return HangupSafeDriver(IRLApp(lambda: None))

    try:
        driver = asyncio.run(make())
        monkeypatch.setattr(driver, "resume_application_mode", lambda: resumed.append(True))
        driver._sigcont_application(signal.SIGCONT, None)  # what a closed terminal sends after SIGHUP
        assert resumed == []
        monkeypatch.setattr(driver, "stop_application_mode", lambda: None)
        monkeypatch.setattr("os.kill", lambda pid, sig: None)  # the SIGSTOP of Ctrl-Z, not sent here
        driver._sigtstp_application(signal.SIGTSTP, None)
        driver._sigcont_application(signal.SIGCONT, None)  # back from Ctrl-Z
        assert resumed == [True]
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def test_the_app_runs_on_the_hangup_safe_driver_in_a_terminal(monkeypatch):
    monkeypatch.delenv("TEXTUAL_DRIVER", raising=False)
    assert IRLApp(lambda: None).get_driver_class() is HangupSafeDriver
