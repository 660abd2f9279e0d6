"""Learning curves drawn with plotext (textual-plotext): the study's Figs. 5, 6 and 7, live.

plotext takes tens of milliseconds to draw a chart, and turning its coloured text into
terminal lines takes as long again, so both happen in a thread worker; the finished lines come
back as a message (the worker never touches the widget) and the widget paints them with the line
API. A newer drawing replaces an older one still on its way. Long curves are averaged into as
many points as the chart has braille dots across, which also bounds the drawing time.
"""

from __future__ import annotations

from rich.console import Console
from rich.text import Text
from textual import work
from textual.events import Resize
from textual.message import Message
from textual.strip import Strip
from textual_plotext import PlotextPlot
from textual_plotext.plot import Plot

from tui_irl.core.env import ACTION_NAMES


def binned(values: tuple, points: int) -> tuple[list[float], list[float]]:
    """Episode numbers and values, averaged into at most ``points`` bins."""
    n = len(values)
    if n <= points:
        return [float(i) for i in range(1, n + 1)], [float(v) for v in values]
    xs, ys = [], []
    for b in range(points):
        lo, hi = b * n // points, (b + 1) * n // points
        chunk = values[lo:hi]
        xs.append((lo + hi + 1) / 2)
        ys.append(sum(chunk) / len(chunk))
    return xs, ys


class Chart(PlotextPlot):
    """A plotext chart drawn off the event loop, only when :meth:`show` gets new data."""

    DEFAULT_CSS = "Chart { height: 1fr; min-height: 6; }"
    TITLE = ""

    class Drawn(Message):
        """A drawing finished in the worker."""

        def __init__(self, generation: int, lines: list[Strip]) -> None:
            super().__init__()
            self.generation = generation
            self.lines = lines

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._data: tuple | None = None
        self._lines: list[Strip] = []
        self._generation = 0

    def show(self, data: tuple) -> None:
        """Draw ``data`` (nothing happens if the chart shows it already)."""
        if data == self._data:
            return
        self._data = data
        self._start()

    def on_resize(self, event: Resize) -> None:
        self._start()

    def _start(self) -> None:
        width, height = self.size
        if self._data is None or width < 10 or height < 4:
            return
        self._generation += 1
        theme = self._get_plotext_theme_name(self.app.theme)
        self._draw_in_thread(self._generation, self._data, width, height, theme)

    @work(thread=True, exclusive=True, group="chart")
    def _draw_in_thread(self, generation: int, data: tuple, width: int, height: int, theme: str) -> None:
        plt = Plot()
        plt.plotsize(width, height)
        plt._set_size(width, height)
        plt.theme(theme)
        plt.title(self.TITLE)
        try:
            self.draw(plt, width, *data)
            picture = Text.from_ansi(plt.build(), no_wrap=True, overflow="crop")
        except (ValueError, IndexError, ZeroDivisionError):
            # plotext fails on some small canvases (a bar chart 10 to 13 columns wide, say):
            # the chart says so instead of ending the app.
            picture = Text(f"{self.TITLE}\n(too small to draw at {width}×{height})", no_wrap=True,
                           overflow="crop")
        console = Console(width=width, height=height, color_system="truecolor", force_terminal=True)
        rendered = console.render_lines(picture, console.options.update(width=width, height=height), pad=True)
        self.post_message(self.Drawn(generation, [Strip(line, width) for line in rendered]))

    def on_chart_drawn(self, message: Chart.Drawn) -> None:
        message.stop()
        if message.generation == self._generation:
            self._lines = message.lines
            self.refresh()
            if self.screen is not self.app.screen:  # behind a dialog: repaint the dialog's backdrop
                self.app.screen.refresh()

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        if y < len(self._lines):
            return self._lines[y].adjust_cell_length(width, self.rich_style)
        return Strip.blank(width, self.rich_style)

    def draw(self, plt: Plot, width: int, *data) -> None:  # pragma: no cover - each chart defines it
        raise NotImplementedError


class StepsChart(Chart):
    """Steps per episode (Fig. 5)."""

    TITLE = "Steps per episode"

    def draw(self, plt: Plot, width: int, steps: tuple) -> None:
        if steps:
            x, y = binned(steps, 2 * width)
            plt.plot(x, y, marker="braille", color="cyan")
        plt.xlabel("episode")


class RewardChart(Chart):
    """Total reward per episode and its running mean (Fig. 6)."""

    TITLE = "Reward per episode, mean"

    def draw(self, plt: Plot, width: int, rewards: tuple, mean: tuple) -> None:
        if rewards:
            x, y = binned(rewards, 2 * width)
            plt.scatter(x, y, marker="dot", color="gray")
            x, y = binned(mean, 2 * width)
            plt.plot(x, y, marker="braille", color="yellow")
        plt.xlabel("episode")


class MeanQChart(Chart):
    """Mean Q-value of each action over all states (Fig. 7)."""

    TITLE = "Mean Q per action"

    def draw(self, plt: Plot, width: int, means: tuple) -> None:
        plt.bar([name.title() for name in ACTION_NAMES], list(means), color="green", width=0.4)
