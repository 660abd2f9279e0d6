r"""Strings from a log, a layout or a file name, made safe to show.

Such a string is data, never instructions to the terminal or to Rich/Textual: a control
character (an escape sequence that would clear the screen or set the terminal's title, a bell,
a newline) is shown as its escape (``\x1b``, ``\x07``, ``\n``), and markup such as ``[red]``
is shown as the characters it is made of.
"""

from __future__ import annotations

from rich.text import Text


def printable(text: object) -> str:
    """``text`` with every non-printable character replaced by its visible escape."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in s)


def plain(text: object, style: str = "") -> Text:
    """``text`` as a Rich Text that no markup is read from, control characters escaped."""
    return Text(printable(text), style=style)
