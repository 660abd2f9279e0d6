"""The study model: participants, their order, progress and answers, resume, and locks.

A study lives in ``STUDIES_DIR/<study name>/``::

    study.json                     the study: protocol hash, participants in order of arrival
    <participant>/progress.json    the participant: order, what is done, answers (atomic writes)
    <participant>/*.jsonl          one session log per condition (and the practice), never overwritten
    .locks/<participant>.lock      held while that participant runs (pid and host inside)

Use::

    protocol = load_protocol("q-vs-sarsa.toml")
    study = Study(protocol, studies_dir)          # refuses a changed protocol unless force=True
    with study.participant("p07") as person:      # the lock; StudyError if held by a live process
        if person.finished: ...                   # told so, nothing new recorded
        person.begin()                            # after consent: registers (index, order)
        while (item := person.next_item()) is not None:
            kind, entry = item                    # ("session", entry) or ("questions", entry)
            if kind == "session":
                config, header = person.start(entry, seed=1)   # header: the log's study object
                writer = open_log(config, person.folder, study=header)
                person.running(entry, writer.path)
                ... train, close the log ...
                person.complete(entry)            # or person.interrupt(entry)
            else:
                person.answer(entry, [5, 6])      # one whole number (or None) per question

A participant killed mid-condition (SIGKILL, SIGHUP) leaves ``status: "running"`` behind; the next
:meth:`Study.participant` marks it interrupted — the log is kept, listed under ``interrupted`` and
left out of the analysis — and the condition is run again from the start. Progress is written
through :func:`write_json_atomic` (temporary file, fsync, rename), so it is always either the old
or the new version. :func:`study_status` summarises a study folder for ``tui-irl study status``.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
import time
from collections.abc import Sequence
from pathlib import Path

from tui_irl.errors import UserError
from tui_irl.session.protocol import (
    NAME_RE,
    PRACTICE,
    Protocol,
    ProtocolError,
    balanced_latin_square,
    condition_order,
    load_protocol,
)

STUDY_FILE = "study.json"
PROGRESS_FILE = "progress.json"
STUDY_FORMAT = "tui-irl-study"
PROGRESS_FORMAT = "tui-irl-study-participant"
TODO, RUNNING, DONE = "todo", "running", "done"
FRESH_LOCK_SECONDS = 5.0
"""A lock file that cannot be read yet is taken as held for this long (its maker may be writing it)."""


class StudyError(UserError):
    """A study folder or participant that cannot be used as asked."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")


def studies_dir(explicit: str | Path | None = None) -> Path:
    """The studies folder: ``explicit``, else ``$TUI_IRL_STUDIES``, else ``./studies``."""
    if explicit:
        return Path(explicit)
    env = os.environ.get("TUI_IRL_STUDIES")
    return Path(env) if env else Path("studies")


