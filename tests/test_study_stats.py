"""The study report's statistics: exact ties, tests independent of scipy's version, k > 2
conditions, order effects, who is analysed, and what the report and its figures say."""

from __future__ import annotations

import io
import itertools
import json
import os
import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from test_study_report import run_participants as run_study

from tui_irl.analysis import inference
from tui_irl.analysis.study_report import (
    METRICS,
    StudyReport,
    build_report,
    paired,
    sections,
    to_csv,
    to_json,
    to_markdown,
    write_figures,
)
from tui_irl.cli.main import main
from tui_irl.session.study import balanced_latin_square

from conftest import BASE, write_protocol

REPO = Path(__file__).resolve().parent.parent


def brute_signed_rank(diffs: list[Fraction]) -> float:
    """The exact two-sided signed-rank p-value by listing every sign pattern (zeros dropped, mean ranks)."""
    d = [x for x in diffs if x != 0]
    mags = sorted(abs(x) for x in d)
    rank = {m: Fraction(sum(i + 1 for i, v in enumerate(mags) if v == m), mags.count(m)) for m in set(mags)}
    ranks = [rank[abs(x)] for x in d]
    w = sum(r for r, x in zip(ranks, d, strict=True) if x > 0)
    lower = upper = 0
    for signs in itertools.product((False, True), repeat=len(d)):
        s = sum(r for r, positive in zip(ranks, signs, strict=True) if positive)
        lower += s <= w
        upper += s >= w
    return min(1.0, 2 * min(lower, upper) / 2 ** len(d))


# Thirtieths, as the success rate of 30 episodes: each pair's difference is a whole number of
# thirtieths, but floating point makes 3/30 both 0.1 and 0.09999999999999998.
A = [7, 8, 10, 20, 11, 9, 1, 14, 25, 13]
B = [4, 5, 7, 17, 5, 3, 2, 13, 26, 19]


# --- part 1: differences compared in exact terms ------------------------------------------------
def test_equal_differences_of_rates_tie_whatever_floating_point_made_of_them():
    x, y = [a / 30 for a in A], [b / 30 for b in B]
    assert len({repr(a - b) for a, b in zip(x, y, strict=True) if abs(a - b - 0.1) < 1e-9}) == 2  # the noise
    exact = brute_signed_rank([Fraction(a - b, 30) for a, b in zip(A, B, strict=True)])
    rates = paired("a", "b", "success_rate", x, y)
    assert rates.wilcoxon_p == pytest.approx(exact, rel=1e-12)
    # the average reward of the same episodes (10 per goal) has the same ranks, so the same p-value
    rewards = paired("a", "b", "avg_total_reward", [10 * a / 30 for a in A], [10 * b / 30 for b in B])
    assert rewards.wilcoxon_p == rates.wilcoxon_p
    assert rates.t_p == pytest.approx(stats.ttest_rel(x, y).pvalue, rel=1e-9)


def test_equal_differences_have_no_spread_so_no_t_test():
    x = [a / 30 for a in (7, 8, 10, 20)]
    y = [b / 30 for b in (4, 5, 7, 17)]  # every difference 3/30
    p = paired("a", "b", "success_rate", x, y)
    assert p.diff.sd == 0 and p.t_p is None and p.d_z is None
    assert p.wilcoxon_p == pytest.approx(brute_signed_rank([Fraction(3, 30)] * 4))


# --- part 2: the same p-value whatever scipy is installed -----------------------------------------
def test_the_signed_rank_test_without_ties_is_the_exact_one():
    rng = np.random.default_rng(7)
    for n in (5, 9, 14, 25):
        x, y = rng.normal(size=n), rng.normal(size=n)
        p = paired("a", "b", "avg_steps", x, y)
        assert p.wilcoxon_method == "exact"
        assert p.wilcoxon_p == pytest.approx(stats.wilcoxon(x, y, method="exact").pvalue, rel=1e-12)


def test_the_signed_rank_test_with_ties_and_zeros_is_the_count_of_sign_patterns():
    rng = np.random.default_rng(3)
    for n in (6, 9, 12):
        units = rng.integers(-3, 4, size=n)  # many ties, some zeros
        if not units.any():
            continue
        result = inference.signed_rank(units)
        assert result.n == int(np.count_nonzero(units))
        assert result.p == pytest.approx(brute_signed_rank([Fraction(int(u)) for u in units]), rel=1e-12)


