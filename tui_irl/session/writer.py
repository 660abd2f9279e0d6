"""Writing session logs: one file per session, never overwritten, written through every step.

:class:`LogWriter` is the session's :class:`~tui_irl.session.loop.Sink`. It writes the header
itself, then packs every record into a few dozen bytes and sends it to a writer process
(:mod:`tui_irl.session.logproc`) that formats the JSON line and appends it on the other core.
A record leaves the session's process at once when the previous one left at least
:data:`FLUSH_SECONDS` ago — so at a person's pace every step is on its way to the disk as soon
as it is made — and otherwise in batches of about a millisecond, which keeps a fast headless
loop fast. The writer process keeps everything it received even if the session's process dies.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
import select
import struct
import subprocess
import sys
import time
from pathlib import Path

from tui_irl import __version__
from tui_irl.errors import UserError
from tui_irl.session import logproc
from tui_irl.session.config import SessionConfig
from tui_irl.session.log import SCHEMA, TOOL
from tui_irl.session.loop import GOAL, HAZARD, Episode, Step
from tui_irl.session.teachers import REJECT

FLUSH_SECONDS = 0.001
"""Longest time a record waits in the session's process while steps come faster than this."""
WAIT_SECONDS = 60.0
"""How long closing waits for the writer process to finish before giving up on it."""
_clock = time.monotonic
_OUTCOME_IDS = {GOAL: 0, HAZARD: 1, "timeout": 2}
_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False)
_F_SETPIPE_SZ = getattr(fcntl, "F_SETPIPE_SZ", 1031)
_CHECK_EVERY = 32
_EPISODE = struct.Struct("<B" + logproc.EPISODE.format[1:])


class LogWriteError(UserError):
    """The session log could not be created or written (full disk, no permission, …)."""


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def json_line(record: dict) -> str:
    """A record as one compact JSON line."""
    return _ENCODER.encode(record) + "\n"


