"""The study's figures as PNG and SVG files, for papers: matplotlib, imported only when used.

* ``steps_per_episode`` — steps per episode (Fig. 5);
* ``reward_per_episode`` — the running mean of the total reward per episode (Fig. 6);
* ``mean_q_per_action`` — mean Q-value of each action over all states (Fig. 7);
* ``metrics`` — the Table 2 metrics as bars with their 95 % bootstrap intervals (Fig. 8).

A group's curve is the mean over its runs, episode by episode (over the runs that reached that
episode), with a band of ± one standard deviation. Past five groups the curves and the Q bars
are small multiples (one panel per group); SVG files keep their text as ``<text>`` elements.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tui_irl.analysis.compare import TABLE2_ROWS, Group
from tui_irl.analysis.export import write_atomic
from tui_irl.analysis.metrics import running_mean
from tui_irl.base.errors import UserError
from tui_irl.core.env import ACTION_NAMES

if TYPE_CHECKING:
    from matplotlib.figure import Figure

NAMES = ("steps_per_episode", "reward_per_episode", "mean_q_per_action", "metrics")


def _pyplot():
    try:
        import matplotlib  # start-up time: matplotlib loads only to draw figures

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # start-up time: matplotlib loads only to draw figures
    except ImportError:
        raise UserError("figures need matplotlib: pip install 'tui-irl[figures]'") from None
    return plt


def curve(series: list[list[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Episode numbers, mean and standard deviation, episode by episode, of runs' series."""
    length = max((len(s) for s in series), default=0)
    table = np.full((len(series), length), np.nan)
    for i, s in enumerate(series):
        table[i, : len(s)] = s
    with np.errstate(all="ignore"):
        mean = np.nanmean(table, axis=0) if length else np.array([])
        std = np.nanstd(table, axis=0) if length else np.array([])
    return np.arange(1, length + 1), mean, np.nan_to_num(std)


SMALL_MULTIPLES_FROM = 6
"""From this many groups on, the curves and the Q bars are drawn one small panel per group."""


def _grid(plt, n: int, *, width: float = 3.2, height: float = 2.4):
    """A figure of ``n`` panels, at most 4 a row, sharing their axes; the spare panels hidden."""
    cols = min(4, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows + 0.6), sharex=True, sharey=True,
                             squeeze=False)
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _panel_title(ax, g: Group) -> None:
    ax.set_title(f"{g.label} (n={g.n})", fontsize="small", wrap=True)


