"""``tui-irl serve``: the training app in a web browser, every visitor a session of their own.

The options and the command; the server itself is :mod:`tui_irl.server` (textual-serve), imported
only when it starts, so that ``tui-irl --help`` stays quick. Each browser connection runs
``tui-irl train`` with the server's train options as a process of its own: its own seed (unless
``--seed`` fixes one) and its own log in the sessions folder.
"""

from __future__ import annotations

import argparse
import html
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from string import Template
from typing import Protocol

from tui_irl.errors import UserError
from tui_irl.options import number, parser_actions

DEFAULT_PORT = 8000
DEFAULT_MAX_SESSIONS = 8
SERVER_OPTIONS = ("host", "port", "max_sessions")
PAGES = Path(__file__).resolve().parent / "web"


class Watch(Protocol):
    """What the server's console says about one session while it runs (``study serve``'s events)."""

    def poll(self) -> list[str]:
        """The lines to print for what happened since the last call (the first: on start)."""

    def end(self) -> list[str]:
        """The lines to print once the session's process has ended."""


@dataclass(frozen=True)
class Visit:
    """What a visitor of the server gets: a session (its command line), or a page instead."""

    argv: list[str] | None = None
    page: tuple[int, str] | None = None
    """The HTTP status and the HTML of the page."""
    kind: str = "message"
    """What the page is, for the session page's script (``finished``: the participant is done)."""
    watch: Watch | None = None
    """What the console says while the session runs, if anything."""


def page(name: str, **values) -> str:
    """One of the pages in ``tui_irl/web`` with its ``$names`` filled in (values are escaped)."""
    text = (PAGES / name).read_text(encoding="utf-8")
    return Template(text).substitute({k: html.escape(str(v)) for k, v in values.items()})


def add_server_options(parser: argparse.ArgumentParser) -> None:
    """``--host``, ``--port`` and ``--max-sessions`` (``tui-irl serve`` and ``tui-irl study serve``)."""
    g = parser.add_argument_group("server")
    g.add_argument("--host", default="127.0.0.1",
                   help="the address to listen on (default 127.0.0.1: this machine only; 0.0.0.0: every network)")
    g.add_argument("--port", type=number("port"), default=DEFAULT_PORT, metavar="N",
                   help=f"the port (default {DEFAULT_PORT}; 0: any free one)")
    g.add_argument("--max-sessions", type=number("max_sessions"), default=DEFAULT_MAX_SESSIONS, metavar="N",
                   help="sessions at once; the next visitor is told the server is full "
                   f"(default {DEFAULT_MAX_SESSIONS})")


def add_parser(sub, agent_options: Callable[..., None]) -> None:
    """The ``serve`` subcommand: the server's options and the train options it passes on."""
    serve = sub.add_parser(
        "serve", help="serve the training app to web browsers: every visitor trains their own session",
        description="Serve the training app over HTTP (textual-serve). Every browser that opens the "
        "page runs its own session, with its own log in the sessions folder; the train options "
        "apply to every session (each gets a fresh seed unless --seed is given).",
    )
    add_server_options(serve)
    agent_options(serve, many=False)
    g = serve.add_argument_group("session")
    g.add_argument("--seed", type=number("seed"), metavar="N",
                   help="the same seed for every session (default: a fresh one each)")
    g.add_argument("--name", help="a label for the sessions, added to their log file names")
    g.add_argument("--sessions-dir", metavar="DIR", help="where logs go (default: $TUI_IRL_SESSIONS or ./sessions)")
    # The options that make a train command line again.
    serve.set_defaults(train_actions=[a for a in parser_actions(serve)
                                      if a.option_strings and a.dest not in (*SERVER_OPTIONS, "help")])


def train_argv(args: argparse.Namespace) -> list[str]:
    """The ``tui-irl train`` options that give the train options of ``args``."""
    argv: list[str] = []
    for action in args.train_actions:
        value = getattr(args, action.dest, None)
        if value is None or value is False:
            continue
        flag = next(s for s in action.option_strings if s.startswith("--"))
        if value is True:
            argv.append(flag)
        elif isinstance(value, list):
            argv += [flag, *map(str, value)]
        else:
            argv.append(f"{flag}={value}")
    return argv


def check_server_options(args: argparse.Namespace) -> None:
    """A one-line error for an address, a port or a session cap that cannot be used."""
    if not args.host.strip():
        raise UserError("--host is empty; give an address such as 127.0.0.1 or 0.0.0.0")
    if not 0 <= args.port <= 65535:
        raise UserError(f"--port must be between 0 and 65535, not {args.port}")
    if args.max_sessions < 1:
        raise UserError(f"--max-sessions must be at least 1, not {args.max_sessions}")


def sessions_folder(args: argparse.Namespace) -> Path:
    """The sessions folder as an absolute path (the session processes are told it explicitly).

    Raises:
        UserError: if it cannot be made.
    """
    from tui_irl.session.writer import sessions_dir

    folder = Path(sessions_dir(args.sessions_dir)).resolve()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create sessions folder {folder}: {exc.strerror or exc}") from None
    return folder


def serve(args: argparse.Namespace) -> int:
    """``tui-irl serve``: check every option as ``train`` would, then serve until Ctrl-C."""
    from tui_irl.commands import config_from_args

    check_server_options(args)
    config_from_args(args)  # a bad train option fails here, once, not in every visitor's session
    folder = sessions_folder(args)
    args.sessions_dir = str(folder)
    command = [sys.executable, "-m", "tui_irl", "train", *train_argv(args)]
    from tui_irl.server import SessionServer

    server = SessionServer(lambda _participant, _query, _running: Visit(argv=command), host=args.host, port=args.port,
                           max_sessions=args.max_sessions,
                           about=f"each visitor trains their own session; logs go to {folder}")
    return run_server(server)


def run_server(server) -> int:
    """Run ``server`` until Ctrl-C, SIGTERM or SIGHUP (every session closes its log on the way out).

    Raises:
        UserError: if the address cannot be listened on.
    """
    try:
        import asyncio  # here, not at the top: `tui-irl --help` builds this parser

        asyncio.run(server.run())
    except OSError as exc:
        raise UserError(f"cannot listen on {server.host} port {server.port}: {exc.strerror or exc}") from None
    return 0