class LogWriter:
    """Writes one session's log.

    The file is created exclusively — an existing file is never overwritten — and the header,
    with the whole configuration, is on disk when the constructor returns.

    Args:
        path: the file to create.
        config: the session's configuration.
        parent: for a branched session, ``{"log": path, "step": n}`` of where it came from.
        study: for a session of a study, ``{name, participant, condition, position,
            protocol_sha256}`` (see :mod:`tui_irl.session.study`); written into the header only
            when given.

    Raises:
        LogWriteError: if the file exists or cannot be created, or the writer cannot start.
    """

    def __init__(self, path: str | Path, config: SessionConfig, *, parent: dict | None = None,
                 study: dict | None = None) -> None:
        self.path = Path(path)
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, 0o644)
        except FileExistsError:
            raise LogWriteError(f"session log {self.path} exists already; tui-irl never overwrites") from None
        except OSError as exc:
            raise LogWriteError(f"cannot create session log {self.path}: {_reason(exc)}") from None
        self._n_states = config.layout.n_cells
        self._n_actions = 4
        self._step = struct.Struct("<B" + logproc.step_struct(self._n_actions).format[1:])
        header = {
            "type": "header", "schema": SCHEMA, "tool": TOOL, "version": __version__,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z"),
            "seed": config.seed, "config": config.to_dict(), "parent": parent,
        }
        if study is not None:
            header["study"] = study
        self._start(fd, json_line(header))

    def _start(self, fd: int, first_line: str) -> None:
        """Write ``first_line`` to the open file ``fd`` and start the writer process on it."""
        self.closed = False
        self._due = 0
        self._last_who: str | None = None
        self._last_ident = 0
        self._buf = bytearray()
        self._flushed = _clock()
        self._who: dict[str, int] = {}
        self._tokens = 0
        try:
            try:
                os.write(fd, first_line.encode())
            except OSError as exc:
                raise LogWriteError(f"cannot write session log {self.path}: {_describe(exc)}") from None
            try:
                self._proc = subprocess.Popen(
                    [sys.executable, "-I", "-S", logproc.__file__, str(fd), str(self._n_states),
                     str(self._n_actions)],
                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                    pass_fds=(fd,), close_fds=True,
                )
            except OSError as exc:
                raise LogWriteError(f"cannot start the log writer for {self.path}: {_reason(exc)}") from None
        finally:
            os.close(fd)  # the writer process has its own copy
        self._pipe = self._proc.stdin.fileno()
        try:
            fcntl.fcntl(self._pipe, _F_SETPIPE_SZ, 1 << 20)
        except OSError:
            pass  # a smaller pipe only means the session waits for the writer sooner

    def resume(self, session, episodes: int) -> None:
        """Open the closed log again to record more episodes.

        A ``resume`` record with the new episode budget comes first, then the records that follow.

        Raises:
            LogWriteError: if the log cannot be opened or written.
        """
        if not self.closed:
            raise LogWriteError(f"session log {self.path} is still open")
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            raise LogWriteError(f"cannot open session log {self.path} again: {_reason(exc)}") from None
        self._start(fd, json_line({"type": "resume", "episodes": episodes}))

    # --- records ----------------------------------------------------------------------------
    def step(self, st: Step) -> None:
        """Record a ``step``."""
        (step, episode, t, state, action, explored, epsilon, decision, who, feedback, human,
         env, reward, executed, nxt, term, trunc, q, rt, _) = st
        if who is not self._last_who:
            self._last_ident = self._who.get(who)
            if self._last_ident is None:
                self._last_ident = self._new_who(who)
            self._last_who = who
        self._buf += self._step.pack(
            83, step, episode, t, state, action, explored, epsilon, decision == REJECT,
            self._last_ident, feedback, human, env, reward, executed, nxt, term, trunc, *q,
            rt is not None, 0.0 if rt is None else rt,
        )
        self._due -= 1
        if self._due <= 0:
            self._maybe_flush()

    def _maybe_flush(self) -> None:
        """Flush if the last flush is :data:`FLUSH_SECONDS` old; otherwise look again in a while.

        Reading the clock costs more than packing a record, so while records come fast the
        clock is read every :data:`_CHECK_EVERY` records; after a flush, the next record looks
        at once (at a person's pace that flushes every record as it comes).
        """
        if _clock() - self._flushed >= FLUSH_SECONDS:
            self.flush()
        else:
            self._due = _CHECK_EVERY

    def _new_who(self, who: str) -> int:
        ident = self._who[who] = len(self._who)
        data = who.encode()
        self._buf += b"W" + logproc.SHORT.pack(ident) + logproc.SHORT.pack(len(data)) + data
        return ident

    def undo(self, step: int, episode: int, t: int, state: int) -> None:
        """Record an ``undo``: the step with this index was taken back."""
        self._buf += b"U" + logproc.UNDO.pack(step, episode, t, state)
        self.flush()

    def episode(self, ep: Episode) -> None:
        """Record an ``episode`` summary."""
        episode, steps, env, human, outcome, epsilon, explored, feedback, decisions = ep
        self._buf += _EPISODE.pack(69, episode, steps, env, human, _OUTCOME_IDS[outcome], epsilon,
                                   explored, feedback, decisions)
        self._due -= 1
        if self._due <= 0:
            self._maybe_flush()

    def _line(self, line: str) -> None:
        data = line.encode()
        self._buf += b"J" + logproc.LONG.pack(len(data)) + data

    # --- delivery ---------------------------------------------------------------------------
    def flush(self) -> None:
        """Send every record made so far to the writer process.

        Raises:
            LogWriteError: if the writer process failed (for example, the disk is full).
        """
        self._flushed = _clock()
        self._due = 0
        if not self._buf or self.closed:
            return
        payload = bytes(self._buf)
        self._buf.clear()
        try:
            written = os.write(self._pipe, payload)
            while written < len(payload):  # a full pipe takes part; the writer drains it
                written += os.write(self._pipe, payload[written:])
        except OSError:  # the writer process is gone: say why
            self._fail()

    def sync(self) -> None:
        """Flush, then wait until the writer process has everything so far on disk.

        Raises:
            LogWriteError: if the writer process failed or does not answer.
        """
        if self.closed:
            return
        self._tokens += 1
        self._buf += b"F" + logproc.LONG.pack(self._tokens)
        self.flush()
        out = self._proc.stdout.fileno()
        deadline = _clock() + WAIT_SECONDS
        got = b""
        while len(got) < 4:
            ready, _, _ = select.select([out], [], [], max(0.0, deadline - _clock()))
            if not ready:
                raise LogWriteError(f"the log writer for {self.path} does not answer")
            chunk = os.read(out, 4 - len(got))
            if not chunk:
                self._fail()
            got += chunk

    def _finish(self) -> tuple[int, str]:
        """Close the pipe and wait for the writer process; its exit status and last error line."""
        self.closed = True
        try:
            _, err = self._proc.communicate(timeout=WAIT_SECONDS)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.communicate()
            return -1, "the log writer did not finish"
        except (OSError, ValueError):  # the pipe broke as it closed: the process is gone
            self._proc.wait()
            err = self._proc.stderr.read() if self._proc.stderr else b""
        lines = err.decode(errors="replace").strip().splitlines()
        return self._proc.returncode, lines[-1] if lines else "the log writer stopped"

    def _fail(self) -> None:
        _, reason = self._finish()
        raise LogWriteError(f"cannot write session log {self.path}: {reason}")

    def end(self, session, reason: str) -> None:
        """Record the closing ``end`` (with the final Q-table) and close the log."""
        self._line(json_line({
            "type": "end", "reason": reason, "steps": session.step_count,
            "episodes": len(session.episodes), "epsilon": session.agent.epsilon,
            "q": session.q.tolist(),
        }))
        self.close()

    def close(self) -> None:
        """Send what is left, and wait for the writer process to write and sync it. Idempotent.

        Raises:
            LogWriteError: if the writer process failed.
        """
        if self.closed:
            return
        self.flush()
        status, reason = self._finish()
        if status != 0:
            raise LogWriteError(f"cannot write session log {self.path}: {reason}")

    def __del__(self) -> None:  # a writer dropped without close: let the process finish
        proc = getattr(self, "_proc", None)
        if proc is not None and not self.closed:
            try:
                if self._buf:
                    os.write(self._pipe, self._buf)
                proc.stdin.close()
            except (OSError, ValueError):
                pass


