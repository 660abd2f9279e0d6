"""Learning curves drawn with plotext (textual-plotext): the study's Figs. 5, 6 and 7, live."""

from __future__ import annotations

from textual_plotext import PlotextPlot

from tui_irl.core.env import ACTION_NAMES


class Chart(PlotextPlot):
    """A plotext chart that redraws only when :meth:`show` is given new data."""

    DEFAULT_CSS = "Chart { height: 1fr; min-height: 6; }"
    TITLE = ""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._data: tuple | None = None

    def show(self, data: tuple) -> None:
        """Redraw with ``data`` (no-op if it is what the chart shows already)."""
        if data == self._data:
            return
        self._data = data
        plt = self.plt
        plt.clear_figure()
        plt.title(self.TITLE)
        self.draw(plt, *data)
        self.refresh()

    def draw(self, plt, *data) -> None:  # pragma: no cover - each chart defines it
        raise NotImplementedError


class StepsChart(Chart):
    """Steps per episode (Fig. 5)."""

    TITLE = "Steps per episode"

    def draw(self, plt, steps) -> None:
        if steps:
            plt.plot(list(range(1, len(steps) + 1)), list(steps), marker="braille", color="cyan")
        plt.xlabel("episode")


class RewardChart(Chart):
    """Total reward per episode and its running mean (Fig. 6)."""

    TITLE = "Reward per episode · running mean"

    def draw(self, plt, rewards, mean) -> None:
        if rewards:
            x = list(range(1, len(rewards) + 1))
            plt.scatter(x, list(rewards), marker="dot", color="grey")
            plt.plot(x, list(mean), marker="braille", color="yellow")
        plt.xlabel("episode")


class MeanQChart(Chart):
    """Mean Q-value of each action over all states (Fig. 7)."""

    TITLE = "Mean Q per action"

    def draw(self, plt, means) -> None:
        plt.bar([name.title() for name in ACTION_NAMES], list(means), color="green", width=0.4)