def _curves(plt, groups: list[Group], name: str, title: str, ylabel: str, series_of):
    def draw(ax, g: Group, color: str | None = None):
        x, mean, std = curve([series_of(r) for r in g.runs])
        line, = ax.plot(x, mean, label=f"{g.label} (n={g.n})", linewidth=1.4, color=color)
        if g.n > 1:
            low = np.maximum(mean - std, 0) if name == "steps_per_episode" else mean - std
            ax.fill_between(x, low, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
        ax.grid(alpha=0.3)

    if len(groups) < SMALL_MULTIPLES_FROM:
        fig, ax = plt.subplots(figsize=(7, 4))
        for g in groups:
            draw(ax, g)
        ax.set(title=title, xlabel="episode", ylabel=ylabel)
        ax.legend(fontsize="small")
        fig.tight_layout()
        return fig
    fig, axes = _grid(plt, len(groups))
    for i, (ax, g) in enumerate(zip(axes, groups, strict=True)):
        draw(ax, g, color=f"C{i % 10}")
        _panel_title(ax, g)
    for ax in axes:
        if ax.get_subplotspec().is_last_row() or ax is axes[-1]:
            ax.set_xlabel("episode")
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel(ylabel)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _mean_q(plt, groups: list[Group]):
    positions = np.arange(4)
    names = [a.title() for a in ACTION_NAMES]
    title = "Mean Q-value per action"
    if len(groups) < SMALL_MULTIPLES_FROM:
        fig, ax = plt.subplots(figsize=(7, 4))
        width = 0.8 / max(1, len(groups))
        for i, g in enumerate(groups):
            q = np.array([r.metrics.mean_q for r in g.runs])
            ax.bar(positions + (i - (len(groups) - 1) / 2) * width, q.mean(axis=0), width,
                   yerr=q.std(axis=0) if g.n > 1 else None, capsize=3, label=f"{g.label} (n={g.n})")
        ax.set_xticks(positions, names)
        ax.axhline(0, color="black", linewidth=0.6)
        ax.set(title=title, xlabel="action", ylabel="mean Q over all states")
        ax.legend(fontsize="small")
        fig.tight_layout()
        return fig
    fig, axes = _grid(plt, len(groups))
    for i, (ax, g) in enumerate(zip(axes, groups, strict=True)):
        q = np.array([r.metrics.mean_q for r in g.runs])
        ax.bar(positions, q.mean(axis=0), 0.7, yerr=q.std(axis=0) if g.n > 1 else None, capsize=3, color=f"C{i % 10}")
        ax.axhline(0, color="black", linewidth=0.6)
        ax.set_xticks(positions, names, fontsize="small")
        ax.grid(axis="y", alpha=0.3)
        _panel_title(ax, g)
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel("mean Q over all states")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _metrics(plt, groups: list[Group]):
    """Table 2's metrics: one panel per metric, one horizontal bar per group, named on the left."""
    n = len(groups)
    fig, axes = plt.subplots(1, 4, figsize=(13, 1.6 + 0.38 * max(n, 3)), sharey=True)
    ticks = np.arange(n)
    for ax, (name, label, kind) in zip(axes, TABLE2_ROWS, strict=True):
        scale = 100.0 if kind == "share" else 1.0
        for i, g in enumerate(groups):
            st = g.stats[name]
            if st is None:
                continue
            ci = st.ci
            err = None if ci is None else [[(st.mean - ci[0]) * scale], [(ci[1] - st.mean) * scale]]
            ax.barh(i, st.mean * scale, xerr=err, capsize=3, color=f"C{i % 10}", height=0.7)
        ax.set_title(label, fontsize="medium", wrap=True)
        ax.set_xlabel("per cent" if kind == "share" else "")
        ax.grid(axis="x", alpha=0.3)
        ax.axvline(0, color="black", linewidth=0.6)
    axes[0].set_yticks(ticks, [f"{g.label} (n={g.n})" for g in groups], fontsize="small")
    axes[0].invert_yaxis()  # the first group on top, as in the table
    fig.suptitle("Performance metrics (mean, 95 % interval: t below 30 runs, percentile bootstrap from 30)")
    fig.tight_layout()
    return fig


def figures(groups: list[Group]) -> dict[str, Figure]:
    """The four figures (matplotlib Figure objects), by name.

    Up to five groups share one plot, told apart by colour and legend; from
    :data:`SMALL_MULTIPLES_FROM` (6) groups on, the curves and the Q bars become small multiples
    — one panel per group, titled with its label, on shared axes. The metrics figure names every
    group beside its bar whatever their number.
    """
    plt = _pyplot()
    return {
        "steps_per_episode": _curves(plt, groups, "steps_per_episode", "Steps per episode", "steps",
                                     lambda r: r.metrics.steps_per_episode),
        "reward_per_episode": _curves(plt, groups, "reward_per_episode",
                                      "Average total reward per episode (running mean of 10)", "total reward",
                                      lambda r: running_mean(r.metrics.reward_per_episode).tolist()),
        "mean_q_per_action": _mean_q(plt, groups),
        "metrics": _metrics(plt, groups),
    }


def write_figures(groups: list[Group], folder: str | Path, *, force: bool = False) -> list[Path]:
    """Write every figure as PNG and SVG into ``folder``; returns the files written.

    Raises:
        UserError: if matplotlib is missing, or a file exists (without ``force``).
    """
    folder = Path(folder)
    targets = [folder / f"{name}.{ext}" for name in NAMES for ext in ("png", "svg")]
    if not force:
        taken = [p for p in targets if p.exists()]
        if taken:
            raise UserError(f"{taken[0]} exists already; add --force to replace it")
    plt = _pyplot()
    written = []
    for name, fig in figures(groups).items():
        for ext in ("png", "svg"):
            buf = io.BytesIO()
            # SVG text stays text (searchable, editable in Inkscape or Illustrator), not outlines.
            with plt.rc_context({"svg.fonttype": "none"}):
                fig.savefig(buf, format=ext, dpi=150)
            path = folder / f"{name}.{ext}"
            write_atomic(path, buf.getvalue(), force=force)
            written.append(path)
        plt.close(fig)
    return written
