"""The footer of the app's screens: Textual's, rebuilt once for a burst of binding changes."""

from __future__ import annotations

from textual.screen import Screen
from textual.widgets import Footer


class KeysFooter(Footer):
    """Textual's :class:`~textual.widgets.Footer`, rebuilt at most once per refresh.

    Textual's footer schedules a full rebuild (every key widget removed and mounted again) each
    time the screen's bindings change. A screen being laid out changes them several times
    before its first paint (mount, the terminal's size, the keys that size allows); the
    rebuilds after the first scheduled one would each draw the same keys again. Here a rebuild
    that is already scheduled is not scheduled twice: it composes the keys as they are when it
    runs, so the footer shows the same thing, built once.
    """

    _rebuild_pending = False

    def bindings_changed(self, screen: Screen) -> None:
        self._bindings_ready = True
        if not screen.app.app_focus:
            return
        if self.is_attached and screen is self.screen and not self._rebuild_pending:
            self._rebuild_pending = True
            self.call_after_refresh(self._rebuild)

    async def _rebuild(self) -> None:
        self._rebuild_pending = False
        await self.recompose()
