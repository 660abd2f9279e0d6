r"""A string from outside — a log, a layout, a file name — made safe to show in a terminal.

Control characters would reach the terminal as commands (``ESC [2J`` clears the screen,
``ESC ]0;…BEL`` sets its title), so :func:`shown` writes each as a visible escape: ``\x1b``,
``\n``, ``\u202e``. Markup is a separate matter of the library that draws: rich and Textual
read ``[red]`` as a style, so their callers pass the result as plain text (``rich.text.Text``,
``Content``), never as markup. Standard library only, for every layer.
"""

from __future__ import annotations

import re

_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
_UNSAFE = re.compile(
    "[\x00-\x1f\x7f-\x9f\u061c\u200b-\u200f\u2028-\u202e\u2060-\u2069\ufeff\ufff9-\ufffb"
    "\U000e0000-\U000e007f\ud800-\udfff]"
)
"""C0 and C1 controls, DEL, and the invisible format characters that reorder or hide text
(bidirectional overrides and isolates, zero-width characters, line separators, tags), and the
lone surrogates a file name that is not UTF-8 decodes to."""


def _escape(match: re.Match[str]) -> str:
    ch = match.group()
    if ch in _NAMED:
        return _NAMED[ch]
    code = ord(ch)
    if 0xDC80 <= code <= 0xDCFF:  # a byte that was not UTF-8 (surrogateescape): show the byte
        return f"\\x{code - 0xDC00:02x}"
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


def shown(value: object) -> str:
    r"""``value`` as text with every control or invisible format character escaped.

    Printable text, ``[`` and ``\`` included, is left as it is: ``shown("[red]y.jsonl")`` is
    ``"[red]y.jsonl"`` and ``shown("\x1b[2J")`` is ``"\\x1b[2J"``.
    """
    text = value if isinstance(value, str) else str(value)
    return _UNSAFE.sub(_escape, text)


def shown_lines(text: str) -> str:
    """:func:`shown` for each line of ``text``: the line breaks stay, every other control goes."""
    return "\n".join(shown(line) for line in text.split("\n"))


def shown_json(document: str) -> str:
    r"""A JSON document (``json.dumps`` output) with :func:`shown`'s characters as JSON escapes.

    ``json.dumps`` escapes the C0 controls itself but, with ``ensure_ascii=False``, writes DEL,
    the C1 controls and the format characters as they are; here each becomes ``\u007f``,
    ``\u202e``, … (a pair of surrogate escapes beyond U+FFFF), so the document reads back to the
    same data and holds nothing a terminal acts on. Its own line breaks stay.
    """

    def escape(match: re.Match[str]) -> str:
        units = match.group().encode("utf-16-be", "surrogatepass")
        return "".join(f"\\u{int.from_bytes(units[i:i + 2], 'big'):04x}" for i in range(0, len(units), 2))

    return _UNSAFE.sub(lambda m: m.group() if m.group() == "\n" else escape(m), document)
