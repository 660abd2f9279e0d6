"""``tui-irl train``: the app, or a headless run with ``--headless``."""

from __future__ import annotations

import argparse

from tui_irl.base.errors import UserError
from tui_irl.cli.apps import interactive, run_app
from tui_irl.cli.common import config_from_args, warn_unreachable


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
        # start-up time: the app's first screen does without the metrics and the log reader
        from tui_irl.cli.headless import train_headless

        return train_headless(config, args.sessions_dir, log=not args.no_log, progress=not args.no_progress,
                              as_json=args.format == "json")
    if not interactive():
        raise UserError("the app needs a terminal; use --headless in scripts")
    from tui_irl.app.app import make_app  # start-up time: Textual loads only when the app opens

    return run_app(make_app(config, sessions_dir=args.sessions_dir, log=not args.no_log, window=args.window))
