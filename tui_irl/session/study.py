"""The study model: participants, their order, progress and answers, resume, and locks.

A study lives in ``STUDIES_DIR/<study name>/``::

    study.json                     the study: protocol hash, participants in order of arrival
    <participant>/progress.json    the participant: order, what is done, answers (atomic writes)
    <participant>/*.jsonl          one session log per condition (and the practice), never overwritten
    .locks/<participant>.lock      flock-ed while that participant runs (pid, host, since inside)

Use::

    protocol = load_protocol("q-vs-sarsa.toml")
    study = Study(protocol, studies_dir)          # refuses a changed protocol unless force=True
    with study.participant("p07") as person:      # the lock; LockHeld if another process holds it
        if person.finished: ...                   # told so, nothing new recorded
        person.begin()                            # after consent: registers (index, order)
        while (item := person.next_item()) is not None:
            kind, entry = item                    # ("session", entry) or ("questions", entry)
            if kind == "session":
                config, header = person.start(entry, seed=1)   # header: the log's study object
                writer = open_log(config, person.folder, study=header)
                person.running(entry, writer)     # the writer, or its path
                ... train, close the log ...
                person.complete(entry)            # or person.interrupt(entry)
            else:
                person.answer(entry, [5, 6])      # one whole number (or None) per question

A participant killed mid-condition (SIGKILL, SIGHUP) leaves ``status: "running"`` behind; the next
:meth:`Study.participant` marks it interrupted — the log is kept, listed under ``interrupted`` and
left out of the analysis — and the condition is run again from the start. So does a condition
marked done whose log is cut short (:func:`cut_short`: no ``end`` record, or fewer episodes than
it asks for). Progress is written through :func:`write_json_atomic` (temporary file, fsync,
rename), so it is always either the old or the new version; it is read by :func:`read_json`,
which checks the whole file against its declared shape (:mod:`tui_irl.session.study_files`) and
names the field that is wrong. :func:`study_status` summarises a study folder for
``tui-irl study status``.

The lock (:class:`Lock`) is ``flock`` on the lock file: the kernel lets it go when its holder
ends, however it ends, so there is no stale lock to detect, and a second process is refused at
once with the holder's pid, host and start. (POSIX only: ``fcntl``.)
"""

from __future__ import annotations

import datetime as _dt
import errno
import json
import os
import re
import stat
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from tui_irl.base import locks
from tui_irl.base.atomic import describe, write_atomic
from tui_irl.base.errors import UserError
from tui_irl.base.files import UnreadableFile, make_folders, path_too_long, read_regular, shortened
from tui_irl.base.textsafe import shown
from tui_irl.session.config import SessionConfig
from tui_irl.session.logline import digest, json_line, split_hash
from tui_irl.session.protocol import (
    NAME_RE,
    PRACTICE,
    Protocol,
    ProtocolError,
    balanced_latin_square,
    condition_order,
    load_protocol,
)
from tui_irl.session.study_files import (
    DONE,
    MAX_QUERY,
    MAX_QUERY_NAME,
    MAX_QUERY_VALUE,
    MAX_VISITS,
    PROGRESS_FORMAT,
    RUNNING,
    SHAPES,
    STUDY_FORMAT,
    TODO,
    ShapeError,
    check,
)

if TYPE_CHECKING:
    from tui_irl.session.writer import LogWriter

STUDY_FILE = "study.json"
PROGRESS_FILE = "progress.json"
MAX_STUDY_FILE_BYTES = 16 << 20
"""The largest ``study.json`` or ``progress.json`` read (a participant's is a few KiB)."""
REGISTRY_WAIT_SECONDS = 5.0
"""How long a participant who registers waits for others registering at the same moment."""
class StudyError(UserError):
    """A study folder or participant that cannot be used as asked."""


class LockHeld(StudyError, locks.LockHeld):
    """A participant's lock that another process holds; the message names it."""


class Lock(locks.Lock):
    """The participant lock (:class:`tui_irl.base.locks.Lock`), its errors a :class:`StudyError`."""

    error = StudyError
    held_error = LockHeld


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")


def studies_dir(explicit: str | Path | None = None) -> Path:
    """The studies folder: ``explicit``, else ``$TUI_IRL_STUDIES``, else ``./studies``."""
    if explicit:
        return Path(explicit)
    env = os.environ.get("TUI_IRL_STUDIES")
    return Path(env) if env else Path("studies")


