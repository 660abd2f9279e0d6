"""A widget drawn line by line, that redraws only the lines whose content changed.

Every learning step changes a few characters of the grid and the Q-table. A widget that
re-renders as a whole makes Textual send all of its lines again — kilobytes of colour codes per
step over SSH. :class:`DiffLines` keeps each line as runs of ``(text, style)``; when it is given
new lines it marks only the changed columns of the changed lines for repainting (Textual's line
API), so a step sends a handful of short pieces of lines.
"""

from __future__ import annotations

from rich.cells import cell_len, set_cell_size
from rich.segment import Segment
from rich.style import Style
from textual.geometry import Region, Size
from textual.strip import Strip
from textual.widget import Widget

Run = tuple[str, Style]
Line = tuple[Run, ...]
Cell = tuple[str, Style | None, int]
"""A terminal cell of a line: ``(character, style, part)``; the style None pads a line past its end."""


def merge(runs: list[Run]) -> Line:
    """Join neighbouring runs of the same style (fewer colour codes on the wire)."""
    out: list[list] = []
    for text, style in runs:
        if not text:
            continue
        if out and out[-1][1] == style:
            out[-1][0] += text
        else:
            out.append([text, style])
    return tuple((t, s) for t, s in out)


def fit(text: str, room: int) -> str:
    """``text`` padded or cut to ``room`` terminal cells; a cut ends with "…"."""
    if cell_len(text) <= room:
        return set_cell_size(text, room)
    return set_cell_size(text, max(0, room - 1)) + "…"


def cells(line: Line) -> list[Cell]:
    """The terminal cells of ``line``: ``(character, style, part)``, two cells for a wide character.

    ``part`` is 0 for a character's first (or only) cell and 1 for the second cell of a wide one,
    so that two lines compare column by column as the terminal shows them.
    """
    out: list[Cell] = []
    for text, style in line:
        for c in text:
            width = cell_len(c)
            if width == 0:  # a combining mark joins the character before it
                if out:
                    prev = out[-1]
                    out[-1] = (prev[0] + c, prev[1], prev[2])
                continue
            out.append((c, style, 0))
            if width == 2:
                out.append((c, style, 1))
    return out


def line_width(line: Line) -> int:
    """The terminal cells ``line`` takes."""
    return sum(cell_len(text) for text, _ in line)


def changed_span(a: Line, b: Line) -> tuple[int, int]:
    """The terminal columns ``[start, end)`` in which two lines differ (text or style).

    The lines are compared column by column, each padded with blanks to the longer one: text
    that moved sideways differs wherever it moved, so no common tail of two lines of different
    lengths is taken for unchanged. A wide character that the span cuts is taken in whole.
    Returns ``(0, 0)`` when the lines look the same.
    """
    ca, cb = cells(a), cells(b)
    n = max(len(ca), len(cb))
    blank: Cell = (" ", None, 0)
    ca += [blank] * (n - len(ca))
    cb += [blank] * (n - len(cb))
    start = 0
    while start < n and ca[start] == cb[start]:
        start += 1
    if start == n:
        return 0, 0
    end = n
    while end > start and ca[end - 1] == cb[end - 1]:
        end -= 1
    if ca[start][2] == 1 or cb[start][2] == 1:
        start -= 1  # the span starts on the right half of a wide character
    if end < n and (ca[end][2] == 1 or cb[end][2] == 1):
        end += 1  # ... or ends on the left half of one
    return start, end


class DiffLines(Widget):
    """Lines set with :meth:`set_lines`; only changed lines are repainted."""

    DEFAULT_CSS = "DiffLines { height: auto; width: auto; }"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._lines: list[Line] = []
        self._strips: list[Strip | None] = []
        self._width = 0

    def set_lines(self, lines: list[Line]) -> None:
        """Show ``lines``; repaint the ones that differ from what is shown."""
        old = self._lines
        width = max((line_width(line) for line in lines), default=0)
        self._lines = lines
        # Only a change of shape re-lays the screen out; the width only ever grows, so that
        # lines of varying length do not make every step a layout.
        if len(old) != len(lines) or width > self._width:
            self._width = max(width, self._width)
            self._strips = [None] * len(lines)
            self.refresh(layout=True)
            return
        for y, (a, b) in enumerate(zip(old, lines, strict=True)):
            if a != b:
                self._strips[y] = None
                start, end = changed_span(a, b)
                if end > start:
                    self.refresh(Region(start, y, end - start, 1))

    def get_content_width(self, container: Size, viewport: Size) -> int:
        return self._width

    def get_content_height(self, container: Size, viewport: Size, width: int) -> int:
        return len(self._lines)

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        if y >= len(self._lines):
            return Strip.blank(width, self.rich_style)
        strip = self._strips[y]
        if strip is None or strip.cell_length != width:
            base = self.rich_style
            segments = [Segment(text, base + style) for text, style in self._lines[y]]
            strip = Strip(segments).adjust_cell_length(width, base)
            self._strips[y] = strip
        return strip
