"""The compare screen: pick recorded sessions, see their comparison and charts side by side."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Group as Lines
from rich.segment import Segment
from rich.style import Style
from rich.table import Table
from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.screen import Screen
from textual.strip import Strip
from textual.widgets import OptionList, SelectionList, Static
from textual.widgets.option_list import OptionDoesNotExist
from textual.widgets.selection_list import Selection

from tui_irl.analysis.compare import (
    DEFAULT_GROUP_BY,
    TABLE2_ROWS,
    Run,
    branch_warnings,
    compare,
    default_group_by,
    run_from_log,
    setting_label,
)
from tui_irl.analysis.figures import curve
from tui_irl.analysis.metrics import running_mean
from tui_irl.app.charts import Chart, binned, episode_axis, value_axis, value_range
from tui_irl.app.footer import KeysFooter
from tui_irl.app.numbers import scale_for
from tui_irl.app.term import comparison_table
from tui_irl.app.text import plain, printable
from tui_irl.base.errors import UserError
from tui_irl.core.env import ACTION_NAMES
from tui_irl.session.log import read_log
from tui_irl.session.writer import sessions_dir

if TYPE_CHECKING:  # the app's module opens this screen (through the training screen): no import at run time
    from textual import getters

    from tui_irl.app.app import IRLApp

PICKED, NOT_PICKED = "[x] ", "[ ] "
"""What a session's row starts with: picked or not, told apart by the glyph, not by colour."""


class Picks(SelectionList[str]):
    """The sessions to pick from: ``[x]`` before a picked one, ``[ ]`` before the others."""

    def render_line(self, y: int) -> Strip:
        line = OptionList.render_line(self, y)  # the prompt, without SelectionList's coloured button
        index = self.scroll_offset.y + y
        try:
            selection = self.get_option_at_index(index)
        except OptionDoesNotExist:
            return line
        picked = selection.value in self.selected
        style = next(iter(line)).style or self.rich_style
        if picked:  # the colour too, where there is colour
            style += Style(color=self.get_component_rich_style("selection-list--button-selected").color, bold=True)
        return Strip([Segment(PICKED if picked else NOT_PICKED, style + Style(meta={"option": index})), *line])


class GroupsChart(Chart):
    """One line per group: ``data = (title, [(label, values), ...])``."""

    def draw(self, plt, width: int, title: str, series: tuple) -> None:
        plt.title(title)
        for label, values in series:
            if values:
                x, y = binned(values, 2 * width)
                plt.plot(x, y, marker="braille", label=printable(label))
        episode_axis(plt, max((len(v) for _, v in series), default=0), width)
        values = [v for _, vs in series for v in vs]
        if values:
            value_axis(plt, *value_range(values), self.size.height)


class GroupsBars(Chart):
    """Mean Q per action, one bar per group: ``data = ([labels], [[4 means], ...])``.

    The means share one factor, named in the title (``×10⁻³`` at α = 0.001, not ``-0.00``).
    """

    TITLE = "Mean Q per action"

    def draw(self, plt, width: int, labels: tuple, means: tuple) -> None:
        if labels:
            scale = scale_for(v for m in means for v in m)
            if scale.note:
                plt.title(f"{self.TITLE} ({scale.note})")
            scaled = [[scale.scaled(v) for v in m] for m in means]
            plt.multiple_bar([a.title() for a in ACTION_NAMES], scaled,
                             labels=[printable(label) for label in labels])
            value_axis(plt, *value_range([v for m in scaled for v in m]), self.size.height)


NARROW = 110
"""Below this width the table takes the whole width (one row per group) and v shows the charts."""
SHORT_NAMES = {"avg_total_reward": "reward", "success_rate": "success", "avg_steps": "steps",
               "exploration_rate": "exploring"}


def narrow_table(groups, title: str):
    """The comparison for a narrow terminal: one row per group, the Table 2 means on one line each."""
    table = Table(title=title, title_justify="left", header_style="bold", expand=True)
    table.add_column("group", ratio=1, overflow="fold")  # whole: the settings that differ end it
    table.add_column("n", justify="right", no_wrap=True)
    for name, _, _ in TABLE2_ROWS:
        table.add_column(SHORT_NAMES[name], justify="right", no_wrap=True)
    for g in groups:
        cells = []
        for name, _, kind in TABLE2_ROWS:
            st = g.stats[name]
            cells.append("—" if st is None else f"{100 * st.mean:.1f} %" if kind == "share" else f"{st.mean:.2f}")
        table.add_row(g.label, str(g.n), *cells)
    table.caption = ("means of average reward, success rate, average steps and exploration rate; "
                     "± and 95 % intervals on a wider terminal or with tui-irl compare")
    return table


