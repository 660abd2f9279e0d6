"""Learning curves drawn with plotext (textual-plotext): the study's Figs. 5, 6 and 7, live.

plotext takes tens of milliseconds to draw a chart, and turning its coloured text into
terminal lines takes as long again, so both happen in a thread worker; the finished lines come
back as a message (the worker never touches the widget) and the widget paints them with the line
API. A newer drawing replaces an older one still on its way. Long curves are averaged into as
many points as the chart has braille dots across, which also bounds the drawing time.

plotext itself (with textual-plotext) is imported by the first drawing, in the worker: importing
it costs tens of milliseconds that the app's first screen, drawn before any chart, does without.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

from rich.console import Console
from rich.segment import Segment
from rich.style import Style
from rich.text import Text
from textual import work
from textual.color import Color
from textual.events import Resize
from textual.message import Message
from textual.strip import Strip
from textual.widget import Widget

from tui_irl.app.grid import POLICY_ARROWS
from tui_irl.app.numbers import MIN_EPISODES, Scale, episode_ticks, nice_step, round_ticks
from tui_irl.core.env import ACTION_NAMES

NO_EPISODE = "no finished episode yet"

if TYPE_CHECKING:
    from textual_plotext.plot import Plot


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


def episode_axis(plt: Plot, episodes: int, width: int) -> None:
    """An x axis of whole episodes from 1, with round ticks that fit ``width``."""
    ticks = episode_ticks(episodes, width)
    plt.xlim(1, max(episodes, MIN_EPISODES))
    # textual-plotext's stubs of plotext ask for a list[float], which refuses a list[int]
    # (a list is invariant); plotext takes any numbers.
    plt.xticks(cast("list[float]", ticks), [str(t) for t in ticks])
    plt.xlabel("episode")


def value_axis(plt: Plot, low: float, high: float, height: int) -> None:
    """A y axis from ``low`` to ``high`` with round ticks, about one every other line."""
    plt.ylim(low, high)
    ticks, labels = round_ticks(low, high, max(2, height // 2))
    if ticks:
        plt.yticks(ticks, labels)


def value_range(values) -> tuple[float, float]:
    """A y range holding ``values`` and 0, never empty (one value is not the whole axis)."""
    lo, hi = min(min(values), 0.0), max(max(values), 0.0)
    if hi - lo == 0:
        hi = lo + 1.0
    pad = (hi - lo) * 0.05
    return (lo if lo == 0 else lo - pad), hi + pad


class Chart(Widget):
    """A plotext chart drawn off the event loop, only when :meth:`show` gets new data."""

    DEFAULT_CSS = "Chart { width: 1fr; height: 1fr; min-height: 6; }"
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

    def empty(self, *data) -> str | None:
        """What to say instead of a chart when ``data`` has nothing to draw (None: draw it)."""
        return None

    def _say(self, message: str, width: int, height: int) -> None:
        """The chart's title and ``message``, centred, in place of an empty frame."""
        style = self.rich_style + Style(dim=True)
        texts = [self.TITLE, "", message]
        top = max(0, (height - len(texts)) // 2 - 1)
        lines = [""] * top + texts
        self._lines = [Strip([Segment(t.center(width)[:width], style)]) for t in lines]
        self.refresh()

    def on_resize(self, event: Resize) -> None:
        self._start()

    def _start(self) -> None:
        width, height = self.size
        if self._data is None or width < 10 or height < 4:
            return
        self._generation += 1
        message = self.empty(*self._data)
        if message is not None:
            self._say(message, width, height)
            return
        colours = self.app.theme_variables
        theme = (f"textual-auto-{self.app.theme}", Color.parse(colours.get("surface")).rgb,
                 Color.parse(colours.get("foreground")).rgb)
        self._draw_in_thread(self._generation, self._data, width, height, theme)

    @work(thread=True, exclusive=True, group="chart")
    def _draw_in_thread(self, generation: int, data: tuple, width: int, height: int, theme: tuple) -> None:
        from tui_irl.app.plotext_private import (  # start-up time: plotext loads after the first screen
            size_chart,
            themed_plot,
        )

        plt = themed_plot(*theme)()
        size_chart(plt, width, height)
        plt.theme(theme[0])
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

    def empty(self, steps: tuple) -> str | None:
        return None if steps else NO_EPISODE

    def draw(self, plt: Plot, width: int, steps: tuple) -> None:
        x, y = binned(steps, 2 * width)
        plt.plot(x, y, marker="braille", color="cyan")
        episode_axis(plt, len(steps), width)
        top = max(max(steps), 1)
        step = nice_step(top, max(2, self.size.height // 3))
        ticks: list[float] = list(range(0, top + step, step))  # ints, so the labels read "5", not "5.0"
        plt.ylim(0, ticks[-1])
        plt.yticks(ticks, [str(t) for t in ticks])  # whole steps


class RewardChart(Chart):
    """Total reward per episode and its running mean (Fig. 6)."""

    TITLE = "Reward per episode, mean"

    def empty(self, rewards: tuple, mean: tuple) -> str | None:
        return None if rewards else NO_EPISODE

    def draw(self, plt: Plot, width: int, rewards: tuple, mean: tuple) -> None:
        x, y = binned(rewards, 2 * width)
        plt.scatter(x, y, marker="dot", color="gray")
        x, y = binned(mean, 2 * width)
        plt.plot(x, y, marker="braille", color="yellow")
        episode_axis(plt, len(rewards), width)
        value_axis(plt, *value_range(rewards), self.size.height)


class MeanQChart(Chart):
    """Mean Q-value of each action over all states (Fig. 7): ``data = (means, scale)``.

    The scale is the Q-table's, so the chart's values read in the unit of the table beside it.
    """

    TITLE = "Mean Q per action"

    def empty(self, means: tuple, scale: Scale) -> str | None:
        return None if any(means) else "no Q-value learned yet"

    def draw(self, plt: Plot, width: int, means: tuple, scale: Scale) -> None:
        # One shared factor in the title keeps the axis readable at α = 0.001 (not -0.000104).
        if scale.note:
            plt.title(f"{self.TITLE} ({scale.note})")
        # Arrows fit under the bars of a narrow chart, where "Right" was cut.
        labels = [f"{POLICY_ARROWS[a]} {name.lower()}" if width >= 50 else POLICY_ARROWS[a]
                  for a, name in enumerate(ACTION_NAMES)]
        scaled = [scale.scaled(v) for v in means]
        plt.bar(labels, scaled, color="green", width=0.4)
        value_axis(plt, *value_range(scaled), self.size.height)
