"""The footer of the app's screens: Textual's, rebuilt only when its keys change."""

from __future__ import annotations

from textual.screen import Screen
from textual.widgets import Footer


class KeysFooter(Footer):
    """Textual's :class:`~textual.widgets.Footer`, rebuilt only when the keys it shows change.

    Textual's footer schedules a full rebuild (every key widget removed and mounted again) each
    time the screen's bindings change. A screen being laid out changes them several times
    before its first paint (mount, the terminal's size, the keys that size allows), mostly
    back to what the footer shows already. Here a rebuild that is already scheduled is not
    scheduled twice, it runs right after the message that asked for it (not at the next
    refresh, which a screen that was just pushed may not have yet), and it recomposes the keys
    only if what they are made from (each shown binding, whether it is enabled, the palette's
    key) differs from the last rebuild.
    """

    _rebuild_pending = False
    _composed: tuple | None = None

    def bindings_changed(self, screen: Screen) -> None:
        self._bindings_ready = True
        if not screen.app.app_focus:
            return
        if self.is_attached and screen is self.screen and not self._rebuild_pending:
            self._rebuild_pending = True
            self.call_later(self._rebuild)

    def _keys_shown(self) -> tuple:
        """Everything the footer's keys are composed from, to compare with the last rebuild."""
        return (self.show_command_palette, self.compact, tuple(
            (key, binding.action, binding.description, binding.show, binding.key_display, binding.group,
             enabled, tooltip)
            for key, (_, binding, enabled, tooltip) in self.screen.active_bindings.items()))

    async def _rebuild(self) -> None:
        self._rebuild_pending = False
        shown = self._keys_shown()
        if shown == self._composed:  # the bindings changed back, or only in what is not shown
            return
        self._composed = shown
        await self.recompose()
