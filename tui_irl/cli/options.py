"""Argument types and parser rules shared by every subcommand.

One rule for every option: a number is checked against its bounds in :mod:`tui_irl.base.limits`
(the same bounds a session's configuration is checked against) and written with the digits
0-9, a text value may not be empty, a path may not be longer than the system takes, and an
address must be one the system can look up. An error is one line, naming the option, and exit
status 2.

Negative numbers are values, not options: ``--hazard-reward -1e3`` and ``--step-reward
-1E-2`` work as ``--hazard-reward=-1e3`` does (plain argparse reads only ``-1`` and ``-0.5``
as numbers).

This module holds every private name of argparse that tui-irl uses (:data:`PRIVATE_NAMES`, guarded
by ``tests/test_private_names.py``): argparse lists a parser's options only in ``_actions``, and
reads negative numbers by ``_negative_number_matcher``.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from typing import NoReturn, TypeVar

from tui_irl.base import limits
from tui_irl.base.files import path_too_long, shortened
from tui_irl.base.textsafe import shown
from tui_irl.session import config

PRIVATE_NAMES = (
    "argparse.ArgumentParser._actions",
    "argparse.ArgumentParser._negative_number_matcher",
    "argparse.ArgumentParser._print_message",
    "argparse._SubParsersAction",
    "argparse._StoreAction",
    "argparse._AppendAction",
    "argparse._ExtendAction",
)
"""Each private name of argparse used here."""

NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf$|infinity$|nan$)", re.IGNORECASE)
"""What a negative number looks like on the command line: no option of tui-irl starts so."""


def bounds() -> dict[str, limits.Whole | limits.Number]:
    """The bounds of every number an option takes: the configuration's fields, then the other options'."""
    return {**config.bounds(), **limits.OPTION_BOUNDS}


def number(name: str) -> Callable[[str], int | float]:
    """An argparse ``type`` for the number ``name`` of :func:`bounds`."""
    bound = bounds()[name]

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


def path(value: str) -> str:
    """An argparse ``type`` for a file or folder: not empty, and not too long for the system.

    Python would end in ``OSError: File name too long`` at the first look at such a path.
    """
    problem = path_too_long(text(value))
    if problem:
        raise argparse.ArgumentTypeError(f"{shortened(value)!r}: {problem}")
    return value


MAX_HOST = 253
"""The longest host name (DNS); an address is shorter still."""


def host(value: str) -> str:
    """An argparse ``type`` for an address to listen on: a name or number the system can look up.

    A label over 63 characters, an empty one (``a..b``) or a character no host name can hold would
    otherwise end the server's start in ``UnicodeError`` (the IDNA codec of the name lookup).
    """
    text(value)
    if len(value) > MAX_HOST:
        raise argparse.ArgumentTypeError(f"{shortened(value)!r} is {len(value):,} characters long, more than "
                                         f"the {MAX_HOST} a host name may have")
    try:
        value.encode("idna")
    except UnicodeError:
        raise argparse.ArgumentTypeError(f"{shortened(value)!r} is not an address or a host name (each part "
                                         "between dots 1 to 63 letters, digits or -)") from None
    return value


PATH_OPTIONS = frozenset({"layout", "sessions_dir", "studies_dir", "log", "logs", "output", "figures", "snapshot",
                          "folder", "protocol", "episodes_csv"})
"""The options and arguments (by ``dest``) that name a file or a folder: they take :func:`path`."""
TEXT_TYPES: dict[str, Callable[[str], str]] = {**dict.fromkeys(PATH_OPTIONS, path), "host": host}
"""The type of a text option by its ``dest``; every other text option takes :func:`text`."""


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

    def error(self, message: str) -> NoReturn:  # noqa: D102

        self.exit(2, f"{self.prog}: error: {shown(message)} (see {self.prog} --help)\n")


def parser_actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """Every option and argument of ``parser`` (its subcommands as one action), in the order added."""
    return list(parser._actions)


ParserT = TypeVar("ParserT", bound=argparse.ArgumentParser)


def check_text_options(parser: ParserT) -> ParserT:
    """Give every text option and argument of ``parser`` and its subcommands its type.

    :func:`path` for a file or folder (:data:`PATH_OPTIONS`), :func:`host` for ``--host``,
    :func:`text` for the rest: so no empty value (``-o ''``, ``--goal ''``), no 10 KB path and no
    address the system cannot look up passes unnoticed, options added later included. Options
    with a type or with choices keep theirs.
    """
    for action in parser_actions(parser):
        if isinstance(action, argparse._SubParsersAction):
            for sub in set(action.choices.values()):
                check_text_options(sub)
        elif (isinstance(action, (argparse._StoreAction, argparse._AppendAction, argparse._ExtendAction))
              and action.type is None and action.choices is None):
            action.type = TEXT_TYPES.get(action.dest, text)
    return parser
