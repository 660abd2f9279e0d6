"""A model terminal for Pilot tests: what the app's updates would leave on a real screen.

Under Pilot the app writes nothing; :func:`record` catches every update it would send to the
terminal (full or partial) and feeds its bytes to a pyte terminal emulator, so a test can
compare the picture the incremental updates leave with a full repaint of the same screen.
"""

from __future__ import annotations

import pyte
from rich.console import Console
from textual._compositor import CompositorUpdate


class Terminal:
    """A pyte screen fed with the bytes of the app's updates."""

    def __init__(self, width: int, height: int) -> None:
        self.console = Console(width=width, height=height, force_terminal=True, color_system="truecolor",
                               legacy_windows=False)
        self.screen = pyte.Screen(width, height)
        self.stream = pyte.Stream(self.screen)
        self.updates = 0

    def feed(self, update) -> None:
        self.stream.feed(update.render_segments(self.console))
        self.updates += 1

    def picture(self) -> list[tuple]:
        """Every cell: character and attributes, row by row."""
        s = self.screen
        return [tuple((c.data, c.fg, c.bg, c.bold, c.italics, c.underscore, c.reverse)
                      for c in (s.buffer[y][x] for x in range(s.columns))) for y in range(s.lines)]

    def text(self) -> str:
        return "\n".join(self.screen.display)


def record(app) -> Terminal:
    """Feed every update ``app`` sends from now on to a new model terminal of its size."""
    term = Terminal(app.size.width, app.size.height)
    app._display = lambda screen, update: (term.feed(update) if isinstance(update, CompositorUpdate)
                                           else None)
    return term


def full_picture(app) -> list[tuple]:
    """The picture a full repaint of the app's screen (with the screens below it) gives."""
    term = Terminal(app.size.width, app.size.height)
    term.feed(app.screen._compositor.render_update(full=True, screen_stack=app._background_screens))
    return term.picture()


async def repainted_picture(app, pilot) -> list[tuple]:
    """The picture after a forced full repaint: the terminal resized away and back."""
    width, height = app.size
    await pilot.resize_terminal(width - 7, height - 3)
    await pilot.pause(0.3)
    await pilot.resize_terminal(width, height)
    await pilot.pause(0.5)
    await app.workers.wait_for_complete()
    await pilot.pause(0.3)
    return full_picture(app)
