"""The messages between the app and the window process: one JSON object per line.

To the window:

* ``{"type": "state", "title": str, "layout": {...}, "robot": [r, c], "action": a | null,
  "explored": bool, "values": [...] | null, "policy": [...] | null, "cell_size": px}`` — draw
  this (only the latest state matters);
* ``{"type": "key", "key": "a"}`` — behave as if the key were pressed (for scripts and tests);
* ``{"type": "save", "path": "x.png"}`` — save what the window shows as a PNG, then answer
  ``saved``.

From the window:

* ``{"type": "ready"}`` — the window is open;
* ``{"type": "decide", "decision": "accept" | "reject"}`` — the person pressed a decision key;
* ``{"type": "saved", "path": ...}``;
* ``{"type": "closed"}`` — the person closed the window;
* ``{"type": "error", "message": ...}`` — the window could not open or failed; it then exits.
"""

from __future__ import annotations

import json

from tui_irl.core.layout import Layout

DECISION_KEYS = {"a": "accept", "return": "accept", "enter": "accept", "r": "reject"}
"""The window's decision keys: the app's defaults."""


def encode(message: dict) -> bytes:
    """One message as a line."""
    return (json.dumps(message, separators=(",", ":")) + "\n").encode()


def state_message(layout: Layout, robot: tuple[int, int], action: int | None, explored: bool, *,
                  values=None, policy=None, title: str = "tui-irl", cell_size: int = 100) -> dict:
    """A ``state`` message."""
    return {
        "type": "state", "title": title, "layout": layout.to_dict(), "robot": list(robot),
        "action": action, "explored": bool(explored),
        "values": None if values is None else [float(v) for v in values],
        "policy": None if policy is None else [None if p is None else int(p) for p in policy],
        "cell_size": int(cell_size),
    }
