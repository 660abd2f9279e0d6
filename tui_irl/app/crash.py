"""What the command line says when an exception ended the app: one line, the traceback in a file.

Standard library only (no Textual at import), so the command line can load it at no cost.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from tui_irl.base.textsafe import shown

if TYPE_CHECKING:  # Textual is not imported here
    from tui_irl.app.app import IRLApp

CRASH_STATUS = 1
"""The exit status after an exception inside the app (2 is a user error, 130 an interruption)."""


def save_traceback(text: str, log_path: Path | None) -> Path | None:
    """Write a crash's traceback beside the log (``<log>.traceback.txt``), else to the temp folder."""
    if log_path is not None:
        path = Path(f"{log_path}.traceback.txt")
        try:
            with open(path, "x", encoding="utf-8") as out:
                out.write(text)
            return path
        except OSError:
            pass
    try:
        fd, name = tempfile.mkstemp(prefix="tui-irl-", suffix=".traceback.txt")
        with open(fd, "w", encoding="utf-8") as out:
            out.write(text)
        return Path(name)
    except OSError:
        return None


def report_crash(app: IRLApp) -> int:
    """One line on stderr for an app an exception ended: the error, the log, the traceback file.

    Returns:
        :data:`CRASH_STATUS`.
    """
    error = app.crash
    c = app.controller
    log_path = c.log_path if c is not None else None
    saved = save_traceback(app.crash_traceback, log_path)
    lines = str(error).strip().splitlines()
    what = f"{type(error).__name__}: {lines[0]}" if lines else type(error).__name__
    if c is None or log_path is None:
        log = "no session log"
    elif c.session.cut_mid_step:
        log = f"session log {log_path} kept up to its last complete step (the crash came half-way through one)"
    else:
        log = f"session log {log_path} closed with end reason error"
    where = f"traceback in {saved}" if saved is not None else "the traceback could not be saved"
    print(shown(f"tui-irl: error: the app crashed ({what}); {log}; {where}"), file=sys.stderr)
    return CRASH_STATUS
