"""Writing session logs: one file per session, never overwritten, written through every step.

:class:`LogWriter` is the session's :class:`~tui_irl.session.loop.Sink`. It formats every record
as a JSON line in the session's own process (:mod:`tui_irl.session.logline`) and appends it
with ``os.write``: at once when the previous write is at least :data:`FLUSH_SECONDS` old — so at
a person's pace every step is in the file as soon as it is made — and otherwise in batches of
about a millisecond, which keeps a fast headless loop fast. There is no helper process: a
signal that reaches the session reaches nothing else that could lose records, and the signal
handlers of the front ends flush and close the log with an ``end`` record.

A write that fails (a full disk, a file size limit, an I/O error) leaves the writer *failed*:
it raises :class:`LogWriteError` at once and on every later call, so the session stops taking
decisions instead of going on unlogged.

The file comes into being whole (:func:`tui_irl.base.atomic.create_whole`): the header is written
to a file without a name (or, where the file system has none, a hidden temporary file) in the
sessions folder, synced, and linked into place under its final name, which never replaces an
existing file; then the folder is synced. A kill at any moment leaves no ``.jsonl`` file without
its header.
"""

from __future__ import annotations

import datetime as _dt
import errno
import math
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from tui_irl.base.atomic import create_whole, describe, write_all
from tui_irl.base.errors import UserError
from tui_irl.base.version import __version__
from tui_irl.session.config import SessionConfig
from tui_irl.session.logline import SCHEMA, TOOL, LineFormatter, json_line
from tui_irl.session.loop import Episode, Session, Step
from tui_irl.session.teachers import parse_teacher

if TYPE_CHECKING:
    from tui_irl.session.model_teacher import FittedRates

FLUSH_SECONDS = 0.001
"""Longest time a record waits in memory while steps come faster than this."""
_clock = time.monotonic

__all__ = ["FLUSH_SECONDS", "LogWriteError", "LogWriter", "describe", "json_line", "new_log_path", "open_log",
           "sessions_dir"]


class LogWriteError(UserError):
    """The session log could not be created or written (full disk, no permission, …)."""


def _fitted(config: SessionConfig) -> FittedRates:
    """The rates of ``config``'s ``model:PATH`` teacher, fitted now."""
    from tui_irl.session.model_teacher import (
        session_rates,  # start-up time: the log reader loads only for a fitted teacher's log
    )

    return session_rates(config.teacher, config.layout)


def _negative_zero_possible(config: SessionConfig) -> bool:
    """Whether the session's rewards can be ``-0.0`` (a reward size of 0 gives −0.0 on a reject)."""
    values = (config.goal_reward, config.hazard_reward, config.step_reward)
    return config.reward_size == 0 or any(v == 0 and math.copysign(1.0, v) < 0 for v in values)


