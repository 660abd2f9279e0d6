"""What a browser may say to a served app, checked: its websocket messages and its terminal size.

textual-serve's page sends a handful of JSON messages; anything else (not JSON, not a list, a
payload of the wrong kind, a terminal size out of bounds) comes from no browser, and the server
drops it. The app's driver checks a size the same way (:mod:`tui_irl.app.served`). Free of
Textual and aiohttp, so that the server does not load Textual and the app not aiohttp.
"""

from __future__ import annotations

import json
import os
from typing import Literal, TypeAlias

WEB_DRIVER_MODULE = "textual.drivers.web_driver"
"""The module ``TEXTUAL_DRIVER`` names when textual-serve (or textual-web) runs the app."""


def served() -> bool:
    """Whether the app runs under textual-serve (or textual-web) rather than in a terminal."""
    return os.environ.get("TEXTUAL_DRIVER", "").partition(":")[0] == WEB_DRIVER_MODULE


MAX_CELLS = 1000
"""The largest terminal width or height a browser may ask for (a 4K screen at a small font has
about 600 columns); a larger one, or one below 1, is ignored."""


def _cells(value: object) -> int | None:
    """``value`` if it is a whole number (not a bool) from 1 to :data:`MAX_CELLS`, else None."""
    return value if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_CELLS else None


def terminal_size(width: object, height: object) -> tuple[int, int] | None:
    """``(width, height)`` if both are whole numbers from 1 to :data:`MAX_CELLS`, else None."""
    w, h = _cells(width), _cells(height)
    return None if w is None or h is None else (w, h)


BrowserMessage: TypeAlias = (
    tuple[Literal["stdin", "ping"], str] | tuple[Literal["resize"], tuple[int, int]]
    | tuple[Literal["blur", "focus"], None]
)
"""A browser's message as :func:`browser_message` gives it: ``(kind, payload)``."""


def browser_message(text: str) -> BrowserMessage | None:
    """A browser's websocket message as ``(kind, payload)``; None unless it is one the page sends.

    The page sends ``["stdin", text]``, ``["resize", {"width": W, "height": H}]``,
    ``["ping", text]``, ``["blur"]`` and ``["focus"]``.
    """
    try:
        message = json.loads(text)
    except (ValueError, RecursionError):  # not JSON, or nested past Python's recursion limit
        return None
    if not isinstance(message, list) or not message or not isinstance(message[0], str):
        return None
    kind, payload = message[0], message[1] if len(message) > 1 else None
    if kind == "stdin" and isinstance(payload, str):
        return "stdin", payload
    if kind == "ping" and isinstance(payload, str):
        return "ping", payload
    if kind == "resize" and isinstance(payload, dict):
        size = terminal_size(payload.get("width"), payload.get("height"))
        return None if size is None else ("resize", size)
    if kind == "blur":
        return "blur", None
    if kind == "focus":
        return "focus", None
    return None
