"""The study report: its statistics against scipy on known data, and what it reads from a study."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tui_irl.analysis.metrics import session_metrics
from tui_irl.analysis.study_report import Summary, build_report, paired, t_interval, to_csv, to_markdown
from tui_irl.cli import main
from tui_irl.session import Session, open_log, read_log
from tui_irl.session.study import Study, load_protocol

from conftest import BASE, write_protocol

X = np.array([0.61, 0.72, 0.55, 0.80, 0.66, 0.70, 0.59, 0.77])
Y = np.array([0.52, 0.70, 0.58, 0.61, 0.60, 0.49, 0.58, 0.62])


def test_the_t_interval_is_scipys_and_the_textbook_one():
    lo, hi = t_interval([1, 2, 3, 4, 5])
    half = 2.7764451051977987 * math.sqrt(2.5) / math.sqrt(5)  # t(0.975, 4) · sd / √n
    assert (lo, hi) == pytest.approx((3 - half, 3 + half), rel=1e-12)
    ref = stats.t.interval(0.95, len(X) - 1, loc=X.mean(), scale=stats.sem(X))
    assert t_interval(X) == pytest.approx(ref, rel=1e-12)
    assert t_interval([4.0]) is None
    s = Summary.of([1.0, None, 3.0])  # missing values are left out
    assert (s.n, s.mean, s.sd) == (2, 2.0, pytest.approx(math.sqrt(2)))


def test_paired_comparisons_are_scipys_wilcoxon_and_paired_t_with_cohens_dz():
    p = paired("a", "b", "success_rate", X, Y)
    d = X - Y
    assert p.diff.n == 8 and p.diff.mean == pytest.approx(d.mean())
    assert (p.diff.ci_low, p.diff.ci_high) == pytest.approx(stats.t.interval(0.95, 7, loc=d.mean(), scale=stats.sem(d)))
    assert p.wilcoxon_p == pytest.approx(stats.wilcoxon(X, Y).pvalue)
    assert p.t_p == pytest.approx(stats.ttest_rel(X, Y).pvalue)
    assert p.d_z == pytest.approx(d.mean() / d.std(ddof=1))
    # exact: 8 pairs, one negative difference of rank 3; 5 of the 256 sign patterns have W- <= 3
    assert p.wilcoxon_p == pytest.approx(2 * 5 / 256)


def test_identical_conditions_give_no_p_values_and_no_effect_size():
    p = paired("a", "b", "avg_steps", [3.0, 4.0, 5.0], [3.0, 4.0, 5.0])
    assert (p.wilcoxon_p, p.t_p, p.d_z, p.diff.mean) == (None, None, None, 0.0)
    single = paired("a", "b", "avg_steps", [3.0], [1.0])
    assert (single.diff.n, single.diff.ci_low, single.t_p) == (1, None, None)


def make_study(tmp_path: Path, answers: dict[str, list[list[int]]]) -> Path:
    """Participants run through the API with a teacher, answering as ``answers`` says."""
    proto = write_protocol(tmp_path, BASE.format(episodes=4).replace(
        "[[conditions]]", "[study.practice]\nepisodes = 1\n\n[[conditions]]", 1))
    study = Study(load_protocol(proto), tmp_path / "studies")
    for seed, (pid, given) in enumerate(answers.items()):
        with study.participant(pid) as person:
            person.begin()
            given = iter(given)
            while (item := person.next_item()) is not None:
                kind, entry = item
                if kind == "questions":
                    person.answer(entry, next(given))
                    continue
                config, header = person.start(entry, seed=seed * 10 + entry["position"], teacher="noisy:0.3")
                writer = open_log(config, person.folder, study=header)
                person.running(entry, writer.path)
                session = Session(config, sink=writer, undo_depth=0)
                while not session.finished:
                    session.teacher_step()
                session.close()
                person.complete(entry, config.seed)
    return tmp_path / "studies" / "demo"


def test_the_report_measures_each_completed_condition_and_pairs_them_within_participants(tmp_path):
    folder = make_study(tmp_path, {f"p{i}": [[i % 7 + 1], [(i * 3) % 7 + 1]] for i in range(5)})
    stray = folder / "p0" / "20260101T000000Z-q-s1-a.jsonl"  # a log the progress file never named
    stray.write_bytes(next((folder / "p0").glob("*-a.jsonl")).read_bytes())
    rep = build_report(folder)
    assert rep.interrupted == [{"participant": "p0", "condition": None, "position": None,
                                "log": f"p0/{stray.name}", "reason": "not in the progress file"}]
    assert rep.participants == [f"p{i}" for i in range(5)] and rep.complete == rep.participants
    assert [r["participant"] for r in rep.practice] == rep.participants  # listed, not analysed
    # each value is the session's own metric, read from its log
    for pid in rep.participants:
        data = json.loads((folder / pid / "progress.json").read_text())
        for e in data["sessions"][1:]:
            m = session_metrics(read_log(folder / pid / e["log"]))
            assert rep.values[pid][e["condition"]]["success_rate"] == m.success_rate
            assert rep.positions[pid][e["condition"]] == e["position"]
    a = [rep.values[p]["a"]["avg_steps"] for p in rep.participants]
    b = [rep.values[p]["b"]["avg_steps"] for p in rep.participants]
    per = rep.per_condition()["a"]["avg_steps"]
    assert (per.mean, per.sd) == pytest.approx((np.mean(a), np.std(a, ddof=1)))
    assert (per.ci_low, per.ci_high) == pytest.approx(stats.t.interval(0.95, 4, loc=np.mean(a), scale=stats.sem(a)))
    pair = next(p for p in rep.pairs() if p.metric == "avg_steps")
    assert pair.t_p == pytest.approx(stats.ttest_rel(a, b).pvalue)
    assert pair.wilcoxon_p == pytest.approx(stats.wilcoxon(a, b).pvalue)
    # order effects: position 1 holds each participant's first condition
    first = [rep.values[p][next(c for c, at in rep.positions[p].items() if at == 1)]["avg_steps"]
             for p in rep.participants]
    assert rep.by_position()["avg_steps"][1].mean == pytest.approx(np.mean(first))
    # the questionnaire, per condition in the participant's own order
    q = rep.questionnaire()[0]
    expect = {"a": [], "b": []}
    for i, p in enumerate(rep.participants):
        data = json.loads((folder / p / "progress.json").read_text())
        for e, ans in zip(data["sessions"][1:], ([i % 7 + 1], [(i * 3) % 7 + 1]), strict=True):
            expect[e["condition"]].append(ans[0])
    for c in ("a", "b"):
        assert q["per_condition"][c]["mean"] == pytest.approx(np.mean(expect[c]))
        assert q["per_condition"][c]["counts"] == {str(v): expect[c].count(v) for v in range(1, 8)}
    md = to_markdown(rep)
    assert "## Paired comparisons within participants" in md and "| a − b | avg steps / episode | 5 |" in md
    rows = to_csv(rep).splitlines()
    assert rows[0].startswith("section,group,metric,n,mean") and any(r.startswith("paired,a-b,avg_steps,5,") for r in rows)


def test_the_report_command_writes_every_format_and_the_figures(tmp_path, capsys):
    proto = write_protocol(tmp_path)
    for i in range(3):
        assert main(["study", "run", str(proto), "--participant", f"s{i}", "--headless", "--teacher", "noisy:0.2",
                     "--seed", str(i), "--studies-dir", str(tmp_path / "studies"), "--no-progress"]) == 0
    folder = str(tmp_path / "studies" / "demo")
    capsys.readouterr()
    assert main(["study", "report", folder]) == 0
    table = capsys.readouterr().out
    assert "Per condition" in table and "Paired comparisons" in table and "Order effects" in table
    out = tmp_path / "r.json"
    assert main(["study", "report", folder, "--format", "json", "-o", str(out), "--figures", str(tmp_path / "figs")]) == 0
    data = json.loads(out.read_text())
    assert data["participants"] == ["s0", "s1", "s2"] and data["interval"] == "t"
    assert {p.name for p in (tmp_path / "figs").iterdir()} == {
        "study_metrics.png", "study_metrics.svg", "order_effects.png", "order_effects.svg"}
    assert main(["study", "report", folder, "--format", "json", "-o", str(out)]) == 2  # never overwritten
    assert "exists already" in capsys.readouterr().err
    assert main(["study", "report", folder, "-o", str(out)]) == 2
    assert main(["study", "report", str(tmp_path)]) == 2
    assert "not a study folder" in capsys.readouterr().err
    assert main(["study", "report", folder, "--format", "csv"]) == 0
    assert capsys.readouterr().out.startswith("section,group,metric")