class CompareScreen(Screen):
    """Sessions of a folder to pick from, and their comparison."""

    if TYPE_CHECKING:  # Textual's typed ``app``: the app this screen runs in
        app = getters.app(IRLApp)

    BINDINGS = [
        Binding("c", "compare", "compare"),
        Binding("g", "grouping", "group by"),
        Binding("a", "all", "all"),
        Binding("v", "view", "charts/table"),
        Binding("escape,q", "back", "back"),
    ]

    def __init__(self, folder: str | Path | None = None) -> None:
        super().__init__()

        self.folder = Path(folder) if folder else sessions_dir()
        self.by_session = False
        self._runs: dict[str, Run] = {}
        self._charts_shown = False
        """On a narrow terminal: the charts instead of the table."""

    def compose(self) -> ComposeResult:
        with Vertical(id="compare"):
            yield Static(plain(f"Sessions in {self.folder} — space picks, c compares, g groups by session or "
                               "by every setting that differs"), id="compare-help")
            yield Picks(id="picks")
            with Horizontal(id="compare-body"):
                with VerticalScroll(id="compare-table"):
                    yield Static("Pick two or more sessions and press c.", id="comparison")
                with Vertical(id="compare-charts"):
                    yield GroupsChart(id="c-steps")
                    yield GroupsChart(id="c-reward")
                    yield GroupsBars(id="c-meanq")
        yield KeysFooter(compact=True)

    def on_mount(self) -> None:
        self.load()
        self._fit()

    def on_resize(self) -> None:
        self._fit()

    def _fit(self) -> None:
        """A narrow terminal shows the table or the charts, each over the whole width."""
        narrow = self.app.size.width < NARROW
        self.query_one("#compare-table").display = not (narrow and self._charts_shown)
        self.query_one("#compare-charts").display = not narrow or self._charts_shown

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "view":
            return self.app.size.width < NARROW
        return True

    def action_view(self) -> None:
        self._charts_shown = not self._charts_shown
        self._fit()
        if self._charts_shown:
            self.action_compare()  # the charts draw at their new size

    @work(thread=True, exclusive=True)
    def load(self) -> None:
        """Read every log of the folder in a worker; the list arrives as a message."""
        runs, problems = [], []
        for path in sorted(self.folder.glob("*.jsonl")):
            try:
                run = run_from_log(read_log(path))
            except UserError as exc:
                problems.append(str(exc))
                continue
            if run.metrics.episodes == 0:  # a session just begun (this one, say): nothing to compare
                continue
            runs.append((path, run))
        # Each row names the settings in which the folder's sessions differ (alpha 0.5, …).
        extra = [n for n in default_group_by([r for _, r in runs]) if n not in DEFAULT_GROUP_BY]
        items = []
        for path, run in runs:
            m, c = run.metrics, run.config
            settings = "".join(f" · {setting_label(c, n)}" for n in extra)
            label = (f"{path.stem}  {c.algo} · {c.mode} · {c.teacher}{settings} · {m.episodes} ep · "
                     f"{100 * m.success_rate:.0f}% success")
            items.append((str(path), label, run))
        self.app.call_from_thread(self._loaded, items, problems)

    def _loaded(self, items: list[tuple[str, str, Run]], problems: list[str]) -> None:
        picks = self.query_one(SelectionList)
        self._runs = {key: run for key, _, run in items}
        picks.clear_options()
        picks.add_options([Selection(plain(label), key) for key, label, _ in items])
        if items:
            picks.highlighted = 0  # space picks the first row before any arrow key
        else:
            self.query_one("#comparison", Static).update(plain(f"No session logs in {self.folder}."))
        for problem in problems[:3]:
            self.notify(problem, severity="warning", timeout=8)

    def action_all(self) -> None:
        self.query_one(SelectionList).select_all()

    def action_grouping(self) -> None:
        self.by_session = not self.by_session
        self.action_compare()

    def action_compare(self) -> None:
        chosen = [self._runs[key] for key in self.query_one(SelectionList).selected if key in self._runs]
        if not chosen:
            self.notify("pick sessions first (space)", severity="warning")
            return
        groups = compare(chosen, () if self.by_session else default_group_by(chosen))
        title = f"{len(chosen)} sessions"
        table = narrow_table(groups, title) if self.app.size.width < NARROW else comparison_table(groups, title)
        warnings = branch_warnings(chosen)
        for warning in warnings[:3]:
            self.notify(warning, title="branch and parent compared", severity="warning", timeout=10)
        notes = [Text("warning: " + printable(w), style="bold") for w in warnings]
        self.query_one("#comparison", Static).update(Lines(*notes, table) if notes else table)

        def mean_series(values_of):
            return tuple((g.label, tuple(curve([values_of(r) for r in g.runs])[1].tolist())) for g in groups)

        self.query_one("#c-steps", GroupsChart).show(
            ("Steps per episode", mean_series(lambda r: r.metrics.steps_per_episode)))
        self.query_one("#c-reward", GroupsChart).show(
            ("Reward, running mean", mean_series(lambda r: running_mean(r.metrics.reward_per_episode).tolist())))
        labels = tuple(g.label for g in groups)
        means = tuple(tuple(sum(r.metrics.mean_q[a] for r in g.runs) / g.n for a in range(4)) for g in groups)
        self.query_one("#c-meanq", GroupsBars).show((labels, means))

    def action_back(self) -> None:
        if len(self.app.screen_stack) > 1:
            self.app.pop_screen()
        else:
            self.app.exit(self.app.exit_status)
