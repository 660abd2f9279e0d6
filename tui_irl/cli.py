"""The ``tui-irl`` command: argument parsing, then one of the front ends.

Kept thin and quick to import: nothing heavy is imported until a subcommand runs, so
``tui-irl --help`` answers at once. Every user error ends as one line on stderr and exit
status 2.
"""

from __future__ import annotations

import argparse
import errno
import gc
import os
import sys
from collections.abc import Sequence

from tui_irl import __version__
from tui_irl.errors import UserError
from tui_irl.options import Parser as _Parser
from tui_irl.options import check_text_options, number
from tui_irl.serve import add_parser as add_serve_parser
from tui_irl.session import config

_COMMANDS = {
    "train": ("tui_irl.commands", "train"),
    "replay": ("tui_irl.commands", "replay"),
    "sessions": ("tui_irl.commands", "list_sessions"),
    "compare": ("tui_irl.commands", "compare"),
    "export": ("tui_irl.commands", "compare"),
    "sweep": ("tui_irl.commands", "sweep"),
    "study": ("tui_irl.study_cli", "study"),
    "serve": ("tui_irl.serve", "serve"),
    "window": ("tui_irl.commands", "window_snapshot"),
}
"""Each subcommand's front end, as (module, function): imported only when that command runs."""
SUBCOMMANDS = tuple(_COMMANDS)


def _parser() -> _Parser:
    top = _Parser(
        prog="tui-irl",
        description="A terminal laboratory for interactive reinforcement learning. "
        "With no subcommand, runs 'train'.",
    )
    top.add_argument("--version", action="version", version=f"tui-irl {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    train = sub.add_parser(
        "train", help="train an agent: in the terminal app, or --headless with a teacher",
        description="Train a tabular agent on the warehouse grid. Options left out come from the "
        "preset (default: paper-q, or paper-sarsa with --algo sarsa).",
    )
    _agent_options(train, many=False)
    g = train.add_argument_group("session")
    g.add_argument("--seed", type=number("seed"), metavar="N",
                   help="random seed (default: a fresh one, recorded in the log)")
    g.add_argument("--name", help="a label for the session, added to its log file name")
    g.add_argument("--sessions-dir", metavar="DIR", help="where logs go (default: $TUI_IRL_SESSIONS or ./sessions)")
    g.add_argument("--no-log", action="store_true", help="keep no session log")
    g.add_argument("--headless", action="store_true", help="no app: run the teacher to the end and print a summary")
    g.add_argument("--no-progress", action="store_true", help="with --headless: no progress bar")
    g.add_argument("--format", choices=("text", "json"), default="text",
                   help="with --headless: the summary as text (default) or as one JSON document for scripts")
    g.add_argument("--window", action="store_true", help="open the pygame window beside the app (w toggles it)")

    replay = sub.add_parser(
        "replay", help="replay a recorded session in the app, verify it, or summarise it",
        description="Open a recorded session in the replay screen (play, step both ways, jump, "
        "branch into a new live session). --verify rebuilds it and checks every step bit for bit "
        "(exit 0 identical, 1 different); --headless prints its summary.",
    )
    replay.add_argument("log", metavar="LOG", help="a session log (.jsonl)")
    replay.add_argument("--verify", action="store_true", help="rebuild the session and check every record")
    replay.add_argument("--headless", action="store_true",
                        help="print the session's summary (no app; also what happens without a terminal)")
    replay.add_argument("--format", choices=("text", "json"), default="text",
                        help="with --verify or --headless: text (default) or one JSON document for scripts")
    replay.add_argument("--sessions-dir", metavar="DIR", help="where a branch's log goes (default: as train)")
    replay.add_argument("--window", action="store_true", help="open the pygame window beside the replay")

    window = sub.add_parser(
        "window", help="save a picture of a logged state (as the pygame window draws it)",
        description="Save a PNG of a session's state after a given number of frames (step and undo "
        "records; default: the end), drawn as the pygame window draws it — for reports.",
    )
    window.add_argument("log", metavar="LOG", help="a session log (.jsonl)")
    window.add_argument("--snapshot", metavar="FILE.png", required=True, help="the PNG file to write")
    window.add_argument("--frame", type=number("frame"), metavar="N",
                        help="the state after N frames (default: the end)")
    window.add_argument("--cell-size", type=number("cell_size"), metavar="PX",
                        help="pixels per cell (default: the log's, 100)")
    window.add_argument("--heat", action="store_true", help="draw V(s) as a heat map and the greedy policy")
    window.add_argument("--force", action="store_true", help="replace the file if it exists")

    compare = sub.add_parser(
        "compare", aliases=["export"], help="compare sessions: the study's Table 2 with statistics, files, figures",
        description="Compare recorded sessions. Sessions that share every setting but the seed form a "
        "group (--group-by chooses); each group is a column with mean ± std, a 95 %% interval and, "
        "from 5 runs, the interquartile mean.",
    )
    compare.add_argument("logs", nargs="+", metavar="LOG", help="session logs, or folders of them")
    compare.add_argument("--format", choices=("table", "csv", "json", "md"), default="table",
                         help="table (the terminal, with charts; default), csv, json or md")
    compare.add_argument("-o", "--output", metavar="FILE", help="write csv/json/md to FILE (default: stdout)")
    compare.add_argument("--figures", metavar="DIR", help="write the figures (PNG and SVG) into DIR")
    compare.add_argument("--group-by", metavar="FIELDS",
                         help="comma-separated configuration fields (default: algo, mode, teacher and every "
                         "other setting in which the sessions differ), or session")
    compare.add_argument("--seed", type=number("bootstrap_seed"), metavar="N", default=0,
                         help="seed of the bootstrap (default 0)")
    compare.add_argument("--no-charts", action="store_true", help="with --format table: the table only")
    compare.add_argument("--force", action="store_true", help="replace output files that exist")

    sweep = sub.add_parser(
        "sweep", help="train every algorithm × mode × teacher for many seeds and compare them",
        description="Train every combination for every seed, headless and vectorised (all seeds "
        "of a combination advance together in numpy), and compare them as compare does. With "
        "--logs each run is trained by the one-session loop instead and keeps a log that replays.",
    )
    _agent_options(sweep, many=True)
    g = sweep.add_argument_group("sweep")
    g.add_argument("--seeds", type=number("seeds"), default=10, metavar="N", help="seeds per combination (default 10)")
    g.add_argument("--seed-start", type=number("seed_start"), default=0, metavar="N", help="the first seed (default 0)")
    g.add_argument("--format", choices=("table", "csv", "json", "md"), default="table",
                   help="the comparison: table (default), csv, json or md")
    g.add_argument("-o", "--output", metavar="FILE", help="write the comparison (csv/json/md) to FILE")
    g.add_argument("--figures", metavar="DIR", help="write the figures (PNG and SVG) into DIR")
    g.add_argument("--logs", action="store_true", help="keep a session log per run (the one-session loop)")
    g.add_argument("--sessions-dir", metavar="DIR", help="where --logs go (default: $TUI_IRL_SESSIONS or ./sessions)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--no-charts", action="store_true", help="with --format table: the table only")
    g.add_argument("--force", action="store_true", help="replace output files that exist")

    add_serve_parser(sub, _agent_options)

    sessions = sub.add_parser("sessions", help="list the recorded sessions",
                              description="List the session logs in the sessions folder.")
    sessions.add_argument("--sessions-dir", metavar="DIR", help="the folder (default: $TUI_IRL_SESSIONS or ./sessions)")
    sessions.add_argument("--format", choices=("table", "json"), default="table",
                          help="table (default; one line per log when not on a terminal) or json for scripts")

    from tui_irl.study_cli import add_study_parser

    add_study_parser(sub, _Parser, config.TEACHER_HELP)
    return check_text_options(top)


