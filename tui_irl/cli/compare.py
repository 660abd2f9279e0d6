"""``tui-irl compare`` (and ``export``): the comparison of logged sessions as a table, CSV, JSON or Markdown."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tui_irl.analysis.compare import branch_warnings, default_group_by, grouping_note, parse_group_by, run_from_log
from tui_irl.analysis.compare import compare as make_groups
from tui_irl.analysis.export import check_writable, episodes_csv, to_csv, to_json, to_markdown, write_atomic
from tui_irl.analysis.figures import write_figures
from tui_irl.app.term import comparison_table, console
from tui_irl.base.errors import UserError
from tui_irl.base.textsafe import shown, shown_lines
from tui_irl.cli.charts import render_charts
from tui_irl.cli.common import load_log, log_paths
from tui_irl.session.log import NotASessionLog


def compare(args: argparse.Namespace) -> int:
    """``tui-irl compare``: the comparison as a table (with charts), CSV, JSON or Markdown."""
    group_by = parse_group_by(args.group_by)
    check_outputs(args)
    runs = []
    for p, listed in log_paths(args.logs):
        try:
            log = load_log(str(p))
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
    return emit(groups, args, group_by, f"Comparison of {len(runs)} sessions", seed=args.seed)


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse outputs that cannot go together, before any work is done."""
    if args.output and args.format == "table":
        raise UserError("-o needs --format csv, json or md")
    if args.output and args.episodes_csv and _same_file(args.output, args.episodes_csv):
        raise UserError(f"-o and --episodes-csv name the same file, {shown(args.output)}")
    for name in (args.output, args.episodes_csv):  # known now, not after a sweep's hours (checked again on writing)
        if name:
            check_writable(Path(name), force=args.force)


def _same_file(a: str, b: str) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, RuntimeError, ValueError):
        return a == b


def emit(groups, args: argparse.Namespace, group_by: tuple[str, ...], title: str, *, seed: int) -> int:
    """Print or write a comparison as ``--format``, ``-o``, ``--episodes-csv`` and ``--figures`` ask."""
    if args.figures:
        written = write_figures(groups, args.figures, force=args.force)
        print(f"figures: {len(written)} files in {shown(args.figures)}", file=sys.stderr)
    if args.episodes_csv:
        write_atomic(Path(args.episodes_csv), (chunk.encode() for chunk in episodes_csv(groups)), force=args.force)
        print(f"wrote {shown(args.episodes_csv)}", file=sys.stderr)
    note = grouping_note(groups, group_by)
    if args.format == "table":
        out = console()
        out.print(comparison_table(groups, title))
        out.print(note, markup=False, highlight=False)
        if not args.no_charts and not args.figures:
            out.file.write(render_charts(groups, width=min(out.width, 120), color=out.is_terminal))
        return 0
    text = {"csv": lambda: to_csv(groups),
            "json": lambda: to_json(groups, group_by=group_by, seed=seed),
            "md": lambda: to_markdown(groups, note=note)}[args.format]()
    if args.output:
        write_atomic(Path(args.output), text.encode(), force=args.force)
        print(f"wrote {shown(args.output)}", file=sys.stderr)
    else:
        sys.stdout.write(shown_lines(text))  # labels come from the logs (JSON escapes its own)
    return 0