def _describe(exc: OSError) -> str:
    return "the disk is full" if exc.errno == 28 else _reason(exc)


def sessions_dir(explicit: str | Path | None = None) -> Path:
    """The sessions folder: ``explicit``, else ``$TUI_IRL_SESSIONS``, else ``./sessions``."""
    if explicit:
        return Path(explicit)
    env = os.environ.get("TUI_IRL_SESSIONS")
    return Path(env) if env else Path("sessions")


def new_log_path(folder: Path, config: SessionConfig, *, now: _dt.datetime | None = None) -> Path:
    """A fresh ``<UTC timestamp>-<algo>-s<seed>[-<name>].jsonl`` path in ``folder`` (made if missing).

    The name never collides with an existing file: ``-2``, ``-3``, … are added if needed (the
    writer's exclusive create is the final guard).

    Raises:
        LogWriteError: if the folder cannot be made.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise LogWriteError(f"sessions folder {folder} is not a folder") from None
    except OSError as exc:
        raise LogWriteError(f"cannot create sessions folder {folder}: {_reason(exc)}") from None
    if not folder.is_dir():
        raise LogWriteError(f"sessions folder {folder} is not a folder")
    stamp = (now or _dt.datetime.now(_dt.timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    stem = f"{stamp}-{config.algo}-s{config.seed}" + (f"-{config.name}" if config.name else "")
    path = folder / f"{stem}.jsonl"
    n = 2
    while path.exists():
        path = folder / f"{stem}-{n}.jsonl"
        n += 1
    return path


def open_log(config: SessionConfig, folder: str | Path | None = None, *, parent: dict | None = None,
             study: dict | None = None) -> LogWriter:
    """Create a new log for ``config`` in the sessions folder, retrying if a name is taken.

    ``parent`` and ``study`` go into the header as :class:`LogWriter` describes.
    """
    base = sessions_dir(folder)
    for _ in range(100):
        path = new_log_path(base, config)
        try:
            return LogWriter(path, config, parent=parent, study=study)
        except LogWriteError:
            if not path.exists():
                raise
    raise LogWriteError(f"cannot find a free log file name in {base}")
