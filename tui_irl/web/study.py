"""``tui-irl study serve``: a study in web browsers, every visitor a participant.

A visitor enters their participant id on the first page (or comes with ``?participant=ID`` in
the address; ``--id-param`` names another parameter, such as Prolific's ``PROLIFIC_PID``) and
then follows the study in the page exactly as ``tui-irl study run`` takes a participant through
it in a terminal: the session process is that command. The address's other parameters
(``STUDY_ID``, ``SESSION_ID``, …) are passed on to it as ``--query`` and recorded in the
participant's progress file. What the server adds is the checks before a session starts, each
with a page that says what is wrong: an id that cannot be used, parameters that cannot be
recorded, a participant who runs already (in another tab, browser or terminal: the study's
participant lock), a participant who has finished (the page then gives the protocol's
completion code and link, ``[study.completion]``). A participant whose tab closed
mid-condition comes back to that condition, run again from its start (the study model sets
the cut-off session aside as interrupted).

While a participant's session runs, the console says what they do (:class:`ProgressWatch`: the
changes of their progress file): arrived or came back, started the study, finished a
condition, finished the study, left.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import re
import sys
from pathlib import Path

from tui_irl.base.errors import UserError
from tui_irl.base.textsafe import shown
from tui_irl.session.protocol import NAME_RE, Completion
from tui_irl.session.study import (
    PROGRESS_FILE,
    PROGRESS_FORMAT,
    Study,
    StudyError,
    check_query,
    load_protocol,
    read_json,
)
from tui_irl.session.study_files import DONE
from tui_irl.web.pages import ID_PARAM, Visit, page

ENDED = ("This part of the study has ended: thank you. You may close this tab; to go on later, open "
         "this page again with the same participant id.")
PARAM_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}")
"""What ``--id-param`` may be: a plain parameter name."""
BUSY_RETRY_SECONDS = 5
"""How often the page that says a participant runs elsewhere tries again."""


def _clock() -> str:
    return _dt.datetime.now().strftime("%H:%M:%S")


def _where(entry: dict, k: int) -> str:
    """A session of the progress file as the console names it: ``condition 2 of 3 (second)``."""
    if entry["position"] == 0:
        return "the practice"
    return f"condition {entry['position']} of {k} ({entry['condition']})"


class ProgressWatch:
    """What the console says about one participant's session: the changes of their progress file.

    The file is written atomically (:func:`~tui_irl.session.study.write_json_atomic`), so each
    look finds a whole version; what changed between two looks is told however quickly it
    changed (a condition done and its questions answered within one look is one line).

    Args:
        study: the study.
        participant: the participant's id.
        query: the parameters of the address they came with.
    """

    def __init__(self, study, participant: str, query: dict[str, str]) -> None:
        self.study = study
        self.participant = participant
        self.query = query
        self.k = len(study.protocol.conditions)
        self._seen: dict | None = None
        self._looked = False
        self._unreadable = ""

    def _line(self, text: str) -> str:
        return shown(f"tui-irl serve: {_clock()} {self.participant} {text}")

    def _read(self) -> dict | None:
        path = self.study.folder / self.participant / PROGRESS_FILE
        try:
            return read_json(path, PROGRESS_FORMAT) if path.exists() else None
        except (StudyError, OSError) as exc:
            if str(exc) != self._unreadable:  # said once, not at every look
                self._unreadable = str(exc)
                raise _Unreadable(str(exc)) from None
            return self._seen

    def _next(self, data: dict) -> str:
        """Where the participant is: the first session not done (or whose questions wait)."""
        for entry in data["sessions"]:
            if entry["status"] != DONE or entry["answers"] is None:
                return _where(entry, self.k)
        return "the end"

    def poll(self) -> list[str]:
        """The lines for what happened since the last look (the first look: arrived or came back)."""
        try:
            data = self._read()
        except _Unreadable as exc:
            return [self._line(f"has a progress file that cannot be read: {exc}")]

        lines = []
        if not self._looked:
            self._looked = True
            came = "; ".join(f"{k}={v}" for k, v in self.query.items())
            came = f" ({came})" if came else ""
            if data is None:
                lines.append(self._line(f"arrived{came}: a new participant"))
            else:
                lines.append(self._line(f"came back{came}, at {self._next(data)}"))
            self._seen = data  # what was done before this visit is not told again
            return lines
        if data is not None and self._seen is None:
            lines.append(self._line(f"started the study (order: {' → '.join(data['order'])})"))
        if data is not None:
            before = {e["position"]: e for e in self._seen["sessions"]} if self._seen else {}
            for entry in data["sessions"]:
                old = before.get(entry["position"])
                if entry["status"] == DONE and (old is None or old["status"] != DONE):
                    lines.append(self._line(f"finished {_where(entry, self.k)}"))
            if data["finished"] is not None and (self._seen is None or self._seen["finished"] is None):
                lines.append(self._line("finished the study"))
        self._seen = data
        return lines

    def end(self) -> list[str]:
        """The last look once the session has ended, and where the participant left."""
        lines = self.poll()
        data = self._seen
        if data is None:
            lines.append(self._line("left before starting the study (nothing is recorded)"))
        elif data["finished"] is None:
            lines.append(self._line(f"left at {self._next(data)}; the same id resumes there"))
        return lines


class _Unreadable(Exception):
    """A progress file that cannot be read (said once)."""


class StudyVisitor:
    """What a visitor of the study server gets: the id page, a page why not, or a participant's session.

    Args:
        study: the study (:class:`~tui_irl.session.study.Study`).
        command: ``tui-irl study run`` for this study, without ``--participant``.
        id_param: the parameter of the address that holds the participant id.
    """

    def __init__(self, study, command: list[str], id_param: str = ID_PARAM) -> None:
        self.study = study
        self.command = command
        self.id_param = id_param
        self.title = f"Study {study.protocol.name}"

    def _message(self, status: int, heading: str, text: str, *, refresh: int | str = "", code: str = "",
                 url: str = "", kind: str = "message") -> Visit:
        """A page of ``message.html``: ``refresh`` seconds to try again, the completion ``code`` and ``url``."""
        hidden = {"code_hidden": "" if code else "hidden", "url_hidden": "" if url else "hidden",
                  "another_hidden": "hidden" if kind == "finished" else ""}
        return Visit(kind=kind, page=(status, page("message.html", title=self.title, heading=heading, text=text,
                                                   refresh=refresh, code=code, url=url, **hidden)))

    def _finished(self, participant: str) -> Visit:
        completion = self.study.protocol.completion or Completion()
        return self._message(200, f"Participant {participant} has finished the study",
                             "Every part of the study is done. Thank you for taking part!", kind="finished",
                             code=completion.code or "", url=completion.url or "")

    def __call__(self, participant: str | None, pairs: list[tuple[str, str]], running: set[str]) -> Visit:
        if participant is None or not NAME_RE.fullmatch(participant):
            error = "" if participant is None else (
                f"'{shown(participant[:80])}' cannot be a participant id: use 1 to 64 letters, digits, '.', '_' "
                "or '-', starting with a letter or digit.")
            return Visit(page=(200 if participant is None else 400, page(
                "participant.html", title=self.title, participant=participant or "", error=error,
                id_param=self.id_param)))
        try:
            query = check_query(pairs)
        except StudyError as exc:
            return self._message(400, "This address cannot be used", f"{exc}. Please tell the experimenter.")
        progress = self.study.folder / participant / PROGRESS_FILE
        try:
            finished = progress.exists() and read_json(progress, PROGRESS_FORMAT).get("finished") is not None
        except StudyError as exc:
            return self._message(500, "This participant's progress cannot be read",
                                 f"Please tell the experimenter: {exc}")
        if finished:  # before the lock: the page of a participant who just finished follows at once
            return self._finished(participant)
        lock = self.study._lock(participant, "")  # the lock `study run` takes for this participant
        if participant in running or lock.holder() is not None:
            return self._message(409, f"Participant {participant} is taking part right now", (
                f"The study of participant {participant} is open in another tab, browser or terminal. Close it "
                "there first: as soon as that session has closed its log (a moment after its tab is closed), "
                f"this page goes on by itself; it tries again every {BUSY_RETRY_SECONDS} seconds."),
                refresh=BUSY_RETRY_SECONDS)
        queries = [f"--query={name}={value}" for name, value in query.items()]
        return Visit(argv=[*self.command, "--participant", participant, *queries],
                     watch=ProgressWatch(self.study, participant, query))


def serve_study(args: argparse.Namespace) -> int:
    """``tui-irl study serve``: check the protocol and ``--id-param``, then serve until Ctrl-C."""
    if not PARAM_RE.fullmatch(args.id_param):
        raise UserError(f"--id-param must be a parameter name of 1 to 64 letters, digits, '_', '.' or '-', not "
                        f"'{shown(args.id_param[:80])}'")
    protocol = load_protocol(args.protocol)
    study = Study(protocol, args.studies_dir, force=args.force)  # a changed protocol fails here, once
    root = study.folder.parent.resolve()
    command = [sys.executable, "-m", "tui_irl", "study", "run", str(Path(args.protocol).resolve()),
               "--studies-dir", str(root), *(["--force"] if args.force else [])]
    # start-up time: aiohttp and textual-serve load only to serve
    from tui_irl.web.server import SessionServer, run_server

    visitor = StudyVisitor(study, command, args.id_param)
    server = SessionServer(visitor, host=args.host, port=args.port, max_sessions=args.max_sessions,
                           title=visitor.title, ended=ENDED, id_param=args.id_param,
                           about=f"every visitor is a participant of study {protocol.name} (their id: "
                           f"?{args.id_param}=ID); their progress and logs go to {root / protocol.name}; "
                           "each participant's steps are told below")
    return run_server(server)
