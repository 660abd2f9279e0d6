"""Every private name of plotext and of textual-plotext that tui-irl uses, and only here.

Neither library has a public way to register a theme of the app's colours or to give a chart its
size in one step; each use is listed in :data:`PRIVATE_NAMES` and guarded by
``tests/test_private_names.py``, which CI runs on the declared floors and the latest releases
(``.ci/run``). Importing this module imports plotext: the charts import it in their drawing
worker, never with the app's first screen.
"""

from __future__ import annotations

from plotext._dict import themes
from textual_plotext.plot import Plot, _rgbify_theme, _sequence

PRIVATE_NAMES = (
    "plotext._dict.themes",
    "textual_plotext.plot._rgbify_theme",
    "textual_plotext.plot._sequence",
    "textual_plotext.plot.Plot._set_size",
)
"""Each private name of plotext and textual-plotext used here."""


def themed_plot(name: str, surface: tuple, foreground: tuple) -> type[Plot]:
    """textual-plotext's ``Plot`` class, with the app's theme registered under ``name``.

    The theme is made as ``PlotextPlot`` makes it: the surface colour as background, the
    foreground colour as text.
    """
    if name not in themes:
        # A copy of the default colours, typed as the colours it holds (textual-plotext leaves
        # ``_sequence`` inferred as a list of RGB tuples, which its own function refuses).
        themes[name] = _rgbify_theme(surface, surface, foreground, "default", list(_sequence))
    return Plot


def size_chart(plt: Plot, width: int, height: int) -> None:
    """Give the chart ``width`` × ``height`` cells (``plotsize`` alone leaves the figure's own size)."""
    plt.plotsize(width, height)
    plt._set_size(width, height)
