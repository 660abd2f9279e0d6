"""Replay verification: rebuild a session from its log and check every record, bit for bit.

The session is rebuilt from the header's configuration and seed; each logged decision is fed to
it again (a teacher's decisions are asked of the teacher again and must agree), and everything
the rebuilt session produces — proposals, rewards, next states, Q rows, episode summaries, the
final Q-table — must equal the log exactly (floats compared by their bits). A session that was
continued past its episode budget is continued in the replay as well. A log that a crash cut
short (no end record) is checked as far as it goes.

The records are made by the rules of the log's schema (:class:`~tui_irl.session.loop.Session`'s
``schema``): a schema 1 or 2 log by the older ones (the human reward recorded as given, used or
not; a SARSA veto of the entry of an update that waited showing that update's value), a schema 3
log by the current ones. A ``model:PATH`` teacher decides by the rates its schema 3 header
records (``teacher_model``); a schema 2 log has none, so the logs PATH names are fitted again.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tui_irl.session.log import SessionLog
from tui_irl.session.logline import CHAINED, SELF_CONTAINED
from tui_irl.session.loop import STEP_FIELDS, Episode, Session, Sink, Step
from tui_irl.session.model_teacher import FittedRates as Rates
from tui_irl.session.writer import open_log

if TYPE_CHECKING:
    from tui_irl.session.model_teacher import FittedRates


class Mismatch(Exception):
    """The rebuilt session differs from the log; the message says where and how."""


@dataclass
class VerifyReport:
    """What :func:`verify` found."""

    ok: bool
    steps: int
    """Step records checked."""
    episodes: int
    """Episode records checked."""
    undos: int
    message: str = ""
    """The first difference, when not ok."""
    line: int | None = None
    """The log line of the first difference."""
    notes: tuple[str, ...] = ()
    """What the check could not cover: no hash chain (schema 1), no end record."""


def _same(a: object, b: object) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b or (type(a) is bool and type(b) is bool and a == b)
    if isinstance(a, float) or isinstance(b, float):
        if not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
            return False
        fa, fb = float(a), float(b)
        return fa.hex() == fb.hex() or (math.isnan(fa) and math.isnan(fb))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _where(rec: dict) -> str:
    if rec["type"] == "step":
        return f"step {rec['step']} (episode {rec['episode']}, t {rec['t']})"
    if rec["type"] == "episode":
        return f"episode {rec['episode']} summary"
    return f"{rec['type']} record"


class _LogEnds(Exception):
    """A log without an end record stopped here (a crash): nothing more to check."""


class _Checker:
    """A sink that compares what the rebuilt session reports with the next logged record."""

    def __init__(self, records: deque, complete: bool) -> None:
        self.records = records
        self.complete = complete
        self.steps = 0
        self.episodes = 0

    def _expect(self, kind: str) -> dict:
        if not self.records:
            if not self.complete:  # the crash came before this record was written
                raise _LogEnds
            raise Mismatch(f"the replay made a {kind} record after the end of the log")
        rec = self.records.popleft()
        if rec["type"] != kind:
            raise Mismatch(f"{_where(rec)}: log has a {rec['type']} record, the replay made a {kind} record", rec)
        return rec

    def _compare(self, rec: dict, produced: dict, fields) -> None:
        for name in fields:
            if not _same(rec[name], produced[name]):
                raise Mismatch(f"{_where(rec)}: {name} differs: log {rec[name]!r}, replay {produced[name]!r}", rec)

    def step(self, step: Step) -> None:
        rec = self._expect("step")
        self._compare(rec, step.as_record(), STEP_FIELDS)
        self.steps += 1

    def undo(self, step: int, episode: int, t: int, state: int) -> None:
        rec = self._expect("undo")
        self._compare(rec, {"step": step, "episode": episode, "t": t}, ("step", "episode", "t"))

    def episode(self, ep: Episode) -> None:
        rec = self._expect("episode")
        self._compare(rec, ep.as_record(), Episode._fields)
        self.episodes += 1

    def end(self, session: Session, reason: str) -> None:
        rec = self._expect("end")
        produced = {"reason": reason, "steps": session.step_count, "episodes": len(session.episodes),
                    "epsilon": session.agent.epsilon, "q": session.q.tolist()}
        self._compare(rec, produced, ("steps", "episodes", "epsilon", "q"))

    def resume(self, session: Session, episodes: int) -> None:
        rec = self._expect("resume")
        self._compare(rec, {"episodes": episodes}, ("episodes",))


def rebuild(log: SessionLog, *, sink: Sink | None = None, until: Callable[[dict], bool] | None = None,
            frames: int | None = None) -> Session:
    """Rebuild the session of ``log`` by feeding it the logged decisions (no checks).

    Args:
        log: the session log.
        sink: an optional sink for the rebuilt session (a branch's new log gets every record).
        until: stop before the first step record for which this returns True.
        frames: stop after this many step and undo records (a replay's position).

    Returns:
        The session in the state after the records that were applied.
    """
    session = Session(log.config, sink=sink, teacher_model=teacher_model(log))
    done = 0
    for rec in log.records:
        kind = rec["type"]
        if kind in ("step", "undo") and frames is not None and done >= frames:
            break
        if kind == "step":
            if until is not None and until(rec):
                break
            _apply_step(session, rec)
            done += 1
        elif kind == "undo":
            session.undo()
            done += 1
        elif kind == "end":
            if frames is not None and done >= frames:
                break  # a branch from the very end goes on from an open session
            session.close(rec["reason"])
        elif kind == "resume":
            session.resume(rec["episodes"] - session.episodes_target)
    return session


def _apply_step(session: Session, rec: dict) -> None:
    if session.finished:  # the person continued past the budget
        session.extend(1)
    who = rec["who"]
    if who.startswith("teacher:"):  # asked again: its decision must agree with the log
        if who != session.teacher.who:
            raise Mismatch(f"{_where(rec)}: decided by {who}, but the session's teacher is {session.teacher.who}", rec)
        session.teacher_step()
    else:
        session.feedback(rec["decision"], rec["human_reward"], who=who, feedback=rec["feedback"],
                         response_ms=rec["response_ms"])


OLD_RULES_NOTE = "records of schema 1 and 2 (human rewards as given, used or not): checked by that schema's rules"
"""What verify adds to the notes of a schema 1 or 2 log."""


def teacher_model(log: SessionLog) -> FittedRates | None:
    """The rates a ``model:PATH`` teacher of ``log`` decides by, as its header records them.

    A :class:`~.model_teacher.FittedRates`, or None: another teacher, or a schema 2 log.
    """
    record = log.teacher_model
    if record is None:
        return None

    return Rates.from_record(record)


def verify(log: SessionLog) -> VerifyReport:
    """Rebuild the session of ``log`` and check every record against it.

    The records are made by the rules of the log's schema (see the module's text).

    Returns:
        A :class:`VerifyReport`; ``ok`` is False with the first difference in ``message``.

    Raises:
        UserError: for a schema 2 log of a ``model:PATH`` teacher whose logs cannot be fitted.
    """
    records = deque(log.records)
    checker = _Checker(records, complete=log.end is not None)
    session = Session(log.config, sink=checker, schema=log.schema, teacher_model=teacher_model(log))
    try:
        # Driven by the log's records; the checker takes them as the session reports them
        # (later, for records that wait for a SARSA update under veto).
        for rec in log.records:
            kind = rec["type"]
            if kind == "step":
                _apply_step(session, rec)
            elif kind == "undo":
                if not session.can_undo:
                    raise Mismatch(f"{_where(rec)}: the log undoes a step the replay cannot undo", rec)
                session.undo()
            elif kind == "end":
                session.close(rec["reason"])
            elif kind == "resume":
                session.resume(rec["episodes"] - session.episodes_target)
            elif kind != "episode":  # (episode records come with their last step)
                raise Mismatch(f"{_where(rec)}: the log has an {kind} record where the replay has none", rec)
        if records and checker.complete:
            raise Mismatch(f"{_where(records[0])}: the log has a record the replay did not make", records[0])
    except _LogEnds:
        pass
    except Mismatch as exc:
        differing = exc.args[1] if len(exc.args) > 1 else None
        return VerifyReport(False, checker.steps, checker.episodes, log.undos, exc.args[0],
                            differing.get("_line") if differing else None, notes=_notes(log))
    return VerifyReport(True, checker.steps, checker.episodes, log.undos, notes=_notes(log))


def _notes(log: SessionLog) -> tuple[str, ...]:
    """What verify says beside the replay: the hash chain, and a missing end record."""
    notes = []
    if log.schema >= CHAINED:
        notes.append(f"hash chain intact over {log.lines} lines")
    else:
        notes.append("no hash chain (schema 1): an edit of a person's decision cannot be detected")
    if log.schema < SELF_CONTAINED:
        notes.append(OLD_RULES_NOTE)
    if log.end is None:
        notes.append("no end record: the session did not close (a crash or a kill); "
                     "checked as far as the log goes")
    return tuple(notes)


def branch(log: SessionLog, frames: int, sessions_dir=None):
    """Rebuild the session of ``log`` after ``frames`` step and undo records into a new log.

    Training goes on from that exact state: Q-table, ε, robot, random state, teacher's budget.

    The new log's header names its parent: ``{"log": path, "step": n, "frame": frames}``. Its
    first records are the parent's up to the branch point, made again by the rebuilt session (so
    the new log replays on its own); a branch from the end of a finished session gets another
    budget of episodes.

    Returns:
        ``(session, writer)``, the session open and waiting for its next decision.

    Raises:
        UserError: if the new log cannot be created.
    """
    step = 0
    done = 0
    for rec in log.records:
        if rec["type"] in ("step", "undo"):
            if done >= frames:
                break
            step += 1 if rec["type"] == "step" else -1
            done += 1
    writer = open_log(log.config, sessions_dir, parent={"log": str(log.path), "step": step, "frame": frames},
                      teacher_model=teacher_model(log))
    try:
        session = rebuild(log, sink=writer, frames=frames)
        if session.closed:
            session.resume(log.config.episodes)
        elif session.finished:
            session.extend(log.config.episodes)
    except BaseException:
        writer.close()
        raise
    return session, writer
