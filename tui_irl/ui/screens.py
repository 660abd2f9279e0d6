"""Modal screens: the help with every key, and the summary at the end of the episode budget."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual import on
from textual.app import ComposeResult
from textual.await_complete import AwaitComplete
from textual.binding import Binding
from textual.command import CommandPalette
from textual.containers import Vertical
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Button, Footer, Input, OptionList, Static

from tui_irl.analysis.metrics import SessionMetrics
from tui_irl.term import metric_rows
from tui_irl.ui.text import plain

TRAIN_KEYS = (
    ("a, enter", "accept the proposal (human reward +h, or the one set)"),
    ("r", "reject the proposal (human reward −h, or the one set)"),
    ("+, -", "set +h or −h for the next decision (again: clear it)"),
    ("[, ]", "a smaller or larger reward size h"),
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


class DismissedOnce:
    """A screen that is dismissed once.

    Keys typed ahead (two escapes, ``c`` twice) that reach it after it was dismissed do nothing,
    instead of running its result twice and popping the screen below it.
    """

    _dismissed = False

    def dismiss(self, result=None) -> AwaitComplete:
        if self._dismissed:
            return AwaitComplete.nothing()
        self._dismissed = True
        return super().dismiss(result)


class Dialog(DismissedOnce, ModalScreen):
    """The app's dialogs."""


class Palette(DismissedOnce, CommandPalette):
    """Textual's command palette, dismissed once.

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

    BINDINGS = [Binding("escape,question_mark,q", "dismiss", "close")]

    def __init__(self, keys: tuple[tuple[str, str], ...] = ()) -> None:
        super().__init__()
        self.keys = keys or TRAIN_KEYS

    def compose(self) -> ComposeResult:
        table = Table(show_header=False, box=None, padding=(0, 2, 0, 0))
        table.add_column(style="bold", no_wrap=True)
        table.add_column()
        for key, what in self.keys:
            table.add_row(key, what)
        note = Text.from_markup("[dim]On the grid: ━▶ solid yellow, a greedy proposal; "
                                "┄▶ dotted magenta, exploring.[/dim]")
        with Vertical(id="help") as box:
            box.border_title = "tui-irl keys"
            yield Static(table)
            yield Static(note)
        yield Footer(compact=True)

    def action_dismiss(self) -> None:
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

    def __init__(self, metrics: SessionMetrics, title: str, more: int, log: str | None) -> None:
        super().__init__()
        self.metrics = metrics
        self.title_text = title
        self.more = more
        self.log_path = log

    def compose(self) -> ComposeResult:
        table = Table(show_header=False, box=None, padding=(0, 2, 0, 0), expand=True)
        table.add_column("Metric", ratio=1)
        table.add_column("Value", justify="right", no_wrap=True)
        for i, (label, value) in enumerate(metric_rows(self.metrics)):
            table.add_row(label, value, style="bold" if i < 4 else None)
        saved = f"log closed: {self.log_path}" if self.log_path else "no log was kept"
        with Vertical(id="summary") as box:
            box.border_title = self.title_text
            yield Static(table)
            yield Static(Text.assemble(
                plain(saved, "dim"),
                Text.from_markup(f"\n[bold]c[/] continue for {self.more} more episodes · [bold]q[/] quit"),
            ))
        yield Footer(compact=True)

    def action_more(self) -> None:
        self.dismiss("continue")

    def action_quit_app(self) -> None:
        self.dismiss("quit")

    def action_back(self) -> None:
        self.dismiss(None)