def _agent_options(parser: argparse.ArgumentParser, *, many: bool) -> None:
    """The options of a session's configuration, and the layout's.

    One option per tunable field of the configuration's declaration
    (:class:`~tui_irl.session.config.SessionConfig`); with ``many``, the fields a sweep takes
    several values of take lists.
    """
    groups = {name: parser.add_argument_group(name) for name in ("agent", "feedback", "warehouse")}
    groups["agent"].add_argument("--preset", choices=tuple(config.PRESETS),
                                 help="paper-q / paper-sarsa: the reference study's Table 1; fast: learns in a "
                                 "few dozen episodes")
    for f, s in config.declared():
        if not s.tunable:
            continue
        flags = ("--" + f.name.replace("_", "-"), *s.aliases)
        kind: dict = {"choices": s.choices} if s.choices else {"metavar": s.metavar}
        if s.bounds is not None:
            kind["type"] = number(f.name)
        if many and s.many:
            groups[s.group].add_argument(*flags, dest=f.name, nargs="+", default=[f.default], **kind,
                                         help=f"{s.help}; several make a run each (default {f.default})")
        else:
            told = "" if "default" in s.help else f" ({_default(f.name, f.default)})"
            groups[s.group].add_argument(*flags, dest=f.name, **kind, help=s.help + told)
    g = groups["warehouse"]
    g.add_argument("--layout", metavar="NAME|FILE",
                   help="a built-in layout (paper, shelves-6x6, aisle-5x8) or a layout file")
    g.add_argument("--size", metavar="N|RxC", help="grid size (Table 1: 4)")
    g.add_argument("--goal", metavar="R,C", help="the task cell (Table 1: 2,2)")
    g.add_argument("--hazards", nargs="*", metavar="R,C",
                   help="hazard cells (Table 1: 1,2 3,2); give none for no hazards")
    g.add_argument("--shelves", nargs="*", metavar="R,C", help="shelf cells that block movement")
    g.add_argument("--start", metavar="R,C|random", help="a fixed start cell (default: random each episode)")


