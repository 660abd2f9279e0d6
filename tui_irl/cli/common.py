"""What several subcommands share: the configuration from the options, reading logs, finding them."""

from __future__ import annotations

import argparse
import os
import secrets
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tui_irl.app.term import spinner
from tui_irl.base.errors import UserError
from tui_irl.base.textsafe import shown
from tui_irl.core.layout import Layout, load_layout, parse_cell, parse_size
from tui_irl.session.config import SessionConfig, default_preset, preset_values, tunable
from tui_irl.session.teachers import load_teacher_spec

_AGENT_OPTIONS = (*tunable(), "name")
"""The configuration fields the options of ``train``, ``sweep`` and ``serve`` set (``--seed`` aside)."""

if TYPE_CHECKING:  # the log reader loads only when a log is read
    from tui_irl.session.log import SessionLog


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
    values = preset_values(args.preset or default_preset(args.algo))
    values.update(overrides(args))
    values["seed"] = args.seed if args.seed is not None else secrets.randbelow(2**31)
    config = SessionConfig(**values)
    load_teacher_spec(config.teacher)
    return config


BIG_LOG_BYTES = 8 << 20
"""A log this large takes about a second or more to read: a terminal is told what is going on."""


def load_log(path: str) -> SessionLog:
    """Read a log named on the command line, saying so on a terminal if it is large; warnings to stderr.

    Raises:
        LogFormatError: naming ``file:line`` and the field, for a log that cannot be read.
    """
    # start-up time: `tui-irl train` opens its app without the log reader
    from tui_irl.session.log import read_log

    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0  # read_log says what is wrong with it
    with spinner(f"reading {shown(path)} ({size / 1e6:,.0f} MB)…", enabled=size >= BIG_LOG_BYTES):
        log = read_log(path)
    for warning in log.warnings:
        print(f"tui-irl: warning: {shown(warning)}", file=sys.stderr)
    return log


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
