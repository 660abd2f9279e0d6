"""What each ``tui-irl`` subcommand does, once :mod:`tui_irl.cli` has parsed its arguments."""

from __future__ import annotations

import argparse
import secrets
import sys
from pathlib import Path

from tui_irl.core.layout import Layout, load_layout, parse_cell, parse_size
from tui_irl.errors import UserError
from tui_irl.session.config import SessionConfig, default_preset, preset_values
from tui_irl.session.log import read_log

_AGENT_OPTIONS = ("algo", "episodes", "max_steps", "alpha", "gamma", "epsilon", "epsilon_decay",
                  "epsilon_min", "mode", "teacher", "reward_size", "goal_reward", "hazard_reward",
                  "step_reward", "cell_size", "name")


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


def config_from_args(args: argparse.Namespace) -> SessionConfig:
    """The session configuration: the preset's values, overridden by every option given.

    Raises:
        UserError: for any value that cannot be used.
    """
    values = preset_values(args.preset or default_preset(args.algo))
    values.update(overrides(args))
    values["seed"] = args.seed if args.seed is not None else secrets.randbelow(2**31)
    return SessionConfig(**values)


def train(args: argparse.Namespace) -> int:
    """``tui-irl train``: the app, or a headless run with ``--headless``."""
    config = config_from_args(args)
    if args.no_progress and not args.headless:
        raise UserError("--no-progress goes with --headless")
    if args.window and args.headless:
        raise UserError("--window goes with the app, not with --headless")
    if args.headless:
        from tui_irl.headless import train_headless

        return train_headless(config, args.sessions_dir, log=not args.no_log, progress=not args.no_progress)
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
    failed = [c.failure for c in app.controllers if c.failure]
    for failure in failed:
        print(f"tui-irl: error: {failure}", file=sys.stderr)
    for c in app.controllers:
        if c.log_path is not None:
            print(f"session log: {c.log_path}", file=sys.stderr if served() else sys.stdout)
    return 2 if failed else (status or 0)


def _load(path: str):
    log = read_log(path)
    for warning in log.warnings:
        print(f"tui-irl: warning: {warning}", file=sys.stderr)
    return log


def replay(args: argparse.Namespace) -> int:
    """``tui-irl replay``: ``--verify`` checks a log bit for bit; otherwise print its summary."""
    log = _load(args.log)
    if args.verify:
        from tui_irl.session.replay import verify

        report = verify(log)
        if report.ok:
            print(f"{log.path}: identical — {report.steps} steps, {report.episodes} episode "
                  f"summaries and {report.undos} undos replayed bit for bit")
            return 0
        where = f"{log.path}:{report.line}" if report.line else str(log.path)
        print(f"{where}: differs at {report.message}")
        return 1
    if args.headless or not _interactive():
        from tui_irl.analysis.metrics import session_metrics
        from tui_irl.term import console, session_title, summary_table

        console().print(summary_table(session_metrics(log), f"{log.path.name}: {session_title(log.config)}"))
        return 0
    from tui_irl.ui.app import make_replay_app

    return _run_app(make_replay_app(log, sessions_dir=args.sessions_dir, window=args.window))


def list_sessions(args: argparse.Namespace) -> int:
    """``tui-irl sessions``: a table of the logs in the sessions folder."""
    from rich import box
    from rich.table import Table

    from tui_irl.errors import LogFormatError
    from tui_irl.session.writer import sessions_dir
    from tui_irl.term import console

    folder = sessions_dir(args.sessions_dir)
    if not folder.is_dir():
        raise UserError(f"no sessions folder {folder}")
    files = sorted(folder.glob("*.jsonl"))
    rows: list[tuple[str, ...]] = []
    broken = 0
    for path in files:
        try:
            log = read_log(path)
        except LogFormatError as exc:
            print(f"tui-irl: error: {exc}", file=sys.stderr)
            broken += 1
            continue
        episodes = log.episodes
        goals = sum(e["outcome"] == "goal" for e in episodes)
        end = log.end
        state = end["reason"] if end else ("cut off" if log.warnings else "open")
        cfg = log.config
        rows.append((path.stem, cfg.algo, cfg.mode, cfg.teacher, str(len(episodes)),
                     f"{100 * goals / len(episodes):.0f}%" if episodes else "—", state))
    headers = ("log", "algo", "mode", "teacher", "episodes", "success", "end")
    table = Table(title=f"Sessions in {folder} (.jsonl files)", title_justify="left",
                  header_style="bold", box=box.SIMPLE_HEAD, pad_edge=False)
    for i, name in enumerate(headers):
        width = max([len(name)] + [len(r[i]) for r in rows])
        if i == 0:  # the name folds if the terminal is narrow; the short columns stay whole
            table.add_column(name, overflow="fold", ratio=1)
        else:
            table.add_column(name, justify="right" if i in (4, 5) else "left", no_wrap=True,
                             min_width=width)
    for row in rows:
        table.add_row(*row)
    out = console()
    if files:
        out.print(table)
    else:
        out.print(f"no session logs in {folder}")
    return 2 if broken else 0


