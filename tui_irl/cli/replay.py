"""``tui-irl replay``: verify a log bit for bit, print its summary, or open it in the app."""

from __future__ import annotations

import argparse
from pathlib import Path

from tui_irl.analysis.metrics import session_metrics
from tui_irl.app.term import console, session_title, spinner, summary_table
from tui_irl.base.textsafe import shown
from tui_irl.cli.apps import interactive, run_app
from tui_irl.cli.common import load_log
from tui_irl.cli.jsonout import summary_document, write_json
from tui_irl.session.log import LogTampered
from tui_irl.session.replay import VerifyReport, verify

LONG_REPLAY_STEPS = 50_000
"""A verify of this many steps takes a second or more: a terminal is told what is going on."""


def replay(args: argparse.Namespace) -> int:
    """``tui-irl replay``: ``--verify`` checks a log bit for bit; otherwise print its summary.

    With ``--format json`` either is one JSON document, and the app never opens. ``--verify``
    exits 0 for an identical log, 1 for a difference — a record the replay does not make, or a
    hash chain that breaks (a line changed after it was written) — and 2 for a log it cannot read.
    """
    as_json = args.format == "json"
    if args.verify:
        try:
            log = load_log(args.log)
        except LogTampered as exc:  # found before any record is replayed: the first difference
            found = VerifyReport(False, 0, 0, 0, f"its hash chain, which breaks here: {exc.reason}", exc.line)
            return _verified(exc.path, found, as_json)
        with spinner(f"replaying {len(log.steps):,} steps…", enabled=len(log.steps) >= LONG_REPLAY_STEPS):
            report = verify(log)
        return _verified(log.path, report, as_json)
    log = load_log(args.log)
    if args.headless or as_json or not interactive():
        metrics = session_metrics(log)
        title = f"{log.path.name}: {session_title(log.config)}"
        if as_json:
            write_json(summary_document(metrics, log.config, title=title, log=log.path,
                                        end=log.end["reason"] if log.end else None))
        else:
            console().print(summary_table(metrics, title))
        return 0
    from tui_irl.app.app import make_replay_app  # start-up time: Textual loads only when the app opens

    return run_app(make_replay_app(log, sessions_dir=args.sessions_dir, window=args.window))


def _verified(path: Path, report: VerifyReport, as_json: bool) -> int:
    """Print what ``replay --verify`` found; its exit status (0 identical, 1 a difference)."""
    if as_json:
        write_json(verify_document(path, report))
        return 0 if report.ok else 1
    notes = "".join(f"; {note}" for note in report.notes)
    if report.ok:
        print(f"{shown(path)}: identical — {report.steps} steps, {report.episodes} episode "
              f"summaries and {report.undos} undos replayed bit for bit{notes}")
        return 0
    where = f"{path}:{report.line}" if report.line else str(path)
    print(f"{shown(where)}: differs at {shown(report.message)}{notes}")
    return 1


def verify_document(path: Path, report) -> dict:
    """``replay --verify --format json``: what the check found.

    Keys: ``log``, ``identical``, ``steps``, ``episodes`` and ``undos`` (the records checked),
    ``notes`` (what the check could not cover), ``line`` and ``difference`` (the first
    difference's log line and what it is; None when identical).
    """
    return {"log": str(path), "identical": report.ok, "steps": report.steps, "episodes": report.episodes,
            "undos": report.undos, "notes": list(report.notes), "line": None if report.ok else report.line,
            "difference": None if report.ok else report.message}