class LogWriter:
    """Writes one session's log.

    The file is created whole — the header is in it from the moment it has its name — and an
    existing file is never overwritten. A writer is a context manager: ``with open_log(config)
    as writer:`` closes the file however the block ends (the ``end`` record is written by the
    session's ``close()``, which comes first).

    Args:
        path: the file to create.
        config: the session's configuration.
        parent: for a branched session, ``{"log": path, "step": n, "frame": f}`` of where it came from.
        study: for a session of a study, ``{"name", "participant", "condition", "position",
            "protocol_sha256"}`` (written in the header when given).
        teacher_model: for a ``model:PATH`` teacher, the rates it decides by (a branch's, from
            its parent); without them the logs PATH names are fitted now. The header records
            them, and the session the writer is the sink of decides by them.

    Raises:
        LogWriteError: if the file exists or cannot be created or written.
        UserError: if a ``model:PATH`` teacher's logs cannot be fitted (before any file is made).
    """

    def __init__(self, path: str | Path, config: SessionConfig, *, parent: dict | None = None,
                 study: dict | None = None, teacher_model: FittedRates | None = None) -> None:
        self.path = Path(path)
        self.closed = True
        self.failure: str | None = None
        """Why writing stopped, once a write failed."""
        self.teacher_model = teacher_model
        """What a ``model:PATH`` teacher decides by, as the header records it (None for the others)."""
        if teacher_model is None and parse_teacher(config.teacher).name == "model":
            self.teacher_model = _fitted(config)
        self._fmt = LineFormatter(config.layout.n_cells, exact_zeros=_negative_zero_possible(config))
        header = {
            "type": "header", "schema": SCHEMA, "tool": TOOL, "version": __version__,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z"),
            "seed": config.seed, "config": config.to_dict(), "parent": parent,
        }
        if study is not None:
            header["study"] = study
        if self.teacher_model is not None:
            header["teacher_model"] = self.teacher_model.to_record()
        first = self._fmt.record(header).encode()
        try:
            self._fd = create_whole(self.path, first)
        except FileExistsError:
            raise LogWriteError(f"session log {self.path} exists already; tui-irl never overwrites") from None
        except OSError as exc:
            raise LogWriteError(f"cannot create session log {self.path}: {describe(exc)}") from None
        self._open()

    def _open(self) -> None:
        self.closed = False
        self._buf: list[str] = []
        self._flushed = _clock()
        self._add = self._buf.append
        self._format_step = self._fmt.step

    def resume(self, session: Session, episodes: int) -> None:
        """Open the closed log again to record more episodes (a ``resume`` record comes first).

        Raises:
            LogWriteError: if the log cannot be opened or written.
        """
        if not self.closed:
            raise LogWriteError(f"session log {self.path} is still open")
        self._check()
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            raise LogWriteError(f"cannot open session log {self.path} again: {describe(exc)}") from None
        self._open()
        self._buf.append(self._fmt.record({"type": "resume", "episodes": episodes}))
        self.flush()

    # --- records ----------------------------------------------------------------------------
    def step(self, step: Step) -> None:
        """Record a ``step`` (written at once unless the last write is under a millisecond old)."""
        self._add(self._format_step(step))
        if _clock() - self._flushed >= FLUSH_SECONDS:
            self.flush()

    def undo(self, step: int, episode: int, t: int, state: int) -> None:
        """Record an ``undo``: the step with this index was taken back."""
        self._add(self._fmt.undo(step, episode, t, state))
        self.flush()

    def row_changed(self, state: int) -> None:
        """The next ``step`` of ``state`` changes more than its own Q entry (a SARSA update landed)."""
        self._fmt.forget(state)

    def episode(self, episode: Episode) -> None:
        """Record an ``episode`` summary (at once, too, if the step that ended it just went out)."""
        self._add(self._fmt.episode(episode))
        if len(self._buf) == 1 or _clock() - self._flushed >= FLUSH_SECONDS:
            self.flush()

    def end(self, session: Session, reason: str) -> None:
        """Record the closing ``end`` (with the final Q-table) and close the log."""
        if not self.closed and self.failure is None:
            self._buf.append(self._fmt.record({
                "type": "end", "reason": reason, "steps": session.step_count,
                "episodes": len(session.episodes), "epsilon": session.agent.epsilon,
                "q": session.q.tolist(),
            }))
        self.close()

    # --- delivery ---------------------------------------------------------------------------
    def _check(self) -> None:
        if self.failure is not None:
            raise LogWriteError(self.failure)

    def flush(self) -> None:
        """Write every record made so far.

        Raises:
            LogWriteError: if the write fails (then and on every later call).
        """
        self._check()
        self._flushed = _clock()
        if not self._buf or self.closed:
            return
        data = "".join(self._buf).encode()
        self._buf.clear()
        try:
            write_all(self._fd, data)
        except OSError as exc:
            self._fail(f"cannot write session log {self.path}: {describe(exc)}; the session stopped")

    def _fail(self, failure: str) -> None:
        """Stop for good: every later record is refused with ``failure`` (no check on the hot path)."""
        self.failure = failure
        self._add = self._refuse
        self._release()
        raise LogWriteError(failure) from None

    def _refuse(self, line: str) -> NoReturn:
        """What :meth:`step`, :meth:`undo` and :meth:`episode` add a record by, once writing failed."""
        raise LogWriteError(self.failure)

    sync = flush
    """Everything so far is in the file once this returns (an alias of :meth:`flush`)."""

    def _release(self) -> None:
        self.closed = True
        self._buf.clear()
        try:
            os.close(self._fd)
        except OSError:
            pass

    def close(self) -> None:
        """Write what is left, sync it to the disk and close the file. Idempotent.

        Raises:
            LogWriteError: if a write failed (now or before).
        """
        if self.closed:
            self._check()
            return
        self.flush()
        try:
            os.fsync(self._fd)
        except OSError as exc:
            if exc.errno not in (errno.EINVAL, errno.EROFS):  # a file system that does not sync
                self._fail(f"cannot write session log {self.path}: {describe(exc)}")
        self._release()

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        """Close the log however the block ends (:meth:`close`; the ``end`` record is the session's).

        A block that raised keeps its exception: a write failure at the close is then only in
        :attr:`failure`.
        """
        if exc_type is None:
            self.close()
            return
        try:
            self.close()
        except LogWriteError:
            pass

    def __del__(self) -> None:  # a writer dropped without close: keep what it has
        if not getattr(self, "closed", True) and self.failure is None:
            try:
                write_all(self._fd, "".join(self._buf).encode())
            except OSError:
                pass
            self._release()


