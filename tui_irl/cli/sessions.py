"""``tui-irl sessions``: a table of the logs in the sessions folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich import box
from rich.table import Table
from rich.text import Text

from tui_irl.app.term import console, natural_width, plain
from tui_irl.base.errors import LogFormatError, UserError
from tui_irl.base.textsafe import shown
from tui_irl.cli.common import folder_logs
from tui_irl.cli.jsonout import write_json
from tui_irl.session.log import NotASessionLog, read_log
from tui_irl.session.writer import sessions_dir


def list_sessions(args: argparse.Namespace) -> int:
    """``tui-irl sessions``: a table of the logs in the sessions folder (or ``--format json``).

    The exit status is 2 if a log could not be read (each is named on stderr), else 0.
    """
    folder = sessions_dir(args.sessions_dir)
    if not folder.is_dir():
        raise UserError(f"no sessions folder {folder}")
    files = folder_logs(folder)
    rows, broken = _session_rows(files)
    if args.format == "json":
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