def log_paths(items: list[str]) -> list[Path]:
    """The logs named on the command line; a folder stands for the ``.jsonl`` files in it.

    Raises:
        UserError: for a name that is neither, or a folder with no logs.
    """
    paths: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.glob("*.jsonl"))
            if not found:
                raise UserError(f"no session logs (.jsonl) in {p}")
            paths.extend(found)
        else:
            paths.append(p)
    return paths


def compare(args: argparse.Namespace) -> int:
    """``tui-irl compare``: the comparison as a table (with charts), CSV, JSON or Markdown."""
    from tui_irl.analysis.compare import compare as make_groups
    from tui_irl.analysis.compare import parse_group_by, run_from_log

    group_by = parse_group_by(args.group_by)
    if args.output and args.format == "table":
        raise UserError("-o needs --format csv, json or md")
    runs = []
    for p in log_paths(args.logs):
        run = run_from_log(_load(str(p)))
        if run.metrics.episodes == 0:  # nothing to measure: it would only pull the means to zero
            print(f"tui-irl: warning: {p}: no finished episode; left out", file=sys.stderr)
            continue
        runs.append(run)
    if not runs:
        raise UserError("none of the logs has a finished episode to compare")
    groups = make_groups(runs, group_by, seed=args.seed)
    return _emit(groups, args, group_by, f"Comparison of {len(runs)} sessions", seed=args.seed)


def _emit(groups, args: argparse.Namespace, group_by: tuple[str, ...], title: str, *, seed: int) -> int:
    """Print or write a comparison as ``--format``, ``-o`` and ``--figures`` ask."""
    from tui_irl.analysis.export import to_csv, to_json, to_markdown, write_atomic

    if args.figures:
        from tui_irl.analysis.figures import write_figures

        written = write_figures(groups, args.figures, force=args.force)
        print(f"figures: {len(written)} files in {args.figures}", file=sys.stderr)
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
        print(f"wrote {args.output}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def sweep(args: argparse.Namespace) -> int:
    """``tui-irl sweep``: every algorithm × mode × teacher for every seed, then the comparison."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from tui_irl.analysis.compare import DEFAULT_GROUP_BY, compare
    from tui_irl.analysis.sweep import agent_steps_per_second, combinations
    from tui_irl.analysis.sweep import sweep as run_sweep
    from tui_irl.term import console

    if args.seeds < 1:
        raise UserError(f"--seeds must be at least 1, not {args.seeds}")
    if args.seed_start < 0:
        raise UserError(f"--seed-start must be at least 0, not {args.seed_start}")
    if args.output and args.format == "table":
        raise UserError("-o needs --format csv, json or md")
    base = overrides(args, skip=("algo", "mode", "teacher", "name"))
    configs = combinations(base, args.algo, args.mode, args.teacher,
                           lambda algo: preset_values(args.preset or default_preset(algo)))
    seeds = list(range(args.seed_start, args.seed_start + args.seeds))
    err = console(stderr=True)
    with Progress(TextColumn("[bold]sweep[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
                  TimeElapsedColumn(), console=err, transient=True, disable=args.no_progress) as bar:
        task = bar.add_task("sweep", total=sum(len(seeds) * c.episodes for c in configs))
        report = lambda n: bar.update(task, completed=n)  # noqa: E731
        if args.logs:
            runs = _sweep_with_logs(configs, seeds, args.sessions_dir, report)
            rate = None
        else:
            runs, batches = run_sweep(configs, seeds, progress=report)
            rate = agent_steps_per_second(batches)
    where = f" at {rate:,.0f} agent-steps/s" if rate else ", one log per run"
    err.print(f"{len(runs)} runs: {len(configs)} combinations × {len(seeds)} seeds{where}")
    groups = compare(runs, DEFAULT_GROUP_BY)
    return _emit(groups, args, DEFAULT_GROUP_BY, f"Sweep of {len(seeds)} seeds per combination", seed=0)


def _sweep_with_logs(configs, seeds, sessions_dir, report):
    """Each run by the one-session loop, with its own log (which replays and verifies)."""
    from tui_irl.analysis.compare import run_from_log
    from tui_irl.session.loop import Session
    from tui_irl.session.writer import open_log

    runs, done = [], 0
    for config in configs:
        for seed in seeds:
            c = config.replace(seed=seed)
            writer = open_log(c, sessions_dir)
            session = Session(c, sink=writer, undo_depth=0)
            step = session.teacher_step
            while not session.finished:
                step()
            session.close()
            runs.append(run_from_log(read_log(writer.path)))
            done += c.episodes
            report(done)
    return runs


def window_snapshot(args: argparse.Namespace) -> int:
    """``tui-irl window --snapshot FILE.png LOG``: a picture of a logged state."""
    from tui_irl.window.snapshot import snapshot

    if args.cell_size is not None and args.cell_size < 4:
        raise UserError(f"--cell-size must be at least 4, not {args.cell_size}")
    log = _load(args.log)
    width, height = snapshot(log, args.snapshot, frame=args.frame, cell_size=args.cell_size,
                             heat=args.heat, force=args.force)
    print(f"wrote {args.snapshot} ({width}x{height})")
    return 0
