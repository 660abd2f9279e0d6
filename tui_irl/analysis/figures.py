"""The study's figures as PNG and SVG files, for papers: matplotlib, imported only when used.

* ``steps_per_episode`` — steps per episode (Fig. 5);
* ``reward_per_episode`` — the running mean of the total reward per episode (Fig. 6);
* ``mean_q_per_action`` — mean Q-value of each action over all states (Fig. 7);
* ``metrics`` — the Table 2 metrics as bars with their 95 % bootstrap intervals (Fig. 8).

A group's curve is the mean over its runs, episode by episode (over the runs that reached that
episode), with a band of ± one standard deviation.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from tui_irl.analysis.compare import TABLE2_ROWS, Group
from tui_irl.analysis.export import write_atomic
from tui_irl.analysis.metrics import running_mean
from tui_irl.core.env import ACTION_NAMES
from tui_irl.errors import UserError

NAMES = ("steps_per_episode", "reward_per_episode", "mean_q_per_action", "metrics")


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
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


def figures(groups: list[Group]) -> dict[str, object]:
    """The four figures (matplotlib Figure objects), by name."""
    plt = _pyplot()
    out = {}
    for name, title, ylabel, series_of in (
        ("steps_per_episode", "Steps per episode", "steps",
         lambda r: r.metrics.steps_per_episode),
        ("reward_per_episode", "Average total reward per episode (running mean of 10)", "total reward",
         lambda r: running_mean(r.metrics.reward_per_episode).tolist()),
    ):
        fig, ax = plt.subplots(figsize=(7, 4))
        for g in groups:
            x, mean, std = curve([series_of(r) for r in g.runs])
            line, = ax.plot(x, mean, label=f"{g.label} (n={g.n})", linewidth=1.4)
            if g.n > 1:
                low = np.maximum(mean - std, 0) if name == "steps_per_episode" else mean - std
                ax.fill_between(x, low, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
        ax.set(title=title, xlabel="episode", ylabel=ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
        fig.tight_layout()
        out[name] = fig

    fig, ax = plt.subplots(figsize=(7, 4))
    width = 0.8 / max(1, len(groups))
    positions = np.arange(4)
    for i, g in enumerate(groups):
        q = np.array([r.metrics.mean_q for r in g.runs])
        ax.bar(positions + (i - (len(groups) - 1) / 2) * width, q.mean(axis=0), width,
               yerr=q.std(axis=0) if g.n > 1 else None, capsize=3, label=f"{g.label} (n={g.n})")
    ax.set_xticks(positions, [a.title() for a in ACTION_NAMES])
    ax.axhline(0, color="black", linewidth=0.6)
    ax.set(title="Mean Q-value per action", xlabel="action", ylabel="mean Q over all states")
    ax.legend(fontsize="small")
    fig.tight_layout()
    out["mean_q_per_action"] = fig

    fig, axes = plt.subplots(1, 4, figsize=(12, 3.6))
    for ax, (name, label, kind) in zip(axes, TABLE2_ROWS, strict=True):
        scale = 100.0 if kind == "share" else 1.0
        for i, g in enumerate(groups):
            st = g.stats[name]
            if st is None:
                continue
            err = [[(st.mean - st.ci_low) * scale], [(st.ci_high - st.mean) * scale]] if st.n > 1 else None
            ax.bar(i, st.mean * scale, yerr=err, capsize=4, color=f"C{i}", label=g.label)
        ax.set_title(label, fontsize="medium")
        ax.set_xticks(range(len(groups)), [str(i + 1) for i in range(len(groups))])
        ax.set_ylabel("%" if kind == "share" else "")
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, [f"{i + 1}: {lab}" for i, lab in enumerate(labels)], loc="lower center",
               ncol=min(4, len(labels)), fontsize="small")
    fig.suptitle("Performance metrics (mean, 95 % bootstrap interval)")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    out["metrics"] = fig
    return out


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
            fig.savefig(buf, format=ext, dpi=150)
            path = folder / f"{name}.{ext}"
            write_atomic(path, buf.getvalue(), force=force)
            written.append(path)
        plt.close(fig)
    return written
