"""What each ``tui-irl`` subcommand does, once :mod:`tui_irl.cli` has parsed its arguments."""

from __future__ import annotations

import argparse
import itertools
import os
import secrets
import sys
from pathlib import Path

from tui_irl.core.layout import Layout, load_layout, parse_cell, parse_size
from tui_irl.errors import UserError
from tui_irl.session.config import SessionConfig, default_preset, preset_values, tunable
from tui_irl.textsafe import shown, shown_lines
from tui_irl.ui.crash import report_crash

_AGENT_OPTIONS = (*tunable(), "name")
"""The configuration fields the options of ``train``, ``sweep`` and ``serve`` set (``--seed`` aside)."""


def layout_from_args(args: argparse.Namespace) -> Layout:
    """The layout the options describe: ``--layout`` (or the study's), then each override."""
    base = load_layout(args.layout) if args.layout else Layout()
    rows, cols = parse_size(args.size) if args.size else (base.rows, base.cols)
    goal = parse_cell(args.goal, "goal") if args.goal else base.goal
    hazards = tuple(parse_cell(c, "hazard") for c in args.hazards) if args.hazards is not None else base.hazards
    shelves = tuple(parse_cell(c, "shelf") for c in args.shelves) if args.shelves is not None else base.shelves
    start = base.start
    if args.start:
        start = None if args.start.strip().lower() == "random" else parse_cell(args.start, "start")
    return Layout(rows=rows, cols=cols, goal=goal, hazards=hazards, shelves=shelves, start=start)


def overrides(args: argparse.Namespace, skip: tuple[str, ...] = ()) -> dict:
    """The configuration values the options give (those left out come from a preset)."""
    values = {name: getattr(args, name) for name in _AGENT_OPTIONS
              if name not in skip and getattr(args, name, None) is not None}
    values["layout"] = layout_from_args(args)
    return values


def warn_unreachable(layout: Layout, shown_cells: int = 12) -> None:
    """Warn (on stderr) if the goal cannot be reached from some free cells, naming them."""
    cells = layout.unreachable_cells()
    if not cells:
        return
    names = ", ".join(f"({r},{c})" for r, c in cells[:shown_cells])
    more = f" and {len(cells) - shown_cells} more" if len(cells) > shown_cells else ""
    what = "cell" if len(cells) == 1 else "cells"
    print(f"tui-irl: warning: the goal ({layout.goal[0]},{layout.goal[1]}) cannot be reached from "
          f"{len(cells)} free {what}: {names}{more}", file=sys.stderr)


def config_from_args(args: argparse.Namespace) -> SessionConfig:
    """The session configuration: the preset's values, overridden by every option given.

    A model teacher is fitted here, so that logs it cannot be fitted to (``model:/etc/passwd``)
    are refused before a log is opened or a server started.

    Raises:
        UserError: for any value that cannot be used.
    """
    from tui_irl.session.teachers import load_teacher_spec

    values = preset_values(args.preset or default_preset(args.algo))
    values.update(overrides(args))
    values["seed"] = args.seed if args.seed is not None else secrets.randbelow(2**31)
    config = SessionConfig(**values)
    load_teacher_spec(config.teacher)
    return config


def train(args: argparse.Namespace) -> int:
    """``tui-irl train``: the app, or a headless run with ``--headless``."""
    config = config_from_args(args)
    if args.no_progress and not args.headless:
        raise UserError("--no-progress goes with --headless")
    if args.window and args.headless:
        raise UserError("--window goes with the app, not with --headless")
    if args.format == "json" and not args.headless:
        raise UserError("--format json goes with --headless (the app has no summary to print)")
    warn_unreachable(config.layout)
    if args.headless:
        from tui_irl.headless import train_headless

        return train_headless(config, args.sessions_dir, log=not args.no_log, progress=not args.no_progress,
                              as_json=args.format == "json")
    if not _interactive():
        raise UserError("the app needs a terminal; use --headless in scripts")
    from tui_irl.ui.app import make_app

    return _run_app(make_app(config, sessions_dir=args.sessions_dir, log=not args.no_log, window=args.window))


def _interactive() -> bool:
    """Whether the app can run: in a terminal, or served to a browser (``tui-irl serve``)."""
    from tui_irl.ui.served import served

    return (sys.stdout.isatty() and sys.stdin.isatty()) or served()


