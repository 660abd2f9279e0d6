"""Headless training: the session loop with a teacher, a rich progress bar and a summary."""

from __future__ import annotations

import signal
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from tui_irl.analysis.metrics import session_metrics
from tui_irl.session.config import SessionConfig
from tui_irl.session.log import MemoryLog, read_log
from tui_irl.session.loop import Session
from tui_irl.session.writer import LogWriter, open_log
from tui_irl.term import console, plain, progress_bar, session_title, summary_table

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Ctrl-C, kill and a closed terminal stop a run at the next step boundary."""


def train_headless(config: SessionConfig, sessions_dir: str | Path | None, *, log: bool = True,
                   progress: bool = True) -> int:
    """Train with the configured teacher until the episode budget is used up.

    Prints a progress bar while it runs (on stderr, if that is a terminal), then the summary
    table and the log path.

    Returns:
        The exit status: 0, or 130 if interrupted (the log is closed cleanly either way).
    """
    out = console()
    err = console(stderr=True)
    writer: LogWriter | None = open_log(config, sessions_dir) if log else None
    memory = None if log else MemoryLog(config)
    stop: list[int] = []
    # The handlers stay until the log is closed: a second signal cannot cut the end record.
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.append(signum)) for sig in STOP_SIGNALS}
    session = Session(config, sink=writer or memory, undo_depth=0)
    status = 0
    reason = "completed"
    try:
        try:
            with progress_bar(
                TextColumn("[bold]training[/]"), BarColumn(), MofNCompleteColumn(),
                TextColumn("episodes · success {task.fields[success]}"), TimeElapsedColumn(),
                console=err, enabled=progress,
            ) as bar:
                task = bar.add_task("train", total=config.episodes, success="—")
                step = session.teacher_step
                done = 0
                goals = 0
                episodes = session.episodes
                while not session.finished and not stop:
                    step()
                    if len(episodes) != done:
                        goals += sum(e.outcome == "goal" for e in episodes[done:])
                        done = len(episodes)
                        bar.update(task, completed=done, success=f"{100 * goals / done:.0f} %")
        except BaseException:
            reason = "error"
            raise
        finally:
            if stop:  # a signal arrived: stop at this step boundary, like a quit
                reason, status = "interrupted", 128 + stop[0]
            session.close(reason)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if status:
        err.print(f"interrupted after {session.step_count} steps and {len(session.episodes)} "
                  "episodes; the log is closed")
    metrics = session_metrics(memory.log() if memory is not None else read_log(writer.path))
    out.print(summary_table(metrics, session_title(config)))
    if writer is not None:
        out.print(plain(f"session log: {writer.path}"))
    return status

