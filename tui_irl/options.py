"""Argument types and parser rules shared by every subcommand.

One rule for every option: a number is checked against its bounds in :mod:`tui_irl.limits`
(the same bounds a session's configuration is checked against), and a text value may not be
empty. An error is one line, naming the option, and exit status 2.

Negative numbers are values, not options: ``--hazard-reward -1e3`` and ``--step-reward
-1E-2`` work as ``--hazard-reward=-1e3`` does (plain argparse reads only ``-1`` and ``-0.5``
as numbers).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable

from tui_irl import limits

NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf$|infinity$|nan$)", re.IGNORECASE)
"""What a negative number looks like on the command line: no option of tui-irl starts so."""


def number(name: str) -> Callable[[str], int | float]:
    """An argparse ``type`` for the number ``name`` of :data:`tui_irl.limits.BOUNDS`."""
    bound = limits.BOUNDS[name]

    def parse(text: str) -> int | float:
        try:
            return bound.parse(text)
        except limits.BoundsError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = name
    return parse


def text(value: str) -> str:
    """An argparse ``type`` for a text value (a file, folder, cell, spec…): never empty."""
    if not value.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return value


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2.

    It also reads ``-1e3``, ``-.5`` and ``-inf`` as values rather than as unknown options.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def _print_message(self, message: str, file=None) -> None:
        # argparse ignores a failed write of help or an error; tui-irl reports it (see cli.main)
        if message:
            (file or sys.stderr).write(message)

    def error(self, message: str) -> None:  # noqa: D102
        from tui_irl.textsafe import shown

        self.exit(2, f"{self.prog}: error: {shown(message)} (see {self.prog} --help)\n")


def refuse_empty_text(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Give every text option and argument of ``parser`` and its subcommands the :func:`text` type.

    So no empty value (``-o ''``, ``--goal ''``) passes unnoticed, options added later included.
    Options with a type or with choices keep theirs.
    """
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in set(action.choices.values()):
                refuse_empty_text(sub)
        elif (isinstance(action, (argparse._StoreAction, argparse._AppendAction, argparse._ExtendAction))
              and action.type is None and action.choices is None):
            action.type = text
    return parser