def _run_app(app) -> int:
    """Run the app, then say where its logs went (or what went wrong).

    Served, the standard output is the browser's screen, so the log's path goes to the
    server's console (standard error) instead.
    """
    from tui_irl.ui.served import served

    status = app.run()
    app.exit_guard.cancel()
    if app.crash is not None:
        return report_crash(app)
    failed = [c.failure for c in app.controllers if c.failure]
    for failure in failed:
        print(f"tui-irl: error: {shown(failure)}", file=sys.stderr)
    for c in app.controllers:
        if c.log_path is not None:
            print(f"session log: {shown(c.log_path)}", file=sys.stderr if served() else sys.stdout)
    return 2 if failed else (status or 0)


BIG_LOG_BYTES = 8 << 20
"""A log this large takes about a second or more to read: a terminal is told what is going on."""

LONG_REPLAY_STEPS = 50_000
"""A verify of this many steps takes a second or more: a terminal is told what is going on."""


def _load(path: str):
    from tui_irl.session.log import read_log  # the log reader is not needed to train
    from tui_irl.term import spinner

    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0  # read_log says what is wrong with it
    with spinner(f"reading {path} ({size / 1e6:,.0f} MB)…", enabled=size >= BIG_LOG_BYTES):
        log = read_log(path)
    for warning in log.warnings:
        print(f"tui-irl: warning: {shown(warning)}", file=sys.stderr)
    return log


def replay(args: argparse.Namespace) -> int:
    """``tui-irl replay``: ``--verify`` checks a log bit for bit; otherwise print its summary.

    With ``--format json`` either is one JSON document, and the app never opens.
    """
    log = _load(args.log)
    as_json = args.format == "json"
    if args.verify:
        from tui_irl.session.replay import verify
        from tui_irl.term import spinner

        with spinner(f"replaying {len(log.steps):,} steps…", enabled=len(log.steps) >= LONG_REPLAY_STEPS):
            report = verify(log)
        if as_json:
            from tui_irl.jsonout import write_json

            write_json(verify_document(log.path, report))
            return 0 if report.ok else 1
        notes = "".join(f"; {note}" for note in report.notes)
        if report.ok:
            print(f"{shown(log.path)}: identical — {report.steps} steps, {report.episodes} episode "
                  f"summaries and {report.undos} undos replayed bit for bit{notes}")
            return 0
        where = f"{log.path}:{report.line}" if report.line else str(log.path)
        print(f"{shown(where)}: differs at {shown(report.message)}{notes}")
        return 1
    if args.headless or as_json or not _interactive():
        from tui_irl.analysis.metrics import session_metrics
        from tui_irl.term import console, session_title, summary_table

        metrics = session_metrics(log)
        title = f"{log.path.name}: {session_title(log.config)}"
        if as_json:
            from tui_irl.jsonout import summary_document, write_json

            write_json(summary_document(metrics, log.config, title=title, log=log.path,
                                        end=log.end["reason"] if log.end else None))
        else:
            console().print(summary_table(metrics, title))
        return 0
    from tui_irl.ui.app import make_replay_app

    return _run_app(make_replay_app(log, sessions_dir=args.sessions_dir, window=args.window))


def verify_document(path: Path, report) -> dict:
    """``replay --verify --format json``: what the check found.

    Keys: ``log``, ``identical``, ``steps``, ``episodes`` and ``undos`` (the records checked),
    ``notes`` (what the check could not cover), ``line`` and ``difference`` (the first
    difference's log line and what it is; None when identical).
    """
    return {"log": str(path), "identical": report.ok, "steps": report.steps, "episodes": report.episodes,
            "undos": report.undos, "notes": list(report.notes), "line": None if report.ok else report.line,
            "difference": None if report.ok else report.message}


