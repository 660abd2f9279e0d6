"""``tui-irl study serve``: a study in web browsers, every visitor a participant.

A visitor enters their participant id on the first page (or comes with ``?participant=ID`` in
the address) and then follows the study in the page exactly as ``tui-irl study run`` takes a
participant through it in a terminal: the session process is that command. What the server
adds is the checks before a session starts, each with a page that says what is wrong: an id that
cannot be used, a participant who runs already (in another tab, browser or terminal: the study's
participant lock), a participant who has finished. A participant whose tab closed mid-condition
comes back to that condition, run again from its start (the study model sets the cut-off
session aside as interrupted).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tui_irl.serve import Visit, add_server_options, check_server_options, page, run_server

ENDED = ("This part of the study has ended: thank you. You may close this tab; to go on later, open "
         "this page again with the same participant id.")


def add_parser(actions) -> None:
    """``study serve`` among the ``study`` actions."""
    serve = actions.add_parser(
        "serve", help="serve the study to web browsers: every visitor is a participant",
        description="Serve the study over HTTP (textual-serve): a visitor enters a participant id (or opens "
        "the address with ?participant=ID) and follows the study as 'study run' would take them through it. "
        "A participant runs in one place at a time; one who left half-way resumes on the next visit.")
    serve.add_argument("protocol", metavar="PROTOCOL", help="the protocol file (.toml)")
    serve.add_argument("--studies-dir", metavar="DIR", help="where studies go (default: $TUI_IRL_STUDIES or ./studies)")
    serve.add_argument("--force", action="store_true",
                       help="go on although the protocol changed after participants started")
    add_server_options(serve)


class StudyVisitor:
    """What a visitor of the study server gets: the id page, a page why not, or a participant's session.

    Args:
        study: the study (:class:`~tui_irl.session.study.Study`).
        command: ``tui-irl study run`` for this study, without ``--participant``.
    """

    def __init__(self, study, command: list[str]) -> None:
        self.study = study
        self.command = command
        self.title = f"Study {study.protocol.name}"

    def _message(self, status: int, heading: str, text: str) -> Visit:
        return Visit(page=(status, page("message.html", title=self.title, heading=heading, text=text)))

    def __call__(self, participant: str | None, running: set[str]) -> Visit:
        from tui_irl.session.protocol import NAME_RE
        from tui_irl.session.study import PROGRESS_FILE, PROGRESS_FORMAT, StudyError, read_json

        if participant is None or not NAME_RE.fullmatch(participant):
            error = "" if participant is None else (
                f"{participant!r} cannot be a participant id: use 1 to 64 letters, digits, '.', '_' or '-', "
                "starting with a letter or digit.")
            return Visit(page=(200 if participant is None else 400, page(
                "participant.html", title=self.title, participant=participant or "", error=error)))
        lock = self.study._lock(participant, "")  # the lock `study run` takes for this participant
        if participant in running or lock.holder() is not None:
            return self._message(409, f"Participant {participant} is taking part right now", (
                f"The study of participant {participant} is open in another tab, browser or terminal. Close "
                "it there first (a tab closed just now takes a few seconds to let go), then open this page "
                "again."))
        progress = self.study.folder / participant / PROGRESS_FILE
        try:
            finished = progress.exists() and read_json(progress, PROGRESS_FORMAT).get("finished") is not None
        except StudyError as exc:
            return self._message(500, "This participant's progress cannot be read",
                                 f"Please tell the experimenter: {exc}")
        if finished:
            return self._message(200, f"Participant {participant} has finished the study",
                                 "Every part of the study is done. Thank you for taking part!")
        return Visit(argv=[*self.command, "--participant", participant])


def serve_study(args: argparse.Namespace) -> int:
    """``tui-irl study serve``: check the protocol and the options, then serve until Ctrl-C."""
    from tui_irl.session.study import Study, load_protocol

    check_server_options(args)
    protocol = load_protocol(args.protocol)
    study = Study(protocol, args.studies_dir, force=args.force)  # a changed protocol fails here, once
    root = study.folder.parent.resolve()
    command = [sys.executable, "-m", "tui_irl", "study", "run", str(Path(args.protocol).resolve()),
               "--studies-dir", str(root), *(["--force"] if args.force else [])]
    from tui_irl.server import SessionServer

    visitor = StudyVisitor(study, command)
    server = SessionServer(visitor, host=args.host, port=args.port, max_sessions=args.max_sessions,
                           title=visitor.title, ended=ENDED,
                           about=f"every visitor is a participant of study {protocol.name}; "
                           f"their progress and logs go to {root / protocol.name}")
    return run_server(server)