def test_the_signed_rank_test_matches_the_textbook_table():
    # Tables of the signed-rank statistic T (the smaller rank sum): for n = 10 the two-sided 5 %
    # critical value is 8 — T = 8 is significant, T = 9 is not.
    def p_with_negative_ranks(negative: set[int]) -> float:
        return inference.signed_rank(np.array([-r if r in negative else r for r in range(1, 11)])).p

    assert p_with_negative_ranks({1, 2, 5}) <= 0.05 < p_with_negative_ranks({1, 2, 6})
    assert p_with_negative_ranks({1, 2, 5}) == pytest.approx(
        brute_signed_rank([Fraction(-r if r in {1, 2, 5} else r) for r in range(1, 11)]), rel=1e-12)


def test_above_the_exact_range_the_normal_approximation_with_continuity_correction():
    rng = np.random.default_rng(11)
    n = inference.EXACT_MAX_N + 1
    x, y = rng.normal(size=n) + 0.1, rng.normal(size=n)
    p = paired("a", "b", "avg_steps", x, y)
    assert p.wilcoxon_method == "normal"
    ref = stats.wilcoxon(x, y, method="approx", correction=True).pvalue
    assert p.wilcoxon_p == pytest.approx(ref, rel=1e-9)
    # and at the edge of the exact range the two agree closely
    d = rng.integers(-40, 41, size=inference.EXACT_MAX_N)
    exact = inference.signed_rank(d)
    ties = np.unique(np.abs(d[d != 0]), return_counts=True)[1]
    m = exact.n
    var = m * (m + 1) * (2 * m + 1) / 24 - float(np.sum(ties**3 - ties)) / 48
    z = (abs(exact.w_plus - m * (m + 1) / 4) - 0.5) / np.sqrt(var)
    assert exact.method == "exact" and exact.p == pytest.approx(2 * stats.norm.sf(z), abs=2e-3)


def small_report(k: int = 3, n: int = 8, *, correction: str = "holm") -> StudyReport:
    """A report of ``n`` people and ``k`` conditions with rates in thirtieths (ties and float noise)."""
    conds = [chr(ord("a") + i) for i in range(k)]
    rep = StudyReport(name="demo", folder=Path("studies/demo"), conditions=conds,
                      questions=[{"text": "How well?", "low": 1, "high": 7}], correction=correction,
                      order_method="latin")
    rows = balanced_latin_square(k)
    for i in range(n):
        p = f"p{i}"
        rep.participants.append(p)
        rep.kinds[p] = "person"
        rep.orders[p] = [conds[j] for j in rows[i % len(rows)]]
        rep.positions[p] = {c: at for at, c in enumerate(rep.orders[p], start=1)}
        rep.values[p] = {}
        for j, c in enumerate(conds):
            goals = (7 * i + 5 * j * (i % 3) + j) % 30
            rep.values[p][c] = {m: None for m, _ in METRICS}
            rep.values[p][c].update(success_rate=goals / 30, avg_total_reward=10 * goals / 30,
                                    avg_steps=5 + (i * j) % 4 / 3, exploration_rate=(i + 2 * j) % 7 / 21,
                                    feedback=float(10 + (i + j) % 5), reject_share_of_decisions=((i * 3 + j) % 11) / 22,
                                    reject_share_of_feedback=((i * 5 + j) % 11) / 11)
        rep.answers[p] = {c: [1 + (i + j) % 7] for j, c in enumerate(conds)}
    return rep


FLOOR_PYTHON = os.environ.get("TUI_IRL_FLOOR_PYTHON", "/tmp/tui-irl-scipy-floor/bin/python")
"""A Python with the floor scipy (1.10) and numpy below 2, made by hand:
``python -m venv /tmp/tui-irl-scipy-floor && /tmp/tui-irl-scipy-floor/bin/pip install 'scipy==1.10.1' 'numpy<2' gymnasium``."""

_FLOOR_SCRIPT = """
import json, sys
from pathlib import Path
from tui_irl.analysis.study_report import StudyReport, to_dict
import scipy
data = json.load(sys.stdin)
rep = StudyReport(name="demo", folder=Path("studies/demo"), conditions=data["conditions"], questions=[],
                  correction="holm", order_method="latin")
for key in ("participants", "kinds", "orders", "positions", "values"):
    setattr(rep, key, data[key])
out = to_dict(rep)
print(json.dumps({"scipy": scipy.__version__, "paired": out["paired"], "omnibus": out["omnibus"],
                  "order_tests": out["order_tests"]}))
"""


