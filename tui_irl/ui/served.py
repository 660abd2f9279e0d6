"""The app served to a web browser (textual-serve): the driver, its glyphs and a lost connection.

textual-serve runs the app once per browser connection with Textual's web driver (it sets
``TEXTUAL_DRIVER``); the app then has no terminal, so :func:`served` is how the command line knows
to start it all the same. The browser draws the screen with xterm.js in the page's monospace
font (Debian's: DejaVu Sans Mono), which lacks a few glyphs a terminal font has: the served
driver swaps each for one of the same width that the font has (:data:`GLYPHS`), at the one place
every character passes on its way out, so no screen needs to know. Box drawing and block
elements stay: xterm.js draws them itself.

A closed tab or a dropped connection reaches the app as textual-serve's ``quit``, or as the end
of its input when the server itself is gone; either way the sessions close their logs with the
reason ``disconnected``.
"""

from __future__ import annotations

import os

from textual import messages
from textual.drivers.web_driver import WebDriver

WEB_DRIVER_MODULE = "textual.drivers.web_driver"
"""The module ``TEXTUAL_DRIVER`` names when textual-serve (or textual-web) runs the app."""


def served() -> bool:
    """Whether the app runs under textual-serve (or textual-web) rather than in a terminal."""
    return os.environ.get("TEXTUAL_DRIVER", "").partition(":")[0] == WEB_DRIVER_MODULE


def _braille_as_quadrants() -> dict[int, str]:
    """Every braille pattern (2×4 dots, plotext's charts) as the quadrant block (2×2) it covers."""
    # Dots 1,2 / 4,5 fill the upper quadrants, dots 3,7 / 6,8 the lower ones.
    quadrants = {0b0000: " ", 0b1000: "▘", 0b0100: "▝", 0b0010: "▖", 0b0001: "▗", 0b1100: "▀",
                 0b0011: "▄", 0b1010: "▌", 0b0101: "▐", 0b1001: "▚", 0b0110: "▞", 0b1110: "▛",
                 0b1101: "▜", 0b1011: "▙", 0b0111: "▟", 0b1111: "█"}
    table = {}
    for bits in range(256):
        key = ((bits & 0x03 != 0) << 3 | (bits & 0x18 != 0) << 2 | (bits & 0x44 != 0) << 1
               | (bits & 0xA0 != 0))
        table[0x2800 + bits] = quadrants[key]
    return table


GLYPHS: dict[int, str] = {
    ord("⏸"): "‖",  # pause (auto-run, playback)
    ord("🔎"): "> ",  # the command palette's search icon (two cells wide)
    ord("⭘"): "o",  # Textual's header icon
    **_braille_as_quadrants(),
}
"""Each glyph the app can show that the browser's monospace font lacks, and the one (or two, for
a wide glyph) of the same width it shows instead."""


def in_browser(text: str) -> str:
    """``text`` as the served app sends it: every glyph of :data:`GLYPHS` replaced."""
    return text if text.isascii() else text.translate(GLYPHS)


class ServedDriver(WebDriver):
    """Textual's web driver with the browser's glyphs and a lost connection handled."""

    def write(self, data: str) -> None:
        super().write(in_browser(data))

    def on_meta(self, packet_type: str, payload: dict[str, object]) -> None:
        if packet_type == "quit":  # textual-serve: the browser's connection is closed
            self._disconnected()
            return
        super().on_meta(packet_type, payload)

    def run_input_thread(self) -> None:
        super().run_input_thread()
        if not self.exit_event.is_set():  # the input ended, not the app: the server is gone
            self._disconnected()

    def _disconnected(self) -> None:
        self._app.end_reason = "disconnected"
        self._app.post_message(messages.ExitApp())


def served_driver() -> type[WebDriver] | None:
    """The driver class the app uses: :class:`ServedDriver` when served, else Textual's choice."""
    return ServedDriver if served() else None
