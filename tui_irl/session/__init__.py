"""The session layer: the interaction loop, teachers, undo, the log and replay — no UI imports."""

from tui_irl.session.batch import BatchResult, run_batch
from tui_irl.session.config import MODES, PRESETS, ConfigError, SessionConfig, preset_values
from tui_irl.session.log import SessionLog, read_log
from tui_irl.session.loop import Episode, Proposal, Session, SessionError, Step
from tui_irl.session.replay import VerifyReport, rebuild, verify
from tui_irl.session.teachers import TEACHER_NAMES, Teacher, make_teacher, parse_teacher
from tui_irl.session.writer import LogWriteError, LogWriter, open_log, sessions_dir

__all__ = [
    "BatchResult",
    "run_batch",
    "MODES",
    "PRESETS",
    "TEACHER_NAMES",
    "ConfigError",
    "Episode",
    "LogWriteError",
    "LogWriter",
    "Proposal",
    "Session",
    "SessionConfig",
    "SessionError",
    "SessionLog",
    "Step",
    "Teacher",
    "VerifyReport",
    "make_teacher",
    "open_log",
    "parse_teacher",
    "preset_values",
    "read_log",
    "rebuild",
    "sessions_dir",
    "verify",
]
