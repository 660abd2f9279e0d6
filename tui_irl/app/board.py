"""The board every session screen shares: grid, proposal, Q-table, charts, status, footer.

:class:`BoardScreen` lays the board out for the terminal's size, cycles the views of a small
terminal, toggles the heat map and redraws the charts at a sensible rate; the training and the
replay screens give it their state (attributes down) and add their own keys.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from textual import events
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.reactive import reactive
from textual.screen import Screen
from textual.widgets import Footer

from tui_irl.app.charts import MeanQChart, RewardChart, StepsChart
from tui_irl.app.footer import KeysFooter
from tui_irl.app.grid import GridState, GridView, cell_size, greedy_sets, wanted_size
from tui_irl.app.guide import heat_key, legend
from tui_irl.app.lines import DiffLines
from tui_irl.app.numbers import scale_for
from tui_irl.app.panels import DIM, ProposalPanel, ProposalState, QTable, StatusBar, StatusState, TableState
from tui_irl.core.layout import Layout
from tui_irl.session.loop import Proposal
from tui_irl.window.protocol import state_message

if TYPE_CHECKING:  # the app's module makes the screens (tui_irl.app.app.make_app): no import at run time
    from textual import getters

    from tui_irl.app.app import IRLApp

CHART_SECONDS = 0.25
"""Charts redraw at most this often (and only when an episode has ended)..."""
CHART_SECONDS_RUNNING = 1.0
"""... and at most this often while the session runs by itself, when episodes end many times a
second."""
WIDE = (110, 32)
"""From this width and height on, the Q-table and all three charts are shown side by side."""
VIEWS = ("table", "steps", "reward", "meanq")
FIXED_LINES = 4
"""Lines below the board on every screen: the guide, the status line (two) and the footer."""
PROPOSAL_LINES = 6


BOARD_BINDINGS = [
    Binding("w", "window", "window", show=False),
    Binding("h", "heat", "heat", show=False),
    Binding("v", "view", "view"),
    Binding("question_mark", "help", "help", key_display="?"),
]
"""The keys every board screen has; a subclass lists them after its own (the footer's order)."""


class Pace:
    """How many things a frame should do to keep up a rate.

    Credit is earned with time and spent in whole units; at most one unit is carried over, so a
    stalled frame does not cause a burst.
    """

    def __init__(self) -> None:
        self._credit = 0.0
        self._last = 0.0

    def start(self) -> None:
        self._credit = 0.0
        self._last = time.perf_counter()

    def due(self, per_second: float) -> int:
        """The whole units due since the last call, at ``per_second``."""
        now = time.perf_counter()
        self._credit += (now - self._last) * per_second
        self._last = now
        count = int(self._credit)
        if count:
            self._credit = min(self._credit - count, 1.0)
        return count


class BoardScreen(Screen):
    """A screen showing one session's state; subclasses say what the state is."""

    if TYPE_CHECKING:  # Textual's typed ``app``: the app a board runs in
        app = getters.app(IRLApp)

    heat: reactive[bool] = reactive(False)
    view: reactive[str] = reactive("table")

    def __init__(self) -> None:
        super().__init__()
        self._charts_dirty = True
        self._board_mounted = False
        self._chart_episodes = -1
        self._chart_table: tuple | None = None
        self._charts_drawn = 0.0
        self._keys: tuple | None = None

    # --- what a subclass provides ---------------------------------------------------------------
    @property
    def moving(self) -> bool:
        """True while the session moves by itself (auto-run, playback): charts redraw less often."""
        return False

    EXTRA_LINES = 0
    """Lines :meth:`compose_extra` takes."""

    def compose_extra(self) -> ComposeResult:
        """Widgets between the board and the status line (the replay's timeline)."""
        yield from ()

    def chart_data(self) -> tuple:
        """``(steps, rewards, running mean, mean Q)`` for the charts, as of now."""
        raise NotImplementedError

    def episodes_done(self) -> int:
        """Finished episodes (the charts redraw when this changes)."""
        raise NotImplementedError

    def key_state(self) -> tuple:
        """What decides which keys apply (the footer is rebuilt only when it changes)."""
        return (self.has_class("-narrow"),)

    def commands(self) -> list[tuple[str, str, str, tuple]]:
        """Command palette entries: title, help, action name, arguments."""
        return [
            ("Toggle the heat map", "V(s) as colours and the greedy policy as arrows", "heat", ()),
            ("Open or close the pygame window", "The study's view of the grid, with its own keys", "window", ()),
            ("Next view", "Q-table, steps, reward, mean Q (small terminals)", "view", ()),
            ("Show the keys", "Every key of this screen", "help", ()),
        ]

    # --- layout -----------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        # The classes that the terminal's size and the view give are set before the widgets
        # below are styled: set after they are, each would style the whole screen again.
        self._size_classes(self.app.size.width, self.app.size.height)
        with Horizontal(id="main"):
            with Vertical(id="left"):
                yield GridView(id="grid")
                yield ProposalPanel(id="proposal")
            with VerticalScroll(id="middle"):
                yield QTable(id="qtable")
            with Vertical(id="right"):
                yield StepsChart(id="steps", classes="chart")
                yield RewardChart(id="reward", classes="chart")
                yield MeanQChart(id="meanq", classes="chart")
        yield from self.compose_extra()
        yield DiffLines(id="guide")
        yield StatusBar(id="status")
        yield KeysFooter(compact=True)

    def on_mount(self) -> None:
        # Textual runs the on_mount of every class of the screen (the subclass's first), and a
        # subclass calls this one through super() because it needs the board's widgets: the
        # second call finds the board set up (a second chart timer, a second fit, are not made).
        if self._board_mounted:
            return
        self._board_mounted = True
        self._grid = self.query_one(GridView)
        self._proposal = self.query_one(ProposalPanel)
        self._table = self.query_one(QTable)
        self._status = self.query_one(StatusBar)
        self._guide = self.query_one("#guide", DiffLines)
        self._fitted: tuple | None = None
        self._heat_range = (0.0, 0.0, scale_for(()))
        self._q_scale = scale_for(())
        self.set_interval(CHART_SECONDS, self._update_charts)
        self._apply_size(self.app.size.width, self.app.size.height)
        # The charts get their data now, not at the first tick: each draws as soon as it has a
        # size, so the first screen never shows empty frames (and does not depend on a timer).
        self.refresh_charts()

    def on_resize(self, event: events.Resize) -> None:
        self._apply_size(event.size.width, event.size.height)
        self.redraw()  # the grid and the column under it are fitted to the new size
        # Re-fitting the widgets (and rebuilding the footer) while the terminal is resized can
        # leave Textual painting only what changed, over a picture of the old size: once the new
        # layout is in place, the whole screen is painted again.
        self.call_after_refresh(self.app.screen.refresh)

    def _size_classes(self, width: int, height: int) -> None:
        """The screen's classes for a terminal of ``width`` x ``height`` and the current view."""
        wide = width >= WIDE[0] and height >= WIDE[1]
        self.set_classes({*(c for c in self.classes if c not in ("-wide", "-narrow") and not c.startswith("-view-")),
                          "-wide" if wide else "-narrow", f"-view-{self.view}"})

    def _apply_size(self, width: int, height: int) -> None:
        self._size_classes(width, height)
        self._fitted = None  # the grid is fitted again at the next redraw
        # The palette's key takes room the keys of a narrow terminal need; ? names it there.
        self.query_one(Footer).show_command_palette = width >= 100
        self.refresh_status()
        self.fit_extra()
        self._charts_dirty = True
        # The keys that apply depend on the size (v only on a small terminal): the footer is
        # rebuilt now, not at the next key.
        self._keys = None
        self.refresh_keys()

    def fit_extra(self) -> None:
        """Fit the widgets of :meth:`compose_extra` to a new terminal size."""

    def watch_view(self) -> None:
        self._size_classes(self.app.size.width, self.app.size.height)
        self._charts_dirty = True

    def _fit(self, layout: Layout) -> None:
        """Size the grid and the column under it for the terminal and the layout.

        The grid gets up to 45 % of the width and the rows the proposal panel leaves; the blank
        line between grid and proposal goes first when rows are short, so that the cells stay
        two rows high (room for the heat map's numbers) at 80×24. The column gets the grid's
        width, whatever the proposal panel says, so the Q-table beside it never moves.
        """
        width, height = self.app.size
        if self._fitted == (width, height, layout):
            return
        self._fitted = (width, height, layout)
        rows = height - FIXED_LINES - self.EXTRA_LINES - PROPOSAL_LINES
        room_w = max(13, int(width * 0.45))
        tight = cell_size(layout, room_w, rows)[1] != cell_size(layout, room_w, rows - 1)[1]
        room_h = max(5, rows if tight else rows - 1)
        self._grid.room = (room_w, room_h)
        self._proposal.styles.margin = (0 if tight else 1, 0, 0, 0)
        grid_w = wanted_size(layout, *cell_size(layout, room_w, room_h))[0]
        self.query_one("#left").styles.width = max(34, grid_w + 1)

    def guide_text(self, width: int) -> str:
        """The line above the status: the heat map's key while it shows, else the legend."""
        if self.heat:
            return heat_key(*self._heat_range, width)
        return legend(width)

    def refresh_guide(self) -> None:
        if hasattr(self, "_guide"):
            room = max(10, self.app.size.width - 2)
            self._guide.set_lines([((self.guide_text(room)[:room].ljust(room), DIM),)])

    def decisions(self, proposal: Proposal) -> tuple[str, ...]:
        """What accept and reject would do now (the training screen says it)."""
        return ()

    # --- rendering ----------------------------------------------------------------------------------
    def show_board(self, layout: Layout, robot: int, proposal: Proposal | None, q, *,
                   changed: tuple[int, int] | None, note: str) -> None:
        """Hand the board's widgets their state; each repaints only what changed."""
        self._fit(layout)
        table = tuple(map(tuple, q.tolist()))
        scale = scale_for(v for row in table for v in row)
        self._q_scale = scale  # the mean-Q chart's unit: one unit of Q on the screen
        values = tuple(q.max(axis=1).tolist()) if self.heat else None
        policy = greedy_sets(q) if self.heat else None
        if values is not None:
            self._heat_range = (min(values), max(values), scale)
        self._grid.state = GridState(layout, layout.cell(robot), proposal.action if proposal else None,
                                     proposal.explored if proposal else False, values, policy, scale)
        self._proposal.state = ProposalState(layout, proposal, note, scale,
                                             self.decisions(proposal) if proposal else ())
        if self.app.window is not None:  # the pygame window mirrors the board
            title, size = self.window_info()
            self.app.window.show(state_message(
                layout, layout.cell(robot), proposal.action if proposal else None,
                proposal.explored if proposal else False, values=values, title=title, cell_size=size,
                policy=None if policy is None else [best[0] if len(best) == 1 else None for best in policy]))
        self._table.state = TableState(layout, table, proposal.state if proposal else None, changed, scale)
        self.refresh_guide()
        self.refresh_status()
        # The steps and reward charts change with each finished episode, the mean-Q chart with
        # each step's Q-values: either makes the charts draw at the next tick (a chart whose
        # data are the same is not drawn again).
        done = self.episodes_done()
        if done != self._chart_episodes or table != self._chart_table:
            self._chart_episodes, self._chart_table = done, table
            self._charts_dirty = True

    def status_state(self) -> StatusState:
        raise NotImplementedError

    def window_info(self) -> tuple[str, int]:
        """The pygame window's title and cell size."""
        return "tui-irl", 100

    def window_decision(self, decision: str) -> None:
        """A decision key pressed in the pygame window."""
        self.notify("this screen takes no decisions", severity="warning", timeout=3)

    def refresh_status(self) -> None:
        if hasattr(self, "_status"):
            self._status.state = self.status_state()

    def refresh_keys(self) -> None:
        """Rebuild the footer only when the set of keys that apply has changed.

        Rebuilding it costs more than a learning step and its redraw together.
        """
        keys = (*self.key_state(), type(self.app.screen).__name__)
        if keys != self._keys:
            self._keys = keys
            self.refresh_bindings()

    def stopped(self) -> None:
        """Auto-run or playback stopped: the charts are drawn at the next tick, with every episode."""
        self._charts_dirty = True

    def _update_charts(self) -> None:
        if not self._charts_dirty:
            return
        if self.moving and time.monotonic() - self._charts_drawn < CHART_SECONDS_RUNNING:
            return
        self.refresh_charts()

    def refresh_charts(self) -> None:
        """Draw the charts that are on screen.

        A timer calls this at most every :data:`CHART_SECONDS`, so plotext's drawing never runs
        once per step.
        """
        self._charts_dirty = False
        self._charts_drawn = time.monotonic()
        # The data of this moment: episodes that ended since the last drawing, while auto-run
        # or playback went on, are in it even when it has stopped since.
        steps, rewards, mean, mean_q = self.chart_data()
        wide = self.has_class("-wide")
        if wide or self.view == "steps":
            self.query_one(StepsChart).show((tuple(steps),))
        if wide or self.view == "reward":
            self.query_one(RewardChart).show((tuple(rewards), tuple(mean)))
        if wide or self.view == "meanq":
            digits = 6 - self._q_scale.exponent  # six decimals of the unit the chart shows
            self.query_one(MeanQChart).show((tuple(round(v, digits) for v in mean_q), self._q_scale))

    # --- shared actions -------------------------------------------------------------------------------
    def action_heat(self) -> None:
        self.heat = not self.heat
        self.redraw()

    def redraw(self) -> None:
        """Show the current state again (after a setting changed)."""
        raise NotImplementedError

    def action_window(self) -> None:
        self.app.toggle_window()

    def action_view(self) -> None:
        self.view = VIEWS[(VIEWS.index(self.view) + 1) % len(VIEWS)]

    def action_help(self) -> None:
        from tui_irl.app.screens import HelpScreen  # start-up time: not needed for the first screen

        self.app.push_screen(HelpScreen(self.help_keys()))

    def help_keys(self) -> tuple[tuple[str, str], ...]:
        raise NotImplementedError

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "view":
            return self.has_class("-narrow")
        return True
