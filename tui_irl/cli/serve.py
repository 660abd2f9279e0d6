"""``tui-irl serve``: the training app in a web browser, every visitor a session of their own.

The options and the command; the server itself is :mod:`tui_irl.web.server` (textual-serve), imported
only when it starts, so that ``tui-irl --help`` stays quick. Each browser connection runs
``tui-irl train`` with the server's train options as a process of its own: its own seed (unless
``--seed`` fixes one) and its own log in the sessions folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tui_irl.base.errors import UserError
from tui_irl.cli.common import config_from_args
from tui_irl.session.writer import sessions_dir
from tui_irl.web.pages import Visit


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
    folder = Path(sessions_dir(args.sessions_dir)).resolve()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create sessions folder {folder}: {exc.strerror or exc}") from None
    return folder


def serve(args: argparse.Namespace) -> int:
    """``tui-irl serve``: check every option as ``train`` would, then serve until Ctrl-C."""
    check_server_options(args)
    config_from_args(args)  # a bad train option fails here, once, not in every visitor's session
    folder = sessions_folder(args)
    args.sessions_dir = str(folder)
    command = [sys.executable, "-m", "tui_irl", "train", *train_argv(args)]
    # start-up time: aiohttp and textual-serve load only to serve
    from tui_irl.web.server import SessionServer, run_server


    server = SessionServer(lambda _participant, _query, _running: Visit(argv=command), host=args.host, port=args.port,
                           max_sessions=args.max_sessions,
                           about=f"each visitor trains their own session; logs go to {folder}")
    return run_server(server)