def sessions_dir(explicit: str | Path | None = None) -> Path:
    """The sessions folder: ``explicit``, else ``$TUI_IRL_SESSIONS``, else ``./sessions``."""
    if explicit:
        return Path(explicit)
    env = os.environ.get("TUI_IRL_SESSIONS")
    return Path(env) if env else Path("sessions")


def new_log_path(folder: Path, config: SessionConfig, *, now: _dt.datetime | None = None) -> Path:
    """A fresh ``<UTC timestamp>-<algo>-s<seed>[-<name>].jsonl`` path in ``folder`` (made if missing).

    The name never collides with an existing file: ``-2``, ``-3``, … are added if needed (the
    writer's link, which never replaces a file, is the final guard).

    Raises:
        LogWriteError: if the folder cannot be made.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise LogWriteError(f"sessions folder {folder} is not a folder") from None
    except OSError as exc:
        raise LogWriteError(f"cannot create sessions folder {folder}: {describe(exc)}") from None
    if not folder.is_dir():
        raise LogWriteError(f"sessions folder {folder} is not a folder")
    stamp = (now or _dt.datetime.now(_dt.timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    stem = f"{stamp}-{config.algo}-s{config.seed}" + (f"-{config.name}" if config.name else "")
    path = folder / f"{stem}.jsonl"
    n = 2
    while os.path.lexists(path):
        path = folder / f"{stem}-{n}.jsonl"
        n += 1
    return path


def open_log(config: SessionConfig, folder: str | Path | None = None, *, parent: dict | None = None,
             study: dict | None = None, teacher_model: FittedRates | None = None) -> LogWriter:
    """Create a new log for ``config`` in the sessions folder, trying the next name if one is taken.

    ``parent``, ``study`` and ``teacher_model`` go into the header as :class:`LogWriter` describes.

    Raises:
        LogWriteError: if the log cannot be created (the message says why: a full disk, …).
        UserError: if a ``model:PATH`` teacher's logs cannot be fitted.
    """
    base = sessions_dir(folder)
    for _ in range(100):
        path = new_log_path(base, config)
        try:
            return LogWriter(path, config, parent=parent, study=study, teacher_model=teacher_model)
        except LogWriteError:
            if not os.path.lexists(path):  # not a race for the name: a real failure
                raise
    raise LogWriteError(f"cannot find a free log file name in {base}")
