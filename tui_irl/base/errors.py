"""Errors a user can cause and fix.

Every front end turns a :class:`UserError` into one line on stderr and exit status 2; anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the person or script using tui-irl: options, layouts, files, folders."""


class LogFormatError(UserError):
    """A session log that cannot be read; the message names ``file:line`` and what is wrong."""
