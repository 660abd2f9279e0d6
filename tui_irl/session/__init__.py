"""The session layer: the interaction loop, teachers, undo, the log and replay — no UI imports.

The names below are loaded on first use (PEP 562), so that importing one module of the layer —
``tui_irl.session.config``, say, for the app's first screen — does not import the others (the
vectorised sweep engine, replay, the log reader).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tui_irl.base.lazy import lazy_exports

_WHERE = {
    "BatchResult": "batch", "run_batch": "batch",
    "MODES": "config", "PRESETS": "config", "ConfigError": "config", "SessionConfig": "config",
    "preset_values": "config",
    "SessionLog": "log", "read_log": "log",
    "Episode": "loop", "Proposal": "loop", "Session": "loop", "SessionError": "loop", "Step": "loop",
    "VerifyReport": "replay", "rebuild": "replay", "verify": "replay",
    "TEACHER_NAMES": "teachers", "Teacher": "teachers", "make_teacher": "teachers", "parse_teacher": "teachers",
    "LogWriteError": "writer", "LogWriter": "writer", "open_log": "writer", "sessions_dir": "writer",
}

__all__ = [
    "BatchResult",
    "ConfigError",
    "Episode",
    "LogWriteError",
    "LogWriter",
    "MODES",
    "PRESETS",
    "Proposal",
    "Session",
    "SessionConfig",
    "SessionError",
    "SessionLog",
    "Step",
    "TEACHER_NAMES",
    "Teacher",
    "VerifyReport",
    "make_teacher",
    "open_log",
    "parse_teacher",
    "preset_values",
    "read_log",
    "rebuild",
    "run_batch",
    "sessions_dir",
    "verify",
]


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from tui_irl.session.batch import BatchResult, run_batch
    from tui_irl.session.config import MODES, PRESETS, ConfigError, SessionConfig, preset_values
    from tui_irl.session.log import SessionLog, read_log
    from tui_irl.session.loop import Episode, Proposal, Session, SessionError, Step
    from tui_irl.session.replay import VerifyReport, rebuild, verify
    from tui_irl.session.teachers import TEACHER_NAMES, Teacher, make_teacher, parse_teacher
    from tui_irl.session.writer import LogWriteError, LogWriter, open_log, sessions_dir
