"""The line of every table, key and array element of a TOML document (tomllib gives no positions).

:func:`key_lines` maps each path — the keys from the top, with an array's elements (and the
tables of a ``[[name]]`` array) by their index from 0 — to the line it is written on::

    [study]                     ("study",) → 1
    name = "demo"               ("study", "name") → 2
    [[conditions]]              ("conditions",) and ("conditions", 0) → 3
    epsilon_decay = 0.0         ("conditions", 0, "epsilon_decay") → 4
    hazards = [                 ("conditions", 0, "hazards") → 5
      [1, 2],                   ("conditions", 0, "hazards", 0) → 6

Keys are compared by their exact name: a quoted key is decoded as TOML decodes it, and a dotted
key (``practice.episodes = 1``) or an inline table names its parts as a table would. The text
must be TOML that :mod:`tomllib` has read: the walk skips what it cannot place instead of
checking it again.
"""

from __future__ import annotations

import bisect
import re
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

Path = tuple[str | int, ...]
_BARE = re.compile(r"[A-Za-z0-9_-]+")
_SCALAR_END = re.compile(r"[,\]}\n#]")


class _Walk:
    def __init__(self, text: str) -> None:
        self.text = text
        self.pos = 0
        self.starts = [0] + [m.end() for m in re.finditer("\n", text)]
        self.lines: dict[Path, int] = {}

    def line(self) -> int:
        return bisect.bisect_right(self.starts, self.pos)

    def peek(self, n: int = 1) -> str:
        return self.text[self.pos:self.pos + n]

    def blank(self, *, newlines: bool) -> None:
        """Skip spaces and comments, and line breaks if ``newlines``."""
        while self.pos < len(self.text):
            ch = self.text[self.pos]
            if ch in " \t\r" or (newlines and ch == "\n"):
                self.pos += 1
            elif ch == "#":
                end = self.text.find("\n", self.pos)
                self.pos = len(self.text) if end < 0 else end
            else:
                return

    def _quoted(self, quote: str) -> str:
        """The raw text of a one-line string starting at ``pos`` (quotes included)."""
        start, i = self.pos, self.pos + 1
        while i < len(self.text) and self.text[i] != quote:
            i += 2 if quote == '"' and self.text[i] == "\\" else 1
        self.pos = i + 1
        return self.text[start:self.pos]

    def _multiline(self, quote: str) -> None:
        """Skip a ``\"\"\"`` or ``'''`` string (up to two quotes may touch the closing three)."""
        i = self.pos + 3
        while i < len(self.text) and not self.text.startswith(quote * 3, i):
            i += 2 if quote == '"' and self.text[i] == "\\" else 1
        i += 3
        for _ in range(2):
            if self.text[i:i + 1] == quote:
                i += 1
        self.pos = i

    def key(self) -> tuple[str, ...]:
        """A dotted key, each part by its exact name."""
        parts = []
        while True:
            self.blank(newlines=False)
            ch = self.peek()
            if ch in "\"'":
                raw = self._quoted(ch)
                parts.append(raw[1:-1] if ch == "'" else tomllib.loads(f"k = {raw}")["k"])
            else:
                m = _BARE.match(self.text, self.pos)
                if m is None:
                    return tuple(parts)
                parts.append(m.group())
                self.pos = m.end()
            self.blank(newlines=False)
            if self.peek() != ".":
                return tuple(parts)
            self.pos += 1

    def note(self, path: Path, *, prefixes: int = 0) -> None:
        """Record ``path`` at the current line (and the ``prefixes`` paths above it, if not yet)."""
        line = self.line()
        for cut in range(len(path) - prefixes, len(path)):
            self.lines.setdefault(path[:cut], line)
        self.lines.setdefault(path, line)

    def pair(self, table: Path) -> None:
        """``key = value`` inside ``table``."""
        parts = self.key()
        self.note(table + parts, prefixes=len(parts) - 1)
        self.blank(newlines=False)
        if self.peek() == "=":
            self.pos += 1
        self.blank(newlines=False)
        self.value(table + parts)

    def value(self, path: Path) -> None:
        ch = self.peek()
        if self.peek(3) in ('"""', "'''"):
            self._multiline(ch)
        elif ch in "\"'":
            self._quoted(ch)
        elif ch == "[":
            self.pos += 1
            index = 0
            while True:
                self.blank(newlines=True)
                if self.peek() in ("]", ""):
                    break
                self.note(path + (index,))
                self.value(path + (index,))
                self.blank(newlines=True)
                if self.peek() != ",":
                    break
                self.pos += 1
                index += 1
            self.pos += 1
        elif ch == "{":
            self.pos += 1
            while True:
                self.blank(newlines=True)
                if self.peek() in ("}", ""):
                    break
                self.pair(path)
                self.blank(newlines=True)
                if self.peek() != ",":
                    break
                self.pos += 1
            self.pos += 1
        else:
            m = _SCALAR_END.search(self.text, self.pos)
            self.pos = len(self.text) if m is None else m.start()

    def document(self) -> dict[Path, int]:
        arrays: dict[Path, int] = {}  # the tables of each [[name]] array so far
        table: Path = ()
        while True:
            self.blank(newlines=True)
            if self.pos >= len(self.text):
                return self.lines
            if self.peek() != "[":
                start = self.pos
                self.pair(table)
                if self.pos == start:  # not TOML tomllib read: step over what cannot be placed
                    self.pos += 1
                continue
            is_array = self.peek(2) == "[["
            self.pos += 2 if is_array else 1
            parts = self.key()
            resolved: Path = ()
            for n, part in enumerate(parts, start=1):
                resolved += (part,)
                if n == len(parts) and is_array:
                    self.note(resolved)
                    arrays[resolved] = arrays.get(resolved, 0) + 1
                    resolved += (arrays[resolved] - 1,)
                elif resolved in arrays:  # a table inside the latest table of an array
                    resolved += (arrays[resolved] - 1,)
            self.lines[resolved] = self.line()  # the header, even after a dotted key named the table
            self.blank(newlines=False)
            self.pos += 2 if is_array else 1
            table = resolved


def key_lines(text: str) -> dict[Path, int]:
    """The line (from 1) of every table, key and array element of the TOML ``text``."""
    return _Walk(text).document()


def line_of(lines: dict[Path, int], path: Path) -> int:
    """The line of ``path``, or of the nearest table above it that is written down (else 1)."""
    for cut in range(len(path), 0, -1):
        if path[:cut] in lines:
            return lines[path[:cut]]
    return 1


__all__ = ["key_lines", "line_of"]