def write_json_atomic(path: Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` atomically: a temporary file, fsync, then rename.

    Raises:
        StudyError: if it cannot be written.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2, ensure_ascii=False)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise StudyError(f"cannot write {path}: {exc.strerror or exc}") from None


def read_json(path: Path, kind: str) -> dict:
    """Read a study's JSON file of format ``kind``.

    Raises:
        StudyError: naming the file if it cannot be read or is not that kind of file.
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise StudyError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise StudyError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != kind:
        raise StudyError(f"{path}: not a {kind} file")
    return data


def _ended(pid: int) -> bool:
    """Whether ``pid`` is a process that has ended and waits to be reaped (a zombie, Linux)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


class Lock:
    """An exclusive lock file holding ``{"pid", "host", "since"}``.

    Created with ``O_EXCL``; a lock left by a process that is gone (same host, no such pid) is
    stale and taken over.

    Raises:
        StudyError: from :meth:`acquire` if a live process holds it.
    """

    def __init__(self, path: Path, what: str) -> None:
        self.path = path
        self.what = what
        self.held = False

    def holder(self) -> dict | None:
        """The live holder's record, or None if the lock is free or stale."""
        try:
            info = json.loads(self.path.read_text())
            pid, host = int(info["pid"]), str(info["host"])
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError):  # being written now, or its writer died
            try:
                young = time.time() - self.path.stat().st_mtime < FRESH_LOCK_SECONDS
            except OSError:
                return None
            return {"pid": "?", "host": "?", "since": "just now"} if young else None
        if host != socket.gethostname():
            return info  # cannot tell from here: assume it is alive
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return None
        except PermissionError:
            return info
        return None if _ended(pid) else info

    def acquire(self) -> Lock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": _now()})
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = self.holder()
                if holder is not None:
                    raise StudyError(f"{self.what} is running already (pid {holder.get('pid')} on "
                                     f"{holder.get('host')}, since {holder.get('since')})") from None
                try:
                    self.path.unlink()  # stale: its process is gone
                except FileNotFoundError:
                    pass
                continue
            except OSError as exc:
                raise StudyError(f"cannot create lock {self.path}: {exc.strerror or exc}") from None
            with os.fdopen(fd, "w") as f:
                f.write(record)
            self.held = True
            return self
        raise StudyError(f"cannot take the lock {self.path}")

    def release(self) -> None:
        if self.held:
            self.held = False
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass

    def __enter__(self) -> Lock:
        return self if self.held else self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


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
        if self._file.exists():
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
        if self._file.exists():
            return read_json(self._file, STUDY_FORMAT)
        return {"format": STUDY_FORMAT, "version": 1, "name": self.protocol.name,
                "protocol": str(self.protocol.path), "protocol_sha256": self.protocol.sha256,
                "order": self.protocol.order, "conditions": list(self.protocol.condition_names),
                "history": [], "participants": []}

    def _register(self, participant: str) -> int:
        """Add ``participant`` in order of arrival; returns its index (from 0)."""
        lock = self._lock("_study", f"study {self.protocol.name}'s registry")
        deadline = time.monotonic() + FRESH_LOCK_SECONDS
        while True:  # another participant registering holds it for a moment
            try:
                lock.acquire()
                break
            except StudyError:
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
            self.folder.mkdir(parents=True, exist_ok=True)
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
        """Logs this call found interrupted (a kill or a dropped connection) and set aside."""
        self.data: dict | None = read_json(self.file, PROGRESS_FORMAT) if self.file.exists() else None
        if self.data is not None:
            for entry in self.data["sessions"]:
                if entry["status"] == RUNNING:
                    self.recovered.append(entry["log"])
                    self._set_aside(entry, "interrupted")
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
        self.folder.mkdir(parents=True, exist_ok=True)
        self.data = {
            "format": PROGRESS_FORMAT, "version": 1, "study": protocol.name, "participant": self.id,
            "index": index, "order_method": protocol.order, "order": order,
            "protocol_sha256": protocol.sha256, "simulated": simulated,
            "consent": _now() if protocol.consent and not simulated else None,
            "created": _now(), "updated": _now(), "finished": None,
            "questions": [{"text": q.text, "low": q.low, "high": q.high, "labels": list(q.labels)}
                          for q in protocol.questions],
            "sessions": sessions,
        }
        self.save()

    def _entry(self, condition: str, position: int) -> dict:
        return {"condition": condition, "position": position, "status": TODO, "log": None, "seed": None,
                "started": None, "done": None, "interrupted": [],
                "answers": None if condition != PRACTICE and self.study.protocol.questions else []}

    def save(self) -> None:
        """Write the progress file atomically."""
        self.data["updated"] = _now()
        write_json_atomic(self.file, self.data)

    # --- the flow -----------------------------------------------------------------------------------
    def next_item(self) -> tuple[str, dict] | None:
        """What comes next: ``("session", entry)``, ``("questions", entry)``, or None when finished."""
        if self.data is None:
            raise StudyError(f"participant {self.id} has not begun")
        for entry in self.data["sessions"]:
            if entry["status"] != DONE:
                return "session", entry
            if entry["answers"] is None:
                return "questions", entry
        if self.data["finished"] is None:
            self.data["finished"] = _now()
            self.save()
        return None

    def start(self, entry: dict, *, seed: int, teacher: str | None = None):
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

    def running(self, entry: dict, log: str | Path) -> None:
        """Record that ``entry``'s session is being written to ``log`` (in :attr:`folder`)."""
        entry.update(status=RUNNING, log=Path(log).name, started=_now())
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
        self.save()

    def close(self) -> None:
        """Release the participant's lock."""
        self.lock.release()

    def __enter__(self) -> Participant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def participant_files(folder: Path) -> list[Path]:
    """The progress files of a study folder, in order of arrival where ``study.json`` says it."""
    found = {p.parent.name: p for p in folder.glob(f"*/{PROGRESS_FILE}")}
    order: list[str] = []
    if (folder / STUDY_FILE).exists():
        order = [p for p in read_json(folder / STUDY_FILE, STUDY_FORMAT)["participants"] if p in found]
    order += sorted(set(found) - set(order))
    return [found[p] for p in order]


def study_status(folder: str | Path) -> list[dict]:
    """Per participant: index, order, and for each condition ``done``, ``interrupted`` or ``to do``.

    Each row: ``{"participant", "index", "finished", "conditions": {name: state}, "interrupted": n,
    "practice": state or None, "running": bool, "simulated": bool}``; a condition that was
    interrupted and not yet done again reads ``interrupted``; ``running`` tells whether a live
    process holds its lock; ``simulated``, whether a teacher stood in for the participant
    (``study run --headless``).

    Raises:
        StudyError: if the folder is not a study folder.
    """
    root = Path(folder)
    if not root.is_dir():
        raise StudyError(f"{root}: no such study folder")
    if not (root / STUDY_FILE).exists() and not list(root.glob(f"*/{PROGRESS_FILE}")):
        raise StudyError(f"{root}: not a study folder (no {STUDY_FILE}, no participants)")
    rows = []
    for path in participant_files(root):
        data = read_json(path, PROGRESS_FORMAT)
        states: dict[str, str] = {}
        practice = None
        for entry in data["sessions"]:
            if entry["status"] == DONE:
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
                     "finished": data.get("finished"), "conditions": states, "practice": practice,
                     "interrupted": sum(len(e["interrupted"]) for e in data["sessions"]),
                     "running": lock.holder() is not None})
    return rows


__all__ = [
    "PRACTICE",
    "Lock",
    "Participant",
    "Protocol",
    "ProtocolError",
    "Study",
    "StudyError",
    "balanced_latin_square",
    "condition_order",
    "load_protocol",
    "participant_files",
    "read_json",
    "studies_dir",
    "study_status",
    "write_json_atomic",
]
