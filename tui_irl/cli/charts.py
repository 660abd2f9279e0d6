"""The comparison's charts in the terminal (plotext): the study's Figs. 5 to 8."""

from __future__ import annotations

import re

import numpy as np
import plotext as plt

from tui_irl.analysis.compare import TABLE2_ROWS, Group
from tui_irl.analysis.figures import curve
from tui_irl.analysis.metrics import running_mean
from tui_irl.app.numbers import MIN_EPISODES, episode_ticks, round_ticks, scale_for
from tui_irl.base.textsafe import shown
from tui_irl.core.env import ACTION_NAMES


def render_charts(groups: list[Group], width: int = 100, height: int = 15, color: bool = True) -> str:
    """Steps per episode, running-mean reward, mean Q per action and the Table 2 bars, as text."""
    out = []

    def start(title: str) -> None:
        plt.clear_figure()
        plt.plotsize(width, height)
        plt.title(title)
        if not color:
            plt.theme("clear")

    labels = [f"{shown(g.label)} (n={g.n})" for g in groups]  # from the logs: no control characters
    for title, series_of in (
        ("Steps per episode", lambda r: r.metrics.steps_per_episode),
        ("Average total reward per episode (running mean of 10)",
         lambda r: running_mean(r.metrics.reward_per_episode).tolist()),
    ):
        start(title)
        longest = 0
        for g, label in zip(groups, labels, strict=True):
            x, mean, _ = curve([series_of(r) for r in g.runs])
            if len(x):
                plt.plot(x.tolist(), mean.tolist(), label=label, marker="braille")
                longest = max(longest, len(x))
        ticks = episode_ticks(longest, width)  # whole episodes
        plt.xlim(1, max(longest, MIN_EPISODES))
        plt.xticks(ticks, [str(t) for t in ticks])
        plt.xlabel("episode")
        out.append(plt.build())
    means = [np.mean([r.metrics.mean_q for r in g.runs], axis=0).tolist() for g in groups]
    scale = scale_for(v for m in means for v in m)  # α = 0.001 reads -1.04, not -0.00
    start("Mean Q-value per action" + (f" ({scale.note})" if scale.note else ""))
    scaled = [[scale.scaled(v) for v in m] for m in means]
    plt.multiple_bar([a.title() for a in ACTION_NAMES], scaled, labels=labels)
    flat = [v for m in scaled for v in m]
    yticks, ylabels = round_ticks(min(min(flat, default=0.0), 0.0), max(max(flat, default=0.0), 0.0), height // 3)
    if yticks:
        plt.yticks(yticks, ylabels)
    out.append(plt.build())
    for name, label, kind in TABLE2_ROWS:
        start(label + (" (%)" if kind == "share" else ""))
        values = [(s.mean if s else 0.0) * (100 if kind == "share" else 1) for s in (g.stats[name] for g in groups)]
        plt.bar([str(i + 1) for i in range(len(groups))], values, orientation="horizontal", width=0.3)
        plt.plotsize(width, 4 + 2 * len(groups))
        out.append(plt.build())
    legend = "  ".join(f"{i + 1}: {label}" for i, label in enumerate(labels))
    text = "\n".join(out) + "\n" + legend + "\n"
    return text if color else _ANSI.sub("", text)


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
