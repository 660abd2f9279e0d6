"""What the web server shows besides a session: its HTML pages, and what a visitor gets.

The pages are the files in ``tui_irl/web/pages``; :func:`page` fills in their ``$names``.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from string import Template
from typing import Protocol

PAGES = Path(__file__).resolve().parent / "pages"
ID_PARAM = "participant"
"""The parameter of the address that holds the participant id, unless ``--id-param`` names another."""


class Watch(Protocol):
    """What the server's console says about one session while it runs (``study serve``'s events)."""

    def poll(self) -> list[str]:
        """The lines to print for what happened since the last call (the first: on start)."""

    def end(self) -> list[str]:
        """The lines to print once the session's process has ended."""


@dataclass(frozen=True)
class Visit:
    """What a visitor of the server gets: a session (its command line), or a page instead."""

    argv: list[str] | None = None
    page: tuple[int, str] | None = None
    """The HTTP status and the HTML of the page."""
    kind: str = "message"
    """What the page is, for the session page's script (``finished``: the participant is done)."""
    watch: Watch | None = None
    """What the console says while the session runs, if anything."""


def page(name: str, **values) -> str:
    """One of the pages in ``tui_irl/web/pages`` with its ``$names`` filled in (values are escaped)."""
    text = (PAGES / name).read_text(encoding="utf-8")
    return Template(text).substitute({k: html.escape(str(v)) for k, v in values.items()})
