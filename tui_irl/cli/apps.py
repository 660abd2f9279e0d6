"""Running the terminal app from a subcommand (``train``, ``replay``), and saying where its logs went.

Textual loads only when a command makes its app (``tui_irl.app.app``), not here.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

from tui_irl.app.crash import report_crash
from tui_irl.base.textsafe import shown
from tui_irl.web.messages import served

if TYPE_CHECKING:  # Textual loads with the app, not with this module
    from tui_irl.app.app import IRLApp


def interactive() -> bool:
    """Whether the app can run: in a terminal, or served to a browser (``tui-irl serve``)."""
    return (sys.stdout.isatty() and sys.stdin.isatty()) or served()


def run_app(app: IRLApp) -> int:
    """Run the app, then say where its logs went (or what went wrong).

    Served, the standard output is the browser's screen, so the log's path goes to the
    server's console (standard error) instead.
    """
    status = app.run()
    app.exit_guard.cancel()
    if app.crash is not None:
        return report_crash(app)
    failed = [c.failure for c in app.controllers if c.failure]
    for failure in failed:
        print(f"tui-irl: error: {shown(failure)}", file=sys.stderr)
    for c in app.controllers:
        if c.log_path is not None:
            print(f"session log: {shown(c.log_path)}", file=sys.stderr if served() else sys.stdout)
    return 2 if failed else (status or 0)