def check_folder(path: str | Path, what: str) -> Path:
    """``path`` as a folder to read or to make, or a :class:`StudyError` naming ``what`` and the path.

    Refused: a path the system cannot take (a name over 255 bytes, a path over 4096), one that
    is a file or a device (``/dev/full``), one that lies under a file.
    """
    path = Path(path)
    too_long = path_too_long(path)
    if too_long:
        raise StudyError(f"{what} {_abridged(path)}: {too_long}")
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return path  # made when something is written into it
    except OSError as exc:
        reason = "under a file, not a folder" if exc.errno == errno.ENOTDIR else describe(exc)
        raise StudyError(f"{what} {_abridged(path)}: {reason}") from None
    if not stat.S_ISDIR(mode):
        raise StudyError(f"{what} {_abridged(path)}: not a folder")
    return path


def _same_folder(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name the same folder (``b`` may not exist yet)."""
    try:
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):
        return False


def _abridged(path: str | Path) -> str:
    """A path as a message names it: shortened around ``…`` if it is very long."""
    return shortened(path, 200)


def write_json_atomic(path: Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` atomically (:func:`tui_irl.base.atomic.write_atomic`).

    Raises:
        StudyError: if it cannot be written (the old file, if any, is left as it was).
    """
    text = json.dumps(data, indent=2, ensure_ascii=False) + "\n"
    try:
        write_atomic(path, text.encode("utf-8"), replace=True)
    except OSError as exc:
        raise StudyError(f"cannot write {_abridged(path)}: {describe(exc)}") from None


def check_query(pairs: Sequence[tuple[str, str]]) -> dict[str, str]:
    """The parameters of the address a participant came with, as data to record (not to act on).

    At most :data:`MAX_QUERY` of them, each name given once, names of 1 to :data:`MAX_QUERY_NAME`
    characters, values of up to :data:`MAX_QUERY_VALUE`. Any character is kept as it is (shown
    escaped) but NUL, which no command line carries, and a lone surrogate, which is no text.

    Raises:
        StudyError: naming the parameter at fault.
    """
    if len(pairs) > MAX_QUERY:
        raise StudyError(f"the address has {len(pairs):,} parameters; at most {MAX_QUERY} are taken")
    query: dict[str, str] = {}
    for name, value in pairs:
        what = f"parameter '{shown(name[:MAX_QUERY_NAME])}'"
        if not 1 <= len(name) <= MAX_QUERY_NAME:
            raise StudyError(f"a parameter's name must be 1 to {MAX_QUERY_NAME} characters long, not {len(name):,}")
        if len(value) > MAX_QUERY_VALUE:
            raise StudyError(f"{what} is {len(value):,} characters long; at most {MAX_QUERY_VALUE:,}")
        if name in query:
            raise StudyError(f"{what} is given twice")
        for text in (name, value):
            if "\x00" in text or re.search("[\ud800-\udfff]", text):
                raise StudyError(f"{what} holds a NUL or a lone surrogate, which is no text")
        query[name] = value
    return query


def read_json(path: Path, kind: str) -> dict:
    """Read a study's JSON file of format ``kind`` and check it against its shape (:mod:`.study_files`).

    Raises:
        StudyError: naming the file and, for a damaged one, the field that is wrong and how.
    """
    try:
        data = json.loads(read_regular(path, MAX_STUDY_FILE_BYTES).decode("utf-8"))
    except UnreadableFile as exc:
        raise StudyError(f"{_abridged(path)}: cannot read: {exc}") from None
    except RecursionError:
        raise StudyError(f"{_abridged(path)}: not valid JSON (nested too deeply)") from None
    except ValueError as exc:  # UnicodeDecodeError included
        raise StudyError(f"{_abridged(path)}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != kind:
        raise StudyError(f"{_abridged(path)}: not a {kind} file")
    try:
        check(data, SHAPES[kind])
    except ShapeError as exc:
        raise StudyError(f"{_abridged(path)}: {exc}") from None
    if kind == PROGRESS_FORMAT and data["participant"] != path.parent.name:
        raise StudyError(f"{_abridged(path)}: participant is {data['participant']!r}, but the file is in "
                         f"the folder of {path.parent.name!r}")
    return data


def _exists(path: Path) -> bool:
    """Whether ``path`` exists (a path the system cannot take is a :class:`StudyError` naming it)."""
    try:
        return path.exists()
    except OSError as exc:
        raise StudyError(f"{_abridged(path)}: {describe(exc)}") from None


MAX_END_BYTES = 64 << 20
"""The most of a log's end :func:`cut_short` reads to find its last line (the end record holds
the Q-table: about 330 KB on the largest layout)."""


def _last_line(f) -> bytes:
    """The last line of the open binary file ``f`` (read from the end, at most :data:`MAX_END_BYTES`)."""
    size = f.seek(0, os.SEEK_END)
    chunk = 1 << 16
    while True:
        start = max(0, size - chunk)
        f.seek(start)
        tail = f.read(size - start)
        cut = tail.rfind(b"\n", 0, len(tail) - 1)
        if cut >= 0 or start == 0 or chunk >= MAX_END_BYTES:
            return tail[cut + 1:]
        chunk *= 4


def _ends(log: Path) -> tuple[bytes, bytes] | None:
    """The first and the last line of a log, or None if it is not a regular file that can be read."""
    try:
        fd = os.open(log, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO would block the open for ever
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                return None
            return f.readline(MAX_END_BYTES), _last_line(f)
    except OSError:
        return None


def cut_short(log: Path) -> str | None:
    """Why the log of a condition marked done is not a whole session, or None if it is one.

    A whole session's log ends with its ``end`` record after as many episodes as its header asks
    for; only the first and the last line are read. A log cut short (a copy broken off, a disk
    that lost its end) is set aside as interrupted by :class:`Participant`, shown so by
    :func:`study_status` and left out by the report. A log that cannot be read at all is not
    judged here (None): the report says why it leaves it out.
    """
    ends = _ends(log)
    if ends is None:
        return None
    first, last = ends
    try:
        asked = json.loads(first)["config"]["episodes"]
    except (ValueError, RecursionError, KeyError, TypeError):
        return None
    if not last.endswith(b"\n"):
        return "cut short: its log ends in the middle of a line"
    try:
        end = json.loads(last)
    except (ValueError, RecursionError):
        return "cut short: its last line is not a record"
    if not isinstance(end, dict) or end.get("type") != "end":
        return "cut short: its log has no end record"
    episodes = end.get("episodes")
    if isinstance(asked, int) and isinstance(episodes, int) and episodes < asked:
        return f"cut short: its log holds {episodes} of {asked} episodes"
    return None


VERIFIED, UNPROTECTED, FAILED = "verified", "unprotected", "failed"
"""What :func:`answers_check` finds: answers that match their digest, answers recorded without one
(by a version before digests), answers that do not match theirs (or lost it)."""


def answers_digest(data: dict, entry: dict, folder: Path) -> str:
    """The digest of ``entry``'s answers: the next link of its session log's hash chain.

    It is the log chain's :func:`~tui_irl.session.logline.digest` over the log's last digest
    (its ``end`` record's; nothing for a log without a chain) and the compact JSON of an
    ``answers`` record: study, participant, protocol hash, condition, position, log file name,
    the questions (text and scale) and the answers. So an answer changed in ``progress.json``, or
    answers moved to another condition or log, or a log swapped under them, no longer match.
    Like the log's chain it proves no author: anybody can compute it again (there is no key).
    """
    ends = _ends(folder / entry["log"]) if entry.get("log") else None
    parts = split_hash(ends[1].rstrip(b"\n")) if ends is not None else None
    previous = parts[1].encode() if parts is not None else b""
    record = {"type": "answers", "study": data["study"], "participant": data["participant"],
              "protocol_sha256": data["protocol_sha256"], "condition": entry["condition"],
              "position": entry["position"], "log": entry["log"], "questions": data["questions"],
              "answers": entry["answers"]}
    return digest(previous, json_line(record).encode())


def answers_check(data: dict, entry: dict, folder: Path) -> tuple[str, str]:
    """Whether ``entry``'s answers are the ones given: ``(state, why)``.

    ``state`` is :data:`VERIFIED`, :data:`UNPROTECTED` (no digest, in a file written before
    answer digests) or :data:`FAILED` (no match, or no digest in a file that gives every answer
    one). ``data`` is the participant's progress, ``folder`` the participant's folder (the log's).
    """
    carried = entry.get("answers_hash")
    if carried is None:
        if data.get("answers_hashed") is True:
            return FAILED, "their digest (answers_hash) is missing"
        return UNPROTECTED, "recorded without a digest (by a version before answer digests)"
    if carried != answers_digest(data, entry, folder):
        return FAILED, "they do not match their digest: changed after they were given, or moved to another log"
    return VERIFIED, "they match their digest"


class Study:
    """A study's folder for one protocol.

    Args:
        protocol: the validated protocol.
        root: the studies folder (default: :func:`studies_dir`).
        force: accept a protocol whose hash differs from the one the study started with (the new
            hash is recorded, with the old ones in ``history``).

    Raises:
        StudyError: if the folder belongs to another study, or the protocol changed after
            participants started and ``force`` is not given.
    """

    def __init__(self, protocol: Protocol, root: str | Path | None = None, *, force: bool = False) -> None:
        self.protocol = protocol
        self.folder = studies_dir(root) / protocol.name
        self.force = force
        self._file = self.folder / STUDY_FILE
        if _exists(self._file):
            data = read_json(self._file, STUDY_FORMAT)
            if data.get("protocol_sha256") != protocol.sha256 and not force:
                raise StudyError(
                    f"{protocol.path} has changed since participants started {self.folder} (its hash "
                    f"differs from the recorded one); run with --force to go on with the new protocol"
                )

    def _lock(self, name: str, what: str) -> Lock:
        return Lock(self.folder / ".locks" / f"{name}.lock", what)

    def registry(self) -> dict:
        """The contents of ``study.json`` (an empty registry before the first participant)."""
        if _exists(self._file):
            return read_json(self._file, STUDY_FORMAT)
        return {"format": STUDY_FORMAT, "version": 1, "name": self.protocol.name,
                "protocol": str(self.protocol.path), "protocol_sha256": self.protocol.sha256,
                "order": self.protocol.order, "conditions": list(self.protocol.condition_names),
                "history": [], "participants": []}

    def _register(self, participant: str) -> int:
        """Add ``participant`` in order of arrival; returns its index (from 0)."""
        lock = self._lock("_study", f"study {self.protocol.name}'s registry")
        deadline = time.monotonic() + REGISTRY_WAIT_SECONDS
        while True:  # another participant registering holds it for a moment
            try:
                lock.acquire()
                break
            except LockHeld:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.02)
        with lock:
            data = self.registry()
            if data["protocol_sha256"] != self.protocol.sha256:  # allowed by force in __init__
                data["history"].append({"protocol_sha256": data["protocol_sha256"], "until": _now()})
                data["protocol_sha256"] = self.protocol.sha256
            if participant not in data["participants"]:
                data["participants"].append(participant)
            make_folders(self.folder, StudyError)
            write_json_atomic(self._file, data)
            return data["participants"].index(participant)

    def participant(self, participant: str) -> Participant:
        """The participant ``participant``, locked for this process (use it in a ``with``).

        Raises:
            StudyError: for a bad id, or if another live process runs this participant.
        """
        if not isinstance(participant, str) or not NAME_RE.fullmatch(participant):
            raise StudyError(f"participant id must be 1-64 letters, digits, '.', '_' or '-', not {participant!r}")
        lock = self._lock(participant, f"participant {participant} of study {self.protocol.name}")
        lock.acquire()
        try:
            return Participant(self, participant, lock)
        except BaseException:
            lock.release()
            raise


class Participant:
    """One participant's progress through the protocol (made by :meth:`Study.participant`)."""

    def __init__(self, study: Study, participant: str, lock: Lock) -> None:
        self.study = study
        self.id = participant
        self.lock = lock
        self.folder = study.folder / participant
        self.file = self.folder / PROGRESS_FILE
        self.recovered: list[str] = []
        self._visit: dict | None = None
        """A visit recorded before the participant began (:meth:`visited`): written by :meth:`begin`."""
        """Logs this call found interrupted (a kill, a dropped connection, a log cut short) and set aside."""
        self.data: dict | None = read_json(self.file, PROGRESS_FORMAT) if _exists(self.file) else None
        if self.data is not None:
            for entry in self.data["sessions"]:
                if entry["status"] == RUNNING:
                    self.recovered.append(entry["log"])
                    self._set_aside(entry, "interrupted")
                elif entry["status"] == DONE and entry["condition"] != PRACTICE:
                    short = cut_short(self.folder / entry["log"])
                    if short is not None:  # done, but its log is not a whole session: run again
                        self.recovered.append(entry["log"])
                        self._set_aside(entry, short)
                        blank = self._entry(entry["condition"], 0)
                        entry.update(done=None, answers=blank["answers"], answers_hash=None)
                        self.data["finished"] = None
            if self.recovered:
                self.save()

    # --- state ------------------------------------------------------------------------------------
    @property
    def started(self) -> bool:
        """Whether the participant is registered (consent given, if the protocol asks for it)."""
        return self.data is not None

    @property
    def finished(self) -> bool:
        """Whether every condition is done and every questionnaire answered."""
        return self.data is not None and self.data.get("finished") is not None

    @property
    def order(self) -> list[str]:
        return list(self.data["order"]) if self.data else []

    @property
    def sessions(self) -> list[dict]:
        """The entries in running order: the practice (if any), then the conditions."""
        return self.data["sessions"] if self.data else []

    def progress(self, entry: dict) -> tuple[int, int]:
        """``(position, k)``: the entry's place among the ``k`` conditions (0 for the practice)."""
        return entry["position"], len(self.study.protocol.conditions)

    # --- registering --------------------------------------------------------------------------------
    def begin(self, *, simulated: bool = False) -> None:
        """Register the participant (after consent): index, order and an empty progress file.

        ``simulated``: a headless run with a teacher (recorded as such; no consent is asked).
        Does nothing for a participant already registered.
        """
        if self.data is not None:
            return
        protocol = self.study.protocol
        index = self.study._register(self.id)
        order = condition_order(protocol, self.id, index)
        sessions = []
        if protocol.practice is not None:
            sessions.append(self._entry(PRACTICE, 0))
        sessions += [self._entry(name, i) for i, name in enumerate(order, start=1)]
        make_folders(self.folder, StudyError)
        self.data = {
            "format": PROGRESS_FORMAT, "version": 1, "study": protocol.name, "participant": self.id,
            "index": index, "order_method": protocol.order, "order": order,
            "protocol_sha256": protocol.sha256, "simulated": simulated,
            "consent": _now() if protocol.consent and not simulated else None,
            "created": _now(), "updated": _now(), "finished": None,
            "questions": [{"text": q.text, "low": q.low, "high": q.high, "labels": list(q.labels)}
                          for q in protocol.questions],
            "sessions": sessions, "answers_hashed": True,
        }
        if self._visit is not None:
            self.data["visits"] = [self._visit]
        self.save()

    def visited(self, query: dict[str, str]) -> None:
        """Record the parameters of the address the participant came with (``study serve``).

        Kept with the time under ``visits`` (the latest :data:`MAX_VISITS`); before the
        participant has begun, :meth:`begin` writes it (one who declines consent leaves nothing).
        Does nothing for an address without parameters.
        """
        if not query:
            return
        visit = {"at": _now(), "query": dict(query)}
        if self.data is None:
            self._visit = visit
            return
        self.data["visits"] = [*self.data.get("visits", []), visit][-MAX_VISITS:]
        self.save()

    def _entry(self, condition: str, position: int) -> dict:
        return {"condition": condition, "position": position, "status": TODO, "log": None, "seed": None,
                "started": None, "done": None, "interrupted": [],
                "answers": None if condition != PRACTICE and self.study.protocol.questions else [],
                "answers_hash": None}

    def _progress(self) -> dict:
        """The progress file's contents.

        Raises:
            StudyError: if the participant has not begun.
        """
        if self.data is None:
            raise StudyError(f"participant {self.id} has not begun")
        return self.data

    def save(self) -> None:
        """Write the progress file atomically."""
        data = self._progress()
        data["updated"] = _now()
        write_json_atomic(self.file, data)

    # --- the flow -----------------------------------------------------------------------------------
    def next_item(self) -> tuple[str, dict] | None:
        """What comes next: ``("session", entry)``, ``("questions", entry)``, or None when finished."""
        data = self._progress()
        for entry in data["sessions"]:
            if entry["status"] != DONE:
                return "session", entry
            if entry["answers"] is None:
                return "questions", entry
        if data["finished"] is None:
            data["finished"] = _now()
            self.save()
        return None

    def start(self, entry: dict, *, seed: int, teacher: str | None = None) -> tuple[SessionConfig, dict]:
        """The configuration and the header's ``study`` object of ``entry``'s session.

        Returns:
            ``(config, header)`` for :func:`~tui_irl.session.writer.open_log` (``study=header``).
        """
        protocol = self.study.protocol
        try:
            condition = protocol.condition(entry["condition"])
        except KeyError:
            raise StudyError(f"participant {self.id}'s condition {entry['condition']!r} is not in "
                             f"{protocol.path} any more") from None
        config = condition.config(seed, teacher=teacher)
        header = {"name": protocol.name, "participant": self.id, "condition": entry["condition"],
                  "position": entry["position"], "protocol_sha256": protocol.sha256}
        return config, header

    def running(self, entry: dict, log: str | os.PathLike | LogWriter) -> None:
        """Record that ``entry``'s session is being written to ``log``.

        Args:
            entry: the entry :meth:`next_item` gave.
            log: the session's log: the :class:`~tui_irl.session.writer.LogWriter` that
                :func:`~tui_irl.session.writer.open_log` returned for :attr:`folder`, its path, or
                the file's name in :attr:`folder`.

        Raises:
            StudyError: for a log outside the participant's folder (the study would not find it).
        """
        path = log if isinstance(log, (str, os.PathLike)) else getattr(log, "path", None)
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError(f"log must be a LogWriter or a path, not {type(log).__name__}")
        path = Path(path)
        if path.parent != Path() and not _same_folder(path.parent, self.folder):
            raise StudyError(f"session log {_abridged(path)} is not in participant {self.id}'s folder "
                             f"{_abridged(self.folder)}: open it with open_log(config, participant.folder, study=…)")
        entry.update(status=RUNNING, log=path.name, started=_now())
        self.save()

    def complete(self, entry: dict, seed: int | None = None) -> None:
        """Record that ``entry``'s session used up its episodes and its log is closed."""
        entry.update(status=DONE, done=_now())
        if seed is not None:
            entry["seed"] = seed
        self.save()

    def interrupt(self, entry: dict, reason: str = "interrupted") -> None:
        """Record that ``entry``'s session stopped early: its log is kept, set aside, run again."""
        if entry["status"] == RUNNING:
            self._set_aside(entry, reason)
            self.save()

    def _set_aside(self, entry: dict, reason: str) -> None:
        if entry["log"]:
            entry["interrupted"].append({"log": entry["log"], "reason": reason, "at": _now()})
        entry.update(status=TODO, log=None, started=None)

    def answer(self, entry: dict, answers: Sequence[int | None]) -> None:
        """Record the questionnaire of ``entry`` (one value, or None if skipped, per question).

        Raises:
            StudyError: for the wrong number of answers or one outside its question's scale.
        """
        questions = self.study.protocol.questions
        if len(answers) != len(questions):
            raise StudyError(f"{len(questions)} answers expected, not {len(answers)}")
        for q, a in zip(questions, answers, strict=True):
            if a is not None and (isinstance(a, bool) or not isinstance(a, int) or not q.low <= a <= q.high):
                raise StudyError(f"answer {a!r} to {q.text!r} is not on its scale {q.low}-{q.high}")
        entry["answers"] = list(answers)
        entry["answers_hash"] = answers_digest(self._progress(), entry, self.folder)
        self.save()

    def close(self) -> None:
        """Release the participant's lock."""
        self.lock.release()

    def __enter__(self) -> Participant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_study_folder(study_folder: str | Path | Study) -> Path:
    """``study_folder`` as a study's folder (``STUDIES_DIR/<study name>``), or a :class:`StudyError`.

    The error names the folder and, for a common mistake — the studies folder itself, a
    participant's folder, a file — the folder to give instead.
    """
    if isinstance(study_folder, Study):
        return study_folder.folder
    if not isinstance(study_folder, (str, os.PathLike)):
        raise TypeError(f"study_folder must be a path or a Study, not {type(study_folder).__name__}")
    hint = "give the study's folder, STUDIES_DIR/<study name>"
    try:
        root = check_folder(study_folder, "study folder")
    except StudyError as exc:  # a file, a path under a file, a path too long
        raise StudyError(f"{exc} ({hint})") from None
    if not _exists(root):
        raise StudyError(f"{_abridged(root)}: no such study folder ({hint})")
    if _exists(root / STUDY_FILE) or list(root.glob(f"*/{PROGRESS_FILE}")):
        return root
    if _exists(root / PROGRESS_FILE):
        raise StudyError(f"{_abridged(root)}: a participant's folder, not a study's: give the study's folder, "
                         f"{_abridged(root.parent)}")
    studies = sorted(p.parent.name for p in root.glob(f"*/{STUDY_FILE}"))
    if studies:
        shown_names = ", ".join(studies[:5]) + (", …" if len(studies) > 5 else "")
        raise StudyError(f"{_abridged(root)}: a folder of studies, not a study's folder: give one of them, "
                         f"{_abridged(root / studies[0])} ({shown_names})")
    raise StudyError(f"{_abridged(root)}: not a study folder (no {STUDY_FILE}, no participants; {hint})")


def participant_files(folder: Path) -> list[Path]:
    """The progress files of a study folder, in order of arrival where ``study.json`` says it."""
    found = {p.parent.name: p for p in folder.glob(f"*/{PROGRESS_FILE}")}
    order: list[str] = []
    if _exists(folder / STUDY_FILE):
        order = [p for p in read_json(folder / STUDY_FILE, STUDY_FORMAT)["participants"] if p in found]
    order += sorted(set(found) - set(order))
    return [found[p] for p in order]


def study_status(study_folder: str | Path | Study) -> list[dict]:
    """Per participant of the study in ``study_folder``: order, and each condition's state.

    Args:
        study_folder: the study's own folder, ``STUDIES_DIR/<study name>`` (the one that holds
            ``study.json`` and a folder per participant: :attr:`Study.folder`), or the
            :class:`Study`.

    Returns:
        A row per participant, in order of arrival: ``{"participant", "index", "order",
        "finished", "conditions": {name: state}, "interrupted": n, "practice": state or None,
        "running": bool, "simulated": bool}``. A state is ``done``, ``questionnaire`` (done, not
        yet answered), ``running``, ``interrupted`` (interrupted and not yet done again, or a
        log cut short) or ``to do``; ``running`` tells whether a live process holds the
        participant's lock; ``simulated``, whether a teacher stood in for the participant
        (``study run --headless``).

    Raises:
        StudyError: if the folder is not a study's folder; the message says which folder to give
            instead when it is the studies folder, a participant's folder or a file.
    """
    root = check_study_folder(study_folder)
    rows = []
    for path in participant_files(root):
        data = read_json(path, PROGRESS_FORMAT)
        states: dict[str, str] = {}
        practice = None
        cut = 0
        for entry in data["sessions"]:
            if entry["status"] == DONE and entry["condition"] != PRACTICE and cut_short(path.parent / entry["log"]):
                state = "interrupted"  # as the next `study run` will find it
                cut += 1
            elif entry["status"] == DONE:
                state = "done" if entry["answers"] is not None else "questionnaire"
            elif entry["status"] == RUNNING:
                state = "running"
            else:
                state = "interrupted" if entry["interrupted"] else "to do"
            if entry["condition"] == PRACTICE:
                practice = state
            else:
                states[entry["condition"]] = state
        lock = Lock(root / ".locks" / f"{data['participant']}.lock", "")
        rows.append({"participant": data["participant"], "index": data["index"], "order": data["order"],
                     "simulated": data.get("simulated") is True,
                     "finished": None if cut else data["finished"], "conditions": states, "practice": practice,
                     "interrupted": cut + sum(len(e["interrupted"]) for e in data["sessions"]),
                     "running": lock.holder() is not None})
    return rows


__all__ = [
    "PRACTICE",
    "Lock",
    "LockHeld",
    "Participant",
    "Protocol",
    "ProtocolError",
    "Study",
    "StudyError",
    "answers_check",
    "answers_digest",
    "balanced_latin_square",
    "check_folder",
    "check_study_folder",
    "check_query",
    "condition_order",
    "cut_short",
    "load_protocol",
    "participant_files",
    "read_json",
    "studies_dir",
    "study_status",
    "write_json_atomic",
]
