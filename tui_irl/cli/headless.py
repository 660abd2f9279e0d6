"""Headless training: the session loop with a teacher, a rich progress bar and a summary."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from tui_irl.analysis.metrics import session_metrics
from tui_irl.app.term import console, plain, progress_bar, session_title, summary_table
from tui_irl.cli.jsonout import summary_document, write_json
from tui_irl.session.config import SessionConfig
from tui_irl.session.log import MemoryLog, read_log
from tui_irl.session.loop import Session
from tui_irl.session.writer import LogWriter, open_log

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Ctrl-C, kill and a closed terminal stop a run at the next step boundary."""
INTERRUPTED = 130
"""The exit status of a run a signal stopped (its log closed with reason ``interrupted``)."""


@contextmanager
def stop_signals() -> Iterator[list[int]]:
    """While the block runs, a stop signal (:data:`STOP_SIGNALS`) is only noted in the list given.

    The run checks the list at each step boundary (:func:`teach_to_end`) and closes its log.
    The handlers stay until the block ends, so a second signal cannot cut an end record short.
    """
    stop: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.append(signum)) for sig in STOP_SIGNALS}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def teach_to_end(session: Session, stop: list[int], on_episode: Callable[[int], None] | None = None) -> str:
    """Let the session's teacher decide until the episode budget is used up or ``stop`` fills.

    The log is closed either way, with reason ``completed``, ``interrupted`` (a stop signal came
    before the last episode ended) or ``error`` (an exception, which goes on).

    Args:
        session: a session with a teacher, its log open.
        stop: the list :func:`stop_signals` fills.
        on_episode: called with the number of finished episodes whenever one finishes.

    Returns:
        The end reason.
    """
    reason = "completed"
    try:
        step = session.teacher_step
        episodes = session.episodes
        done = 0
        while not session.finished and not stop:
            step()
            if len(episodes) != done:
                done = len(episodes)
                if on_episode is not None:
                    on_episode(done)
    except BaseException:
        reason = "error"
        raise
    finally:
        if stop and not session.finished:  # a signal arrived: stop at this step boundary, like a quit
            reason = "interrupted"
        session.close(reason)
    return reason


def train_headless(config: SessionConfig, sessions_dir: str | Path | None, *, log: bool = True,
                   progress: bool = True, as_json: bool = False) -> int:
    """Train with the configured teacher until the episode budget is used up.

    Prints a progress bar while it runs (on stderr, if that is a terminal), then the summary
    table and the log path, or (``as_json``) the summary as one JSON document
    (:func:`~tui_irl.cli.jsonout.summary_document`, its ``end`` ``completed`` or ``interrupted``).

    Returns:
        The exit status: 0, or :data:`INTERRUPTED` (130) after a stop signal (the log is closed
        cleanly either way).
    """
    out = console()
    err = console(stderr=True)
    with stop_signals() as stop:
        writer: LogWriter | None = open_log(config, sessions_dir) if log else None
        memory = None if log else MemoryLog(config)
        session = Session(config, sink=writer or memory, undo_depth=0)
        with progress_bar(
            TextColumn("[bold]training[/]"), BarColumn(), MofNCompleteColumn(),
            TextColumn("episodes · success {task.fields[success]}"), TimeElapsedColumn(),
            console=err, enabled=progress,
        ) as bar:
            task = bar.add_task("train", total=config.episodes, success="—")
            episodes = session.episodes
            goals = counted = 0

            def on_episode(done: int) -> None:
                nonlocal goals, counted
                goals += sum(e.outcome == "goal" for e in episodes[counted:done])
                counted = done
                bar.update(task, completed=done, success=f"{100 * goals / done:.0f} %")

            reason = teach_to_end(session, stop, on_episode)
    status = INTERRUPTED if reason == "interrupted" else 0
    if status:
        err.print(f"interrupted after {session.step_count} steps and {len(session.episodes)} "
                  "episodes; the log is closed")
    if memory is not None:
        metrics = session_metrics(memory.log())
    else:
        assert writer is not None  # a session without its records in memory has them in its log
        metrics = session_metrics(read_log(writer.path))
    if as_json:
        write_json(summary_document(metrics, config, title=session_title(config),
                                    log=None if writer is None else writer.path, end=reason))
        return status
    out.print(summary_table(metrics, session_title(config)))
    if writer is not None:
        out.print(plain(f"session log: {writer.path}"))
    return status