@pytest.mark.skipif(not Path(FLOOR_PYTHON).exists(), reason="no Python with the floor scipy ($TUI_IRL_FLOOR_PYTHON)")
def test_the_report_gives_the_same_p_values_with_the_floor_scipy():
    rep = small_report(k=3, n=13)
    data = {"conditions": rep.conditions, "participants": rep.participants, "kinds": rep.kinds,
            "orders": rep.orders, "positions": rep.positions, "values": rep.values}
    done = subprocess.run([FLOOR_PYTHON, "-c", _FLOOR_SCRIPT], input=json.dumps(data), capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0, done.stderr
    floor = json.loads(done.stdout)
    assert floor["scipy"].startswith("1.10")
    here = json.loads(to_json(rep))
    for key in ("wilcoxon_p", "wilcoxon_p_adjusted"):
        assert [p[key] for p in floor["paired"]] == [p[key] for p in here["paired"]]
    for key in ("t_p", "t_p_adjusted", "d_z_ci_low"):
        assert [p[key] for p in floor["paired"]] == pytest.approx([p[key] for p in here["paired"]], rel=1e-12)
    for key in ("omnibus", "order_tests"):
        assert [t["p"] for t in floor[key]] == pytest.approx([t["p"] for t in here[key]], rel=1e-12)


# --- part 3: computed once for every format ------------------------------------------------------
def test_the_statistics_are_computed_once_for_every_format(monkeypatch, tmp_path):
    from rich.console import Console

    from tui_irl.cli.study import report_tables

    calls = []
    real = inference.signed_rank
    monkeypatch.setattr(inference, "signed_rank", lambda d: calls.append(1) or real(d))
    rep = small_report(k=4, n=10)
    to_markdown(rep)
    to_json(rep)
    to_csv(rep)
    for table in report_tables(rep):
        Console(file=io.StringIO()).print(table)
    write_figures(rep, tmp_path)
    assert len(rep.pairs()) == 6 * len(METRICS)
    assert len(calls) == 6 * (len(METRICS) - 1)  # once per pair and metric; no response times, no test


# --- part 4: more than two conditions ------------------------------------------------------------
def test_the_friedman_test_is_the_textbook_one_with_ties():
    rng = np.random.default_rng(5)
    table = rng.integers(0, 4, size=(9, 4))  # ties within rows
    result = inference.friedman(table)
    ref = stats.friedmanchisquare(*table.T)
    assert (result.chi2, result.df) == (pytest.approx(ref.statistic, rel=1e-12), 3)
    assert result.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert inference.friedman(np.ones((5, 3), dtype=int)) is None  # every row tied


def test_holm_and_bonferroni_corrections():
    ps = [0.01, 0.04, None, 0.03]
    # Holm: sorted 0.01, 0.03, 0.04 times 3, 2, 1 → 0.03, 0.06, 0.04, made non-decreasing → 0.06
    assert inference.adjust(ps, "holm") == pytest.approx([0.03, 0.06, None, 0.06])
    assert inference.adjust(ps, "bonferroni") == pytest.approx([0.03, 0.12, None, 0.09])
    assert inference.adjust(ps, "none") == ps
    assert inference.adjust([0.6, 0.5], "holm") == [1.0, 1.0]


@pytest.mark.parametrize("correction", ["holm", "bonferroni", "none"])
def test_three_conditions_have_an_omnibus_test_and_corrected_pairwise_tests(correction):
    rep = small_report(k=3, n=8, correction=correction)
    for t in rep.omnibus():
        if t.result is None:
            continue
        table = [[rep.values[p][c][t.metric] for c in rep.conditions] for p in rep.participants]
        units, _ = inference.exact_units(table)
        ref = stats.friedmanchisquare(*np.asarray(units).T)
        assert (t.n, t.result.df) == (8, 2) and t.result.chi2 == pytest.approx(ref.statistic, rel=1e-12)
    by_metric: dict[str, list] = {}
    for pr in rep.pairs():
        by_metric.setdefault(pr.metric, []).append(pr)
    for prs in by_metric.values():
        assert [p.wilcoxon_p_adjusted for p in prs] == inference.adjust([p.wilcoxon_p for p in prs], correction)
        assert [p.t_p_adjusted for p in prs] == inference.adjust([p.t_p for p in prs], correction)
    titles = [s[0] for s in sections(rep)]
    assert any(t.startswith("Across the 3 conditions") and "Friedman" in t for t in titles)
    paired_title, headers = next((s[0], s[1]) for s in sections(rep) if s[0].startswith("Paired"))
    name = {"holm": "Holm", "bonferroni": "Bonferroni"}.get(correction)
    if name:
        assert f"{name}-corrected over the 3 pairs" in paired_title and f"Wilcoxon p ({name})" in headers
    else:
        assert "uncorrected" in paired_title and "Wilcoxon p" in headers
    data = json.loads(to_json(rep))
    assert data["correction"] == correction and data["omnibus"][0]["test"] == "friedman"


def test_the_effect_size_has_its_interval():
    rep = small_report(k=2, n=8)
    pr = next(p for p in rep.pairs() if p.metric == "avg_steps")
    half = stats.norm.ppf(0.975) * np.sqrt((1 + pr.d_z**2 / 2) / pr.diff.n)
    assert (pr.dz_low, pr.dz_high) == pytest.approx((pr.d_z - half, pr.d_z + half), rel=1e-12)
    notes = next(s[3] for s in sections(rep) if s[0].startswith("Paired"))
    assert any(inference.DZ_METHOD in n and "Wilcoxon signed-rank" in n for n in notes)


def test_order_effects_are_tested_across_positions():
    rep = small_report(k=3, n=12)
    for t in rep.order_tests():
        if t.result is None:
            continue
        table = [[rep._at(p, pos, t.metric) for pos in (1, 2, 3)] for p in rep.participants]
        ref = stats.friedmanchisquare(*np.asarray(inference.exact_units(table)[0]).T)
        assert t.result.p == pytest.approx(ref.pvalue, rel=1e-12)
    order = next(s for s in sections(rep) if s[0].startswith("Order effects"))
    assert order[1][-1] == "Friedman p" and all(row[-1].endswith("(n=12)") for row in order[2])


def test_participants_who_do_not_fill_whole_latin_square_cycles_are_warned_of():
    assert small_report(k=3, n=12).balance() is None  # two whole cycles of 6 orders
    rep = small_report(k=3, n=13)
    assert rep.first_positions() == {"a": 5, "b": 4, "c": 4}
    assert "first positions a 5, b 4, c 4" in rep.balance()
    order = next(s for s in sections(rep) if s[0].startswith("Order effects"))
    assert any("Latin square" in note for note in order[3])
    assert small_report(k=2, n=4).balance() is None and "Latin square" in small_report(k=2, n=5).balance()


THREE = BASE.format(episodes=2).replace("[[questions]]", """[[conditions]]
name = "c"
preset = "fast"
epsilon = 0.5
episodes = 2
max_steps = 20

[[questions]]""") + """
[[questions]]
text = "How hard?"
scale = [1, 5]
"""
"""Three conditions; questions on a scale of 1 to 7 and of 1 to 5."""


def answers(i: int, pid: str, entry: dict) -> list[int | None]:
    """A person's answers to the two questions of :data:`THREE`; a simulated participant's none."""
    return [None, None] if pid.startswith("sim") else [1 + (i + entry["position"] + q) % 5 for q in range(2)]


def run_participants(proto: Path, studies: Path, people: dict[str, bool]) -> Path:
    return run_study(proto, studies, people, answers)


def test_the_command_warns_of_an_unbalanced_order_and_names_each_questions_scale(tmp_path, capsys):
    folder = run_participants(write_protocol(tmp_path, THREE), tmp_path / "studies", {f"p{i}": False for i in range(4)})
    capsys.readouterr()
    assert main(["study", "report", str(folder), "--format", "md"]) == 0
    out, err = capsys.readouterr()
    assert "do not fill whole cycles of the balanced Latin square (6 orders for 3 conditions)" in err
    firsts = [row[0] for row in balanced_latin_square(3)[:4]]  # the first four participants' orders
    split = ", ".join(f"{c} {firsts.count(i)}" for i, c in enumerate("abc"))
    assert "4 people do not fill whole cycles" in err and f"first positions {split}" in err
    assert f"first positions {split}" in out
    assert "## Across the 3 conditions — 4 people" in out
    rows = [line for line in out.splitlines() if line.startswith("| How ")]
    assert {r.split(" | ")[1] for r in rows if r.startswith("| How well?")} == {"1–7"}
    assert {r.split(" | ")[1] for r in rows if r.startswith("| How hard?")} == {"1–5"}
    assert "scale 1–7)" not in out


# --- part 6: people and simulated participants ---------------------------------------------------
def test_people_are_analysed_apart_from_simulated_participants(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    folder = run_participants(write_protocol(tmp_path, THREE), tmp_path / "studies",
                              {"sim1": True, "p1": False, "sim2": True})
    rep = build_report(folder)
    assert rep.selection == "people" and rep.participants == ["p1"] and rep.left_out == {"simulated": 2}
    assert all(title.split(" — ")[1].startswith("1 person") for title, *_ in sections(rep))
    assert "2 simulated participants of the study left out" in " ".join(sections(rep)[0][3])
    everyone = build_report(folder, participants="all")
    assert everyone.participants == ["sim1", "p1", "sim2"]
    assert all("3 participants (1 person, 2 simulated)" in title for title, *_ in sections(everyone))
    assert build_report(folder, participants="simulated").participants == ["sim1", "sim2"]
    capsys.readouterr()
    assert main(["study", "report", str(folder), "--format", "csv", "--participants", "simulated"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0].endswith(",participants") and all(r.endswith(",simulated") for r in rows[1:])
    assert main(["study", "report", str(folder), "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["selection"] == "people" and data["participants"] == ["p1"] and list(data["values"]) == ["p1"]
    assert main(["study", "status", str(folder)]) == 0
    status = capsys.readouterr().out
    assert [line.split()[2] for line in status.splitlines() if line.strip()[:1].isdigit() and " → " in line] == [
        "simulated", "person", "simulated"]
    assert "1 person, 2 simulated" in status


def test_a_study_of_simulated_participants_only_asked_for_people_is_one_line(tmp_path, capsys):
    folder = run_participants(write_protocol(tmp_path, THREE), tmp_path / "studies", {"sim1": True})
    capsys.readouterr()
    assert main(["study", "report", str(folder), "--participants", "people"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no person has completed a condition" in err and "--participants" in err
    rep = build_report(folder)  # by default, a study without a person: its simulated participants, said so
    assert rep.selection == "simulated" and "no person" in " ".join(sections(rep)[0][3])


# --- part 7: what the report says -----------------------------------------------------------------
def test_each_metric_has_its_own_n_and_empty_rows_are_left_out_with_a_note():
    rep = small_report(k=2, n=3)
    rep.values["p1"]["a"]["mean_response_ms"] = 812.5  # one person's response times, in one condition
    rep.answers = {}  # nobody answered
    per = sections(rep)[0]
    response = next(r for r in per[2] if r[0] == "mean response (ms)")
    success = next(r for r in per[2] if r[0] == "success rate")
    assert per[1] == ["metric", "a", "b"] and response[1].endswith("(n=1)") and response[2] == "—"
    assert all(cell.endswith("(n=3)") for cell in success[1:])
    pairs = next(s for s in sections(rep) if s[0].startswith("Paired"))
    assert "mean response (ms)" not in [r[1] for r in pairs[2]]
    assert any("no participant with both conditions: a − b mean response (ms)" in n for n in pairs[3])
    questions = next(s for s in sections(rep) if s[0].startswith("Questionnaire"))
    assert questions[2] == [] and any("no answers: How well? (a, b)" in n for n in questions[3])
    md = to_markdown(rep)
    assert "| 0 |" not in md and "Left out, no answers: How well? (a, b)." in md


def test_the_help_of_study_report_shows_a_plain_per_cent(capsys):
    with pytest.raises(SystemExit):
        main(["study", "report", "--help"])
    out = capsys.readouterr().out
    assert "95 % t-interval" in out and "%%" not in out


def test_the_figures_keep_their_text_label_their_axes_and_draw_no_one_point_panel(tmp_path):
    from PIL import Image

    rep = small_report(k=2, n=3)
    rep.values["p1"]["a"]["mean_response_ms"] = 812.5  # a mean at one point only
    written = write_figures(rep, tmp_path)
    svg = (tmp_path / "study_metrics.svg").read_text(encoding="utf-8")
    assert svg.count("<text") > 20  # text as text, not glyph paths
    for label in ("per cent of episodes", "reward per episode", "steps per episode", "condition"):
        assert label in svg
    assert "not drawn (a mean at one point or none): mean response (ms)" in svg
    assert ">ms<" not in svg  # no panel for it
    with Image.open(tmp_path / "order_effects.png") as png:
        assert round(png.info["dpi"][0]) == 150
    assert {p.name for p in written} == {"study_metrics.png", "study_metrics.svg", "order_effects.png",
                                         "order_effects.svg"}


def test_shares_are_drawn_in_per_cent_as_the_tables_give_them(tmp_path, monkeypatch):
    import matplotlib.axes

    calls: list[tuple] = []
    real = matplotlib.axes.Axes.errorbar

    def spy(self, x, y, *args, **kwargs):
        calls.append((self, list(y)))
        return real(self, x, y, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "errorbar", spy)
    rep = small_report(k=2, n=4)
    write_figures(rep, tmp_path)
    drawn = {ax.get_title(): y for ax, y in calls[: len(calls) // 2]}  # study_metrics, then order_effects
    per = rep.per_condition()
    assert drawn["success rate"][:2] == pytest.approx([100 * per[c]["success_rate"].mean for c in rep.conditions])
    assert drawn["feedback given"][:2] == pytest.approx([per[c]["feedback"].mean for c in rep.conditions])