def list_sessions(args: argparse.Namespace) -> int:
    """``tui-irl sessions``: a table of the logs in the sessions folder (or ``--format json``).

    The exit status is 2 if a log could not be read (each is named on stderr), else 0.
    """
    from tui_irl.session.writer import sessions_dir

    folder = sessions_dir(args.sessions_dir)
    if not folder.is_dir():
        raise UserError(f"no sessions folder {folder}")
    files = folder_logs(folder)
    rows, broken = _session_rows(files)
    if args.format == "json":
        from tui_irl.jsonout import write_json

        write_json({"folder": str(folder), "sessions": rows, "broken": [str(p) for p in broken]})
    else:
        _print_sessions(folder, rows, any_files=bool(files))
    return 2 if broken else 0


def _session_rows(files: list[Path]) -> tuple[list[dict], list[Path]]:
    """What ``sessions`` shows of each log, and the logs that could not be read.

    Each row: ``log`` (the file's name without ``.jsonl``), ``file`` (its path), ``algo``,
    ``mode``, ``teacher``, ``episodes`` (finished), ``success_rate`` (a fraction; None without
    an episode) and ``end`` (the end reason, ``cut off`` for a log cut short, ``open`` for one
    being written). A file that is not a session log is skipped with a warning.
    """
    from tui_irl.errors import LogFormatError
    from tui_irl.session.log import NotASessionLog, read_log

    rows: list[dict] = []
    broken: list[Path] = []
    for path in files:
        try:
            log = read_log(path)
        except NotASessionLog as exc:
            print(f"tui-irl: warning: {shown(exc)}; skipped", file=sys.stderr)
            continue
        except LogFormatError as exc:
            print(f"tui-irl: error: {shown(exc)}", file=sys.stderr)
            broken.append(path)
            continue
        episodes = log.episodes
        goals = sum(e["outcome"] == "goal" for e in episodes)
        end = log.end
        cfg = log.config
        rows.append({"log": path.stem, "file": str(path), "algo": cfg.algo, "mode": cfg.mode, "teacher": cfg.teacher,
                     "episodes": len(episodes), "success_rate": goals / len(episodes) if episodes else None,
                     "end": end["reason"] if end else ("cut off" if log.warnings else "open")})
    return rows, broken


def _print_sessions(folder: Path, rows: list[dict], *, any_files: bool) -> None:
    """The table of ``sessions``: on a terminal the names fold to its width; elsewhere one line per log."""
    from rich import box
    from rich.table import Table
    from rich.text import Text

    from tui_irl.term import console, natural_width, plain

    out = console()
    if not any_files:
        out.print(plain(f"no session logs in {folder}"))
        return
    headers = ("log", "algo", "mode", "teacher", "episodes", "success", "end")
    cells = [tuple(shown(c) for c in (r["log"], r["algo"], r["mode"], r["teacher"], r["episodes"],
                                      "—" if r["success_rate"] is None else f"{100 * r['success_rate']:.0f}%",
                                      r["end"]))
             for r in rows]
    title = f"Sessions in {folder} (.jsonl files)"
    table = Table(title=plain(title) if out.is_terminal else None, title_justify="left",
                  header_style="bold", box=box.SIMPLE_HEAD, pad_edge=False)
    for i, name in enumerate(headers):
        width = max([len(name)] + [len(r[i]) for r in cells])
        if i == 0:  # the name folds if the terminal is narrow; the short columns stay whole
            table.add_column(name, overflow="fold", ratio=1)
        else:
            table.add_column(name, justify="right" if i in (4, 5) else "left", no_wrap=True,
                             min_width=width)
    for row in cells:
        table.add_row(*(Text(cell) for cell in row))  # already shown(): text, never markup
    if not out.is_terminal:  # a pipe or a file: one line per log, however long its name
        out.print(plain(title), soft_wrap=True)
        out.width = max(out.width, natural_width(out, table))
    out.print(table)


def folder_logs(folder: Path) -> list[Path]:
    """The regular ``.jsonl`` files of a folder.

    Anything else of that name (a folder, a FIFO, a device) is skipped with a warning: reading a
    FIFO would wait for ever.
    """
    found = []
    for p in sorted(folder.glob("*.jsonl")):
        if p.is_file():
            found.append(p)
        else:
            print(f"tui-irl: warning: {shown(p)}: not a regular file; skipped", file=sys.stderr)
    return found


