"""The app served to a web browser (textual-serve): the driver, its glyphs and a lost connection.

textual-serve runs the app once per browser connection with Textual's web driver (it sets
``TEXTUAL_DRIVER``); the app then has no terminal, so :func:`served` is how the command line knows
to start it all the same. The browser draws the screen with xterm.js in the page's monospace
font (Debian's: DejaVu Sans Mono), which lacks a few glyphs a terminal font has: the served
driver swaps each for one of the same width that the font has (:data:`GLYPHS`), at the one place
every character passes on its way out, so no screen needs to know. Box drawing and block
elements stay: xterm.js draws them itself.

A closed tab or a dropped connection reaches the app as textual-serve's ``quit``; a server that is
gone (killed) as the end of its input or a write to its output that fails. Either way the app
ends and the sessions close their logs with the reason ``disconnected`` — also when it comes
during start-up, before the first screen is up (:meth:`ServedDriver._leave`).
"""

from __future__ import annotations

import os
from typing import Protocol, runtime_checkable

from textual import events, messages
from textual.drivers.web_driver import WebDriver

from tui_irl.app.textual_private import driver_app, send_packets_through
from tui_irl.web.messages import served, terminal_size

SETTLE_SECONDS = 0.05
"""How often an app whose browser left during start-up looks again whether its screen is up."""


@runtime_checkable
class EndsForAReason(Protocol):
    """An app that closes its sessions with the reason it holds (:class:`~tui_irl.app.app.IRLApp`)."""

    end_reason: str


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

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        send_packets_through(self, self._write_out)
        self._gone = False
        """Whether the server has gone (the end of the input, or a write that failed)."""

    def start_application_mode(self) -> None:
        super().start_application_mode()
        # Textual's web driver starts the app blurred (its page may not hold the keyboard yet), and
        # a blurred app's footer shows no keys: they came with the first key pressed. The served
        # page gives the terminal the keyboard at once, so the app starts focused (after the
        # driver's blur: messages are handled in order); a later blur from the page still counts.
        app = driver_app(self)
        app.call_later(app.post_message, events.AppFocus())

    def _write_out(self, data: bytes) -> int:
        """Write a packet to the server whole; once the server is gone, drop it."""
        if not self._gone:
            view = memoryview(data)
            try:
                while view:
                    view = view[os.write(self.fileno, view):]
            except OSError:  # EPIPE: nothing reads the app's output any more
                self._gone = True
                self._disconnected()
        return len(data)

    def write(self, data: str) -> None:
        super().write(in_browser(data))

    def on_meta(self, packet_type: str, payload: dict[str, object]) -> None:
        if packet_type == "quit":  # textual-serve: the browser's connection is closed
            self._disconnected()
            return
        if packet_type == "resize" and terminal_size(payload.get("width"), payload.get("height")) is None:
            return  # a size no browser sends (a malformed or hostile packet): ignored
        super().on_meta(packet_type, payload)

    def run_input_thread(self) -> None:
        super().run_input_thread()
        if not self.exit_event.is_set():  # the input ended, not the app: the server is gone
            self._gone = True
            self._disconnected()

    def _disconnected(self) -> None:
        """The browser or the server has gone (from any thread): the app ends in its own thread."""
        driver_app(self).call_later(self._leave)

    def _leave(self) -> None:
        app = driver_app(self)
        if isinstance(app, EndsForAReason):  # the app's sessions close as disconnected
            app.end_reason = "disconnected"
        screen = app.screen_stack[-1] if app.screen_stack else None
        if screen is not None and not screen.is_mounted:
            # The browser left while this screen was being set up (at start-up): taken down
            # half-built, the rest of its set-up would fail on widgets already gone. The app
            # ends once it is up.
            app.set_timer(SETTLE_SECONDS, self._leave)
            return
        app.post_message(messages.ExitApp())


def served_driver() -> type[WebDriver] | None:
    """The driver class the app uses: :class:`ServedDriver` when served, else Textual's choice."""
    return ServedDriver if served() else None
