"""The ``tui-irl`` command: argument parsing, then one of the front ends.

Kept thin and quick to import: nothing heavy is imported until a subcommand runs, so
``tui-irl --help`` answers at once. Every user error ends as one line on stderr and exit
status 2.
"""

from __future__ import annotations

import argparse
import errno
import gc
import importlib
import os
import sys
from collections.abc import Sequence

from tui_irl.base.errors import UserError
from tui_irl.base.files import shortened
from tui_irl.base.textsafe import shown
from tui_irl.cli.parser import SUBCOMMANDS, build_parser

_COMMANDS = {
    "train": ("tui_irl.cli.train", "train"),
    "replay": ("tui_irl.cli.replay", "replay"),
    "sessions": ("tui_irl.cli.sessions", "list_sessions"),
    "compare": ("tui_irl.cli.compare", "compare"),
    "export": ("tui_irl.cli.compare", "compare"),
    "sweep": ("tui_irl.cli.sweep", "sweep"),
    "study": ("tui_irl.cli.study", "study"),
    "serve": ("tui_irl.cli.serve", "serve"),
    "window": ("tui_irl.cli.window", "window_snapshot"),
}
"""Each subcommand's front end, as (module, function): imported only when that command runs (start-up time:
``tui-irl --help`` and each command load only what they use)."""


def _with_default_command(argv: list[str]) -> list[str]:
    """``argv`` with ``train`` in front when it starts with an option (or is empty).

    A first word that is no subcommand is refused (exit status 2) with the subcommands named.
    """
    if not argv:
        return ["train"]
    first = argv[0]
    if first in SUBCOMMANDS or first in ("-h", "--help", "-V", "--version"):
        return argv
    if not first.startswith("-"):
        build_parser().error(f"unknown command {shortened(first)!r}: choose from {', '.join(SUBCOMMANDS)} "
                             "(options alone run train)")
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
        from tui_irl.session.writer import (
            describe,  # start-up time: `tui-irl --help` loads no session module but the configuration
        )

        _drop_stdout()
        try:
            print(f"tui-irl: error: cannot write the output: {describe(exc)}", file=sys.stderr)
        except OSError:  # the error output is full too: the status says it
            pass
        return 2


def _main(argv: list[str]) -> int:
    try:
        args = build_parser().parse_args(_with_default_command(argv))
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
        print(f"tui-irl: error: {shown(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno != errno.ENAMETOOLONG:
            raise
        # The options' paths are checked as they are parsed (tui_irl.cli.options.path); this is a
        # path made from one, a log's or a figure's name in a folder near the limit.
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
    module, function = _COMMANDS[args.command]
    return getattr(importlib.import_module(module), function)(args)