def log_paths(items: list[str]) -> list[tuple[Path, bool]]:
    """The logs named on the command line, each with whether it came from a folder.

    A folder stands for the ``.jsonl`` files in it.

    Raises:
        UserError: for a folder with no logs.
    """
    paths: list[tuple[Path, bool]] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = folder_logs(p)
            if not found:
                raise UserError(f"no session logs (.jsonl) in {p}")
            paths.extend((f, True) for f in found)
        else:
            paths.append((p, False))
    return paths


def compare(args: argparse.Namespace) -> int:
    """``tui-irl compare``: the comparison as a table (with charts), CSV, JSON or Markdown."""
    from tui_irl.analysis.compare import branch_warnings, default_group_by, parse_group_by, run_from_log
    from tui_irl.analysis.compare import compare as make_groups
    from tui_irl.session.log import NotASessionLog

    group_by = parse_group_by(args.group_by)
    if args.output and args.format == "table":
        raise UserError("-o needs --format csv, json or md")
    runs = []
    for p, listed in log_paths(args.logs):
        try:
            log = _load(str(p))
        except NotASessionLog as exc:
            if not listed:  # named on the command line: an error
                raise
            print(f"tui-irl: warning: {shown(exc)}; skipped", file=sys.stderr)
            continue
        run = run_from_log(log)
        if run.metrics.episodes == 0:  # nothing to measure: it would only pull the means to zero
            print(f"tui-irl: warning: {shown(p)}: no finished episode; left out", file=sys.stderr)
            continue
        runs.append(run)
    if not runs:
        raise UserError("none of the logs has a finished episode to compare")
    if args.group_by is None:  # every setting in which the runs differ splits them
        group_by = default_group_by(runs)
    for warning in branch_warnings(runs):
        print(f"tui-irl: warning: {shown(warning)}", file=sys.stderr)
    groups = make_groups(runs, group_by, seed=args.seed)
    return _emit(groups, args, group_by, f"Comparison of {len(runs)} sessions", seed=args.seed)


def _emit(groups, args: argparse.Namespace, group_by: tuple[str, ...], title: str, *, seed: int) -> int:
    """Print or write a comparison as ``--format``, ``-o`` and ``--figures`` ask."""
    from tui_irl.analysis.export import to_csv, to_json, to_markdown, write_atomic

    if args.figures:
        from tui_irl.analysis.figures import write_figures

        written = write_figures(groups, args.figures, force=args.force)
        print(f"figures: {len(written)} files in {shown(args.figures)}", file=sys.stderr)
    if args.format == "table":
        from tui_irl.term import comparison_table, console

        out = console()
        out.print(comparison_table(groups, title))
        if not args.no_charts and not args.figures:
            from tui_irl.termcharts import render_charts

            out.file.write(render_charts(groups, width=min(out.width, 120), color=out.is_terminal))
        return 0
    text = {"csv": lambda: to_csv(groups),
            "json": lambda: to_json(groups, group_by=group_by, seed=seed),
            "md": lambda: to_markdown(groups)}[args.format]()
    if args.output:
        write_atomic(Path(args.output), text.encode(), force=args.force)
        print(f"wrote {shown(args.output)}", file=sys.stderr)
    else:
        sys.stdout.write(shown_lines(text))  # labels come from the logs (JSON escapes its own)
    return 0


