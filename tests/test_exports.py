"""Exports for analysis: self-contained CSV rows with units, run labels, SVG text, small multiples."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import re

import pytest

from tui_irl.analysis.compare import ROWS, UNITS, compare, layout_name, run_name
from tui_irl.analysis.export import CSV_COLUMNS, to_csv, to_json, to_markdown
from tui_irl.analysis.sweep import sweep
from tui_irl.core.layout import Layout, load_layout
from tui_irl.session import SessionConfig

TEACHERS = ("none", "oracle", "noisy:0.1", "noisy:0.2", "noisy:0.3", "noisy:0.4")


@pytest.fixture(scope="module")
def six_groups():
    """Six configurations (one per teacher) of two seeds each, by the vectorised engine."""
    configs = [SessionConfig(algo="sarsa", teacher=t, alpha=0.5, gamma=0.9, epsilon=0.3, epsilon_decay=0.95,
                             epsilon_min=0.05, max_steps=40, episodes=12, preset="fast", layout=load_layout("shelves-6x6"))
               for t in TEACHERS]
    runs, _ = sweep(configs, [3, 4])
    return runs


def _rows(groups):
    return list(csv.DictReader(io.StringIO(to_csv(groups))))


def test_csv_rows_carry_every_hyperparameter_of_their_run(six_groups):
    rows = _rows(compare(six_groups))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == len(six_groups) * len(ROWS)
    for row in rows:
        assert (row["algo"], row["preset"], row["layout"]) == ("sarsa", "fast", "shelves-6x6")
        assert (float(row["alpha"]), float(row["gamma"]), float(row["epsilon"])) == (0.5, 0.9, 0.3)
        assert (float(row["epsilon_decay"]), float(row["epsilon_min"]), int(row["max_steps"])) == (0.95, 0.05, 40)
        assert row["seed"] in ("3", "4") and row["teacher"] in TEACHERS


def test_csv_and_json_say_the_unit_of_every_value(six_groups):
    groups = compare(six_groups)
    rows = _rows(groups)
    units = {r["metric"]: r["unit"] for r in rows}
    assert units == UNITS
    for name in ("success_rate", "exploration_rate", "hazard_rate", "timeout_rate", "reject_share_of_decisions",
                 "reject_share_of_feedback", "policy_expected_success"):
        assert units[name] == "fraction"
        values = [r["value"] for r in rows if r["metric"] == name and r["value"] != ""]
        assert values and all(0.0 <= float(v) <= 1.0 for v in values)
    # without a teacher no feedback is given, so there is no share of it
    assert {r["value"] for r in rows if r["metric"] == "reject_share_of_feedback" and r["teacher"] == "none"} == {""}
    assert (units["avg_steps"], units["mean_response_ms"], units["avg_total_reward"]) == ("steps", "ms", "reward")
    doc = json.loads(to_json(groups, group_by=("teacher",), seed=0))
    assert doc["units"] == {name: UNITS[name] for name, _, _ in ROWS}


def test_layout_names():
    assert layout_name(Layout()) == "paper"
    assert layout_name(load_layout("aisle-5x8")) == "aisle-5x8"
    a = layout_name(Layout(rows=3, cols=3, goal=(0, 2), hazards=((2, 2),)))
    b = layout_name(Layout(rows=3, cols=3, goal=(0, 2), hazards=((1, 2),)))
    assert re.fullmatch(r"custom-3x3-[0-9a-f]{8}", a) and a != b


def test_no_preset_is_an_empty_cell():
    runs, _ = sweep([SessionConfig(episodes=3, alpha=0.5)], [0])
    rows = _rows(compare(runs))
    assert {r["preset"] for r in rows} == {""} and {r["layout"] for r in rows} == {"paper"}


def test_group_by_session_labels_name_the_run(six_groups):
    groups = compare(six_groups, ())
    labels = [g.label for g in groups]
    assert labels[0] == "SARSA · replace · none · seed 3"
    assert labels[-1] == "SARSA · replace · noisy:0.4 · seed 4"
    assert len(set(labels)) == len(labels)
    md = to_markdown(groups).splitlines()[0]
    assert "SARSA · replace · oracle · seed 4 (n=1, no interval)" in md


def test_group_by_session_tells_alike_runs_apart_by_their_file(six_groups):
    a = dataclasses.replace(six_groups[0], label="20261212T050359Z-sarsa-s3")
    b = dataclasses.replace(six_groups[0], label="20261212T060000Z-sarsa-s3")
    labels = [g.label for g in compare([a, b], ())]
    assert labels == ["SARSA · replace · none · seed 3 (20261212T050359Z-sarsa-s3)",
                      "SARSA · replace · none · seed 3 (20261212T060000Z-sarsa-s3)"]


def test_run_name_includes_the_sessions_name():
    assert run_name(SessionConfig(algo="q", mode="veto", teacher="oracle", seed=2, name="pilot")) == \
        "Q-learning · veto · oracle · seed 2 · pilot"


# --- figures ------------------------------------------------------------------------------------


def _visible_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def test_six_groups_are_drawn_as_small_multiples(six_groups):
    from tui_irl.analysis.figures import figures

    groups = compare(six_groups, ("teacher",))
    figs = figures(groups)
    for name in ("steps_per_episode", "reward_per_episode", "mean_q_per_action"):
        axes = _visible_axes(figs[name])
        assert [ax.get_title() for ax in axes] == [f"{g.label} (n=2)" for g in groups], name
        assert all(ax.get_legend() is None for ax in axes)
    metrics = _visible_axes(figs["metrics"])
    assert [t.get_text() for t in metrics[0].get_yticklabels()] == [f"{g.label} (n=2)" for g in groups]


def test_five_groups_share_one_plot_with_a_legend(six_groups):
    from tui_irl.analysis.figures import figures

    groups = compare(six_groups[:10], ("teacher",))
    assert len(groups) == 5
    figs = figures(groups)
    (ax,) = _visible_axes(figs["steps_per_episode"])
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [f"{g.label} (n=2)" for g in groups]


def test_svg_figures_keep_their_text_as_text(six_groups, tmp_path):
    from tui_irl.analysis.figures import write_figures

    groups = compare(six_groups, ())
    write_figures(groups, tmp_path)
    svg = (tmp_path / "steps_per_episode.svg").read_text()
    texts = re.findall(r"<text[^>]*>([^<]*)</text>", svg)
    assert "Steps per episode" in texts and "episode" in texts
    assert "SARSA · replace · oracle · seed 3 (n=1)" in texts
    assert "<path id=\"DejaVuSans" not in svg  # no glyph outlines
    metrics = (tmp_path / "metrics.svg").read_text()
    assert "Success rate" in re.findall(r"<text[^>]*>([^<]*)</text>", metrics)


@pytest.fixture(scope="module")
def three_sizes():
    """Groups of 30, 2 and 1 runs: the percentile bootstrap, the t-interval and no interval."""
    runs = []
    for teacher, seeds in (("oracle", range(30)), ("none", range(2)), ("noisy:0.2", range(1))):
        runs += sweep([SessionConfig(teacher=teacher, alpha=0.5, episodes=8, max_steps=30)], list(seeds))[0]
    return compare(runs)


METHODS = (("bootstrap", "percentile bootstrap"), ("t", "t-interval"), (None, "no interval"))


def test_every_output_names_the_interval_method(three_sizes):
    from rich.console import Console

    from tui_irl.app.term import comparison_table

    groups = three_sizes
    assert [g.n for g in groups] == [30, 2, 1]
    md = to_markdown(groups)
    header = md.splitlines()[0]
    doc = json.loads(to_json(groups, group_by=("teacher",), seed=0))
    rows = _rows(groups)
    out = Console(record=True, width=220)
    out.print(comparison_table(groups))
    table = out.export_text()
    for g, jg, (code, label) in zip(groups, doc["groups"], METHODS, strict=True):
        assert f"(n={g.n}, {label})" in header
        assert f"(n={g.n}, {label})" in table
        for name, st in g.stats.items():
            if st is None:
                continue
            assert st.interval == code and jg["stats"][name]["interval"] == code
            assert (jg["stats"][name]["ci_low"], jg["stats"][name]["ci_high"]) == (st.ci_low, st.ci_high)
            for row in (r for r in rows if r["group"] == g.label and r["metric"] == name):
                if code is None:
                    assert (row["interval"], row["ci_low"], row["ci_high"]) == ("", "", "")
                else:
                    assert (row["interval"], float(row["ci_low"]), float(row["ci_high"])) == (code, st.ci_low,
                                                                                             st.ci_high)
    assert doc["groups"][2]["stats"]["avg_steps"]["ci_low"] is None
    assert set(doc["intervals"]) == {"level", "t", "bootstrap", "none"}
    assert "t-interval below 30 runs, percentile bootstrap from 30, none for one run" in md
    assert "t-interval below 30 runs, percentile bootstrap from 30, none for one run" in table


def test_a_cell_over_fewer_runs_than_its_column_names_its_own():
    from tui_irl.analysis.export import cell
    from tui_irl.analysis.stats import describe

    assert cell(describe([1.0, 2.0, 4.0]), "number", n=30).endswith("(n=3, t-interval)")
    assert cell(describe([0.5]), "share", n=2) == "50.0 % (n=1, no interval)"
    assert "(n=" not in cell(describe([1.0, 2.0, 4.0]), "number", n=3)