def _default(name: str, default: object) -> str:
    """Where an option left out takes its value from, for its help."""
    paper = [config.PRESETS[p].get(name) for p in ("paper-q", "paper-sarsa")]
    if None in paper:
        return f"default {default}"
    if isinstance(default, str):
        return "default: the preset's"
    q, sarsa = paper
    return f"Table 1: {q}" if q == sarsa else f"Table 1: {q} Q, {sarsa} SARSA"


def _with_default_command(argv: list[str]) -> list[str]:
    if not argv:
        return ["train"]
    first = argv[0]
    if first in SUBCOMMANDS or first in ("-h", "--help", "--version"):
        return argv
    return ["train", *argv]


def _opens_the_app(args: argparse.Namespace) -> bool:
    """Whether the command runs the terminal app (train, replay or a study participant, not headless)."""
    if getattr(args, "headless", True):
        return False
    return args.command in ("train", "replay") or (args.command == "study" and args.study_command == "run")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``tui-irl`` with ``argv`` (default: the process's arguments); returns the exit status."""
    # numpy's OpenBLAS starts a worker thread per further core when numpy is imported, and each
    # spins for about a tenth of a second of CPU; tui-irl's arrays are a few dozen numbers, so
    # one thread does (unless the user chose otherwise). Set before anything imports numpy.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    _tolerate_narrow_output()
    try:
        return _main(list(sys.argv[1:] if argv is None else argv))
    except BrokenPipeError:  # the reader (head, less) went away: stop quietly, as cat does
        _drop_stdout()
        return 141
    except OSError as exc:
        if exc.errno not in _OUTPUT_ERRNOS:
            raise
        from tui_irl.session.writer import describe

        _drop_stdout()
        try:
            print(f"tui-irl: error: cannot write the output: {describe(exc)}", file=sys.stderr)
        except OSError:  # the error output is full too: the status says it
            pass
        return 2


def _main(argv: list[str]) -> int:
    try:
        args = _parser().parse_args(_with_default_command(argv))
    except SystemExit as exc:
        if exc.code == 0:  # --help or --version: argparse itself ignores a failed write
            sys.stdout.flush()
        raise
    if _opens_the_app(args):
        # Start-up makes tens of thousands of objects that live as long as the app (modules,
        # widgets, styles): the cyclic collector would sweep them again and again before the
        # first screen. It stays off until the app freezes that heap (IRLApp._freeze_heap).
        gc.disable()
    try:
        status = _dispatch(args)
        sys.stdout.flush()  # a write that fails (a full disk under a redirect) fails here, not at exit
        return status
    except UserError as exc:
        from tui_irl.textsafe import shown

        print(f"tui-irl: error: {shown(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno != errno.ENAMETOOLONG:
            raise
        # The options' paths are checked as they are parsed (tui_irl.options.path); this is a
        # path made from one, a log's or a figure's name in a folder near the limit.
        from tui_irl.core.files import shortened
        from tui_irl.textsafe import shown

        name = os.fsdecode(exc.filename) if exc.filename is not None else "a path"
        print(f"tui-irl: error: {shown(shortened(name))}: the path is too long for the system "
              f"({exc.strerror})", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tui-irl: interrupted", file=sys.stderr)
        return 130


_OUTPUT_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
"""Write errors that reach :func:`main` only from the output (files tui-irl writes itself say
what failed where they fail, and reading never runs out of space): a full disk or a file size
limit under a redirect."""


def _tolerate_narrow_output() -> None:
    """Write ``?`` for what standard output's encoding lacks, instead of ending the command.

    That is under an encoding that is not UTF-8: a Latin-1 locale, ``PYTHONIOENCODING=ascii``
    (no ``ε``, ``—`` or ``·``).
    """
    stdout = sys.stdout
    encoding = (getattr(stdout, "encoding", None) or "").lower().replace("-", "").replace("_", "")
    if encoding not in ("utf8", "utf8sig") and hasattr(stdout, "reconfigure"):
        try:
            stdout.reconfigure(errors="replace")
        except (ValueError, OSError):
            pass


def _drop_stdout() -> None:
    """Send what is left of standard output to /dev/null, so the exit's flush cannot fail again."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _dispatch(args: argparse.Namespace) -> int:
    """Run the parsed command; its exit status."""
    import importlib

    module, function = _COMMANDS[args.command]
    return getattr(importlib.import_module(module), function)(args)