def sweep(args: argparse.Namespace) -> int:
    """``tui-irl sweep``: every algorithm × mode × teacher for every seed, then the comparison."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    from tui_irl.analysis.compare import DEFAULT_GROUP_BY, compare
    from tui_irl.analysis.sweep import agent_steps_per_second, combinations
    from tui_irl.analysis.sweep import sweep as run_sweep
    from tui_irl.headless import INTERRUPTED
    from tui_irl.limits import MAX_SEED
    from tui_irl.session.teachers import load_teacher_spec
    from tui_irl.term import console, progress_bar

    if args.seed_start + args.seeds - 1 > MAX_SEED:
        raise UserError(f"--seed-start {args.seed_start} with --seeds {args.seeds} goes past the largest "
                        f"seed, {MAX_SEED}")
    if args.output and args.format == "table":
        raise UserError("-o needs --format csv, json or md")
    base = overrides(args, skip=("algo", "mode", "teacher", "name"))
    configs = combinations(base, args.algo, args.mode, args.teacher,
                           lambda algo: preset_values(args.preset or default_preset(algo)))
    for teacher in dict.fromkeys(args.teacher):  # a model teacher's logs, before any run starts
        load_teacher_spec(teacher)
    _check_sweep_memory(configs, args.seeds)
    warn_unreachable(configs[0].layout)
    seeds = list(range(args.seed_start, args.seed_start + args.seeds))
    err = console(stderr=True)
    with progress_bar(TextColumn("[bold]sweep[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
                      TimeElapsedColumn(), console=err, enabled=not args.no_progress) as bar:
        task = bar.add_task("sweep", total=sum(len(seeds) * c.episodes for c in configs))
        report = lambda n: bar.update(task, completed=n)  # noqa: E731
        interrupted = None
        if args.logs:
            runs, interrupted = _sweep_with_logs(configs, seeds, args.sessions_dir, report)
            rate = None
        else:
            runs, batches = run_sweep(configs, seeds, progress=report)
            rate = agent_steps_per_second(batches)
    if interrupted:
        print(f"tui-irl: {interrupted}", file=sys.stderr)
        return INTERRUPTED
    where = f" at {rate:,.0f} agent-steps/s" if rate else ", one log per run"
    err.print(f"{len(runs)} runs: {len(configs)} combinations × {len(seeds)} seeds{where}")
    groups = compare(runs, DEFAULT_GROUP_BY)
    return _emit(groups, args, DEFAULT_GROUP_BY, f"Sweep of {len(seeds)} seeds per combination", seed=0)


def _check_sweep_memory(configs, n_seeds: int) -> None:
    """Refuse a sweep whose memory would exceed :data:`~tui_irl.limits.MAX_SWEEP_BYTES`."""
    from tui_irl.analysis.sweep import sweep_bytes
    from tui_irl.limits import MAX_SWEEP_BYTES

    need = sweep_bytes(configs, n_seeds)
    if need > MAX_SWEEP_BYTES:
        raise UserError(f"a sweep of {len(configs)} combinations × {n_seeds} seeds × {configs[0].episodes} "
                        f"episodes would need about {need / 2**30:.1f} GiB of memory, more than the "
                        f"{MAX_SWEEP_BYTES / 2**30:.0f} GiB limit; use fewer seeds or episodes")


def _sweep_with_logs(configs, seeds, sessions_dir, report) -> tuple[list, str | None]:
    """Each run by the one-session loop, with its own log (which replays and verifies).

    A stop signal ends the run under way at its next step, its log closed with reason
    ``interrupted``, and starts no other (as ``train --headless`` stops).

    Returns:
        The runs, and what was interrupted (None if nothing was).
    """
    from tui_irl.analysis.compare import run_from_log
    from tui_irl.headless import stop_signals, teach_to_end
    from tui_irl.session.log import read_log
    from tui_irl.session.loop import Session
    from tui_irl.session.writer import open_log

    runs, done = [], 0
    total = len(configs) * len(seeds)
    with stop_signals() as stop:
        for number, (config, seed) in enumerate(itertools.product(configs, seeds), start=1):
            finished = f"; the {len(runs)} finished before {'it is' if len(runs) == 1 else 'are'} complete"
            if stop:  # between two runs
                return runs, f"interrupted before run {number} of {total}{finished}"
            c = config.replace(seed=seed)
            writer = open_log(c, sessions_dir)
            session = Session(c, sink=writer, undo_depth=0)
            if teach_to_end(session, stop, lambda n, before=done: report(before + n)) == "interrupted":
                return runs, (f"interrupted in run {number} of {total} after {session.step_count} steps and "
                              f"{len(session.episodes)} episodes; its log {shown(writer.path)} is closed"
                              f"{finished if runs else ''}")
            runs.append(run_from_log(read_log(writer.path)))
            done += c.episodes
            report(done)
    return runs, None


def window_snapshot(args: argparse.Namespace) -> int:
    """``tui-irl window --snapshot FILE.png LOG``: a picture of a logged state."""
    from tui_irl.window.snapshot import snapshot

    log = _load(args.log)
    width, height = snapshot(log, args.snapshot, frame=args.frame, cell_size=args.cell_size,
                             heat=args.heat, force=args.force)
    print(f"wrote {shown(args.snapshot)} ({width}x{height})")
    return 0
