"""Modal screens: the help with every key, and the summary at the end of the episode budget."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rich.table import Table
from rich.text import Text
from textual import on
from textual.app import ComposeResult
from textual.await_complete import AwaitComplete
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Button, Input, OptionList, Static

from tui_irl.app.footer import KeysFooter
from tui_irl.app.guide import CHOOSE_MODE, FAST_TIP, MODES
from tui_irl.app.summary import effort_lines, footnote, summary_table
from tui_irl.app.text import plain
from tui_irl.app.textual_private import GuardedCommandPalette

if TYPE_CHECKING:  # the metrics (numpy, the planner) are imported when a summary is made
    from tui_irl.analysis.metrics import SessionMetrics

if TYPE_CHECKING:  # to type checkers the mixin below is the screen it is mixed into; at run time a plain class
    from textual.screen import Screen as _ScreenMixin
else:
    _ScreenMixin = object

TRAIN_KEYS = (
    ("a, enter", "accept the proposal (your reward +size, or the one set with + or -)"),
    ("r", "reject the proposal (your reward −size, or the one set)"),
    ("+, -", "bonus or penalty: the next decision carries +size or −size"),
    ("[, ]", "a smaller or larger reward size (the status line's reward ±size)"),
    ("space", "start or stop auto-run with the session's teacher"),
    (".", "one decision by the teacher"),
    ("<, >", "slower or faster auto-run"),
    ("u", "undo the last step (Q-table, ε, robot, random state)"),
    ("h", "show or hide the value heat map and greedy arrows"),
    ("w", "open or close the pygame window (a, enter, r there too)"),
    ("s", "compare recorded sessions"),
    ("c", "the summary again (at the end, after escape closed it)"),
    ("v", "next view on a small terminal: Q-table or a chart"),
    ("ctrl+p", "the command palette: every command of the session"),
    ("?", "this help (escape closes it)"),
    ("q, ctrl+c", "quit; the log is closed cleanly"),
)


class DismissedOnce(_ScreenMixin):
    """A screen that is dismissed once.

    Keys typed ahead (two escapes, ``c`` twice) that reach it after it was dismissed do nothing,
    instead of running its result twice and popping the screen below it.
    """

    _dismissed = False

    def dismiss(self, result: object = None) -> AwaitComplete:
        if self._dismissed:
            return AwaitComplete.nothing()
        self._dismissed = True
        return super().dismiss(result)


class Dialog(DismissedOnce, ModalScreen):
    """The app's dialogs."""


class Palette(DismissedOnce, GuardedCommandPalette):
    """Textual's command palette (guarded as :class:`.GuardedCommandPalette` is), dismissed once.

    Two ``enter`` typed ahead both reach the palette's input while one command is listed;
    Textual's palette would select it twice, run it twice and pop the screen below it the second
    time (``ScreenStackError``).
    """

    @on(Input.Submitted)
    @on(Button.Pressed)
    @on(OptionList.OptionSelected)
    def _after_dismissal(self, event: Message) -> None:
        if self._dismissed:  # the palette's own handler (it runs after this one) is skipped
            event.prevent_default()
            event.stop()


class HelpScreen(Dialog):
    """Every key of the screen below it."""

    BINDINGS = [Binding("escape,question_mark,q", "close", "close")]

    def __init__(self, keys: tuple[tuple[str, str], ...] = ()) -> None:
        super().__init__()
        self.keys = keys or TRAIN_KEYS

    def compose(self) -> ComposeResult:
        table = Table(show_header=False, box=None, padding=(0, 2, 0, 0))
        table.add_column(style="bold", no_wrap=True)
        table.add_column()
        for key, what in self.keys:
            table.add_row(key, what)
        note = Text("On the grid: ━▶ solid yellow, a greedy proposal (the best-known move; a tie "
                    "between equal values is broken at random and said so); ┄▶ dotted magenta, "
                    "exploring (a random move). With h: each cell's value, blue above 0 and orange "
                    "below, and its best moves as arrows (several arrows: a tie).", style="dim")
        modes = Table(show_header=False, box=None, padding=(0, 2, 0, 0))
        modes.add_column(style="bold", no_wrap=True)
        modes.add_column()
        for name, what in MODES:
            modes.add_row(name, what)
        with VerticalScroll(id="help") as box:
            box.border_title = "tui-irl help (↓ scrolls, escape closes)"
            yield Static(Text("What accept and reject do depends on the feedback mode:", style="bold"))
            yield Static(modes)
            yield Static(Text(f"{CHOOSE_MODE} While training, the two lines under the proposal say what "
                              "they do now.\n"
                              f"{FAST_TIP}\n"))
            yield Static(Text("Keys", style="bold"))
            yield Static(table)
            yield Static(note)
        yield KeysFooter(compact=True)

    def action_close(self) -> None:
        self.dismiss(None)


class SummaryScreen(Dialog):
    """The Table 2 metrics when the episode budget is used up.

    Dismissed with ``continue``, ``quit``, or None (escape: back to the finished session).
    """

    BINDINGS = [
        Binding("c", "more", "continue"),
        Binding("q", "quit_app", "quit"),
        Binding("escape", "back", "back"),
    ]

    def __init__(self, metrics: SessionMetrics, title: str, more: int, log: str | None,
                 config=None) -> None:
        super().__init__()
        self.metrics = metrics
        self.title_text = title
        self.more = more
        self.log_path = log
        self.config = config

    def compose(self) -> ComposeResult:
        saved = f"log closed: {self.log_path}" if self.log_path else "no log was kept"
        end = Text.assemble(("c", "bold"), f" continue for {self.more} more episodes · ", ("q", "bold"), " quit")
        with VerticalScroll(id="summary") as box:
            box.border_title = self.title_text
            yield Static(end)
            yield Static(summary_table(self.metrics, self.config))
            yield Static(Text(effort_lines(self.metrics)))
            yield Static(Text(footnote(self.config), style="dim"))
            yield Static(plain(saved, "dim"))
        yield KeysFooter(compact=True)

    def action_more(self) -> None:
        self.dismiss("continue")

    def action_quit_app(self) -> None:
        self.dismiss("quit")

    def action_back(self) -> None:
        self.dismiss(None)
