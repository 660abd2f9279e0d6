r"""Strings from a log, a layout or a file name, made safe to show on the app's screens.

Such a string is data, never instructions to the terminal or to Rich/Textual: a control
character (an escape sequence that would clear the screen or set the terminal's title, a bell,
a newline) is shown as its escape (``\x1b``, ``\x07``, ``\n``), and markup such as ``[red]``
is shown as the characters it is made of. The rule is :func:`tui_irl.base.textsafe.shown`, the same
one every printed output follows; this module gives the screens its two forms.
"""

from __future__ import annotations

from rich.text import Text

from tui_irl.base.textsafe import shown as printable

__all__ = ["plain", "printable"]


def plain(text: object, style: str = "") -> Text:
    """``text`` as a Rich Text that no markup is read from, control characters escaped."""
    return Text(printable(text), style=style)
