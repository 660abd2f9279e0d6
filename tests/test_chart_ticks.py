"""Chart axes: whole episodes on an episode axis, round values on a value axis, one unit of Q."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from tui_irl.analysis.compare import compare, run_from_log
from tui_irl.app.app import make_replay_app
from tui_irl.app.charts import MeanQChart, RewardChart
from tui_irl.app.numbers import episode_ticks, round_ticks, scale_for
from tui_irl.app.panels import QTable
from tui_irl.cli.charts import render_charts
from tui_irl.session import SessionConfig, read_log

from conftest import run_logged, run_until


def axis_labels(chart_text: str) -> tuple[list[str], list[str]]:
    """The y tick labels (left of ``┤``) and the x tick labels (the line under ``└``) of a chart."""
    lines = chart_text.splitlines()
    ys = [line.split("┤")[0].strip() for line in lines if "┤" in line]
    xs = []
    for i, line in enumerate(lines[:-1]):
        if "└" in line:
            xs = lines[i + 1].split()
    return [y for y in ys if y], xs


def is_round_axis(labels: list[str]) -> bool:
    """Evenly spaced values, none of them a negative zero."""
    if any(re.fullmatch(r"-0(\.0*)?", t) for t in labels):
        return False
    values = [float(t) for t in labels]
    steps = {round(b - a, 9) for a, b in zip(values, values[1:], strict=False)}
    return len(steps) <= 1


@pytest.mark.parametrize(("low", "high", "count"), [(-10.5, 11.0, 5), (-0.0042, 0.0007, 4), (0, 7, 10),
                                                     (-1.31, 0.06, 5), (3.2e-9, 9.9e-9, 3), (-2e300, 1e300, 4)])
def test_round_ticks_are_multiples_of_one_round_step_inside_the_range(low, high, count):
    ticks, labels = round_ticks(low, high, count)
    assert 2 <= len(ticks) <= max(count + 1, 6) and len(labels) == len(ticks)
    step = ticks[1] - ticks[0]
    mantissa = step / 10 ** math.floor(math.log10(step))
    assert min(abs(mantissa - m) for m in (1, 2, 5, 10)) < 1e-6
    assert all(low <= t <= high for t in ticks)
    assert all(t != "-0" and not t.startswith("-0.0") or float(t) != 0 for t in labels)
    assert [float(t) for t in labels] == pytest.approx(ticks, rel=1e-2, abs=step / 100)


def test_round_ticks_of_an_empty_or_infinite_range_are_none():
    assert round_ticks(1.0, 1.0, 4) == ([], []) and round_ticks(-1e308, 1e308, 4) == ([], [])
    assert round_ticks(float("nan"), 1.0, 4) == ([], [])


def test_episode_ticks_are_whole_and_end_near_the_axis_end():
    for episodes in (1, 5, 37, 100, 999, 10**6):
        for width in (20, 46, 100):
            ticks = episode_ticks(episodes, width)
            assert ticks[0] == 1 and all(isinstance(t, int) for t in ticks)
            assert ticks == sorted(set(ticks)) and ticks[-1] <= max(episodes, 10)


def test_printed_comparison_charts_have_whole_episodes_and_round_mean_q(sessions):
    runs = [run_from_log(read_log(run_logged(SessionConfig(alpha=0.001, episodes=100, seed=s), sessions)))
            for s in range(2)]
    text = render_charts(compare(runs), width=100, color=False)
    charts = text.split("\n\n")
    for chart in charts[:2]:  # steps and reward per episode
        _, xs = axis_labels(chart)
        assert xs[0] == "1" and all(t.isdigit() for t in xs), xs  # not 1.0, 25.8, …
    meanq = next(c for c in charts if "Mean Q-value per action" in c)
    means = np.mean([r.metrics.mean_q for r in runs], axis=0)
    note = scale_for(means).note
    assert note and f"Mean Q-value per action ({note})" in meanq
    ys, _ = axis_labels(meanq)
    assert ys and is_round_axis(ys), ys


async def test_the_board_charts_have_round_value_ticks_and_the_tables_unit(sessions):
    log = read_log(run_logged(SessionConfig(alpha=0.001, episodes=6, seed=2, teacher="oracle"), sessions))
    app = make_replay_app(log)
    async with app.run_test(size=(140, 45)) as pilot:
        screen = app.main_screen
        tl = screen.timeline
        # A moment where the table's largest value and the mean Q per action differ in scale.
        where = next(p for p in range(1, len(tl) + 1) if tl.n_episodes(p)
                     and scale_for(tl.q_at(p).ravel()) != scale_for(tl.q_at(p).mean(axis=0)))
        screen.move_to(where)
        screen.refresh_charts()
        meanq, reward = screen.query_one(MeanQChart), screen.query_one(RewardChart)
        text = lambda chart: "\n".join(s.text for s in chart._lines)  # noqa: E731
        await run_until(pilot, lambda: "┤" in text(meanq) and "┤" in text(reward))
        unit = screen.query_one(QTable).state.scale.note
        assert unit and f"Mean Q per action ({unit})" in text(meanq)  # the table's ×10⁻³, not ×10⁻⁶
        for chart in (meanq, reward):
            ys, _ = axis_labels(text(chart))
            assert len(ys) >= 2 and is_round_axis(ys), ys


def test_the_headless_summary_names_the_factor_of_its_mean_q(tmp_path):
    from test_output_formats import cli, summary_cells

    args = ["train", "--headless", "--preset", "paper-q", "--teacher", "oracle", "--episodes", "5", "--seed", "2",
            "--no-log"]
    table, done = cli(*args, cwd=tmp_path), cli(*args, "--format", "json", cwd=tmp_path)
    assert table.returncode == done.returncode == 0, table.stderr
    means = json.loads(done.stdout)["mean_q"]
    scale = scale_for(means)
    assert scale.note  # α = 0.001: a thousandth or less
    (label, value), = [(k, v) for k, v in summary_cells(table.stdout).items() if k.startswith("Mean Q")]
    assert label == f"Mean Q (up, down, left, right), {scale.note}"  # not four decimals of the raw value
    shown = [float(v) for v in value.split(", ")]
    assert shown == pytest.approx([scale.scaled(v) for v in means], abs=0.005)
    assert all(len(line) <= 80 for line in table.stdout.splitlines())
