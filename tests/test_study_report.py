"""The study report: its statistics against scipy on known data, and what it reads from a study."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tui_irl.analysis.metrics import session_metrics
from tui_irl.analysis.study_report import Summary, build_report, paired, t_interval, to_csv, to_markdown
from tui_irl.cli.main import main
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


def run_participants(proto: Path, studies: Path, people: dict[str, bool], answer, teacher: str = "noisy:0.3") -> Path:
    """Run each participant (``id → simulated``) through the protocol with a teacher, by the study API.

    ``answer(i, pid, entry)`` gives the ``i``-th participant's answers after ``entry``'s condition.
    """
    study = Study(load_protocol(proto), studies)
    for i, (pid, simulated) in enumerate(people.items()):
        with study.participant(pid) as person:
            person.begin(simulated=simulated)
            while (item := person.next_item()) is not None:
                kind, entry = item
                if kind == "questions":
                    person.answer(entry, answer(i, pid, entry))
                    continue
                config, header = person.start(entry, seed=i * 10 + entry["position"], teacher=teacher)
                writer = open_log(config, person.folder, study=header)
                person.running(entry, writer.path)
                session = Session(config, sink=writer, undo_depth=0)
                while not session.finished:
                    session.teacher_step()
                session.close()
                person.complete(entry, config.seed)
    return studies / study.protocol.name


def make_study(tmp_path: Path, answers: dict[str, list[list[int]]]) -> Path:
    """People run through the API with a teacher, answering as ``answers`` says."""
    proto = write_protocol(tmp_path, BASE.format(episodes=4).replace(
        "[[conditions]]", "[study.practice]\nepisodes = 1\n\n[[conditions]]", 1))
    given = {pid: iter(a) for pid, a in answers.items()}
    return run_participants(proto, tmp_path / "studies", dict.fromkeys(answers, False),
                            lambda i, pid, entry: next(given[pid]))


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


# --- strings from a protocol or a study folder, shown as text ---------------------------------------
HOSTILE = "\x1b]0;T\x07\x1b[2J\u202e"
"""OSC (set the title, ended by BEL), CSI (clear the screen) and a right-to-left override."""
SHOWN = "\\x1b]0;T\\x07\\x1b[2J\\u202e"
RAW = ("\x1b", "\x07", "\u202e")


def assert_shown_as_text(what: str, out: str, *texts: str) -> None:
    for ch in RAW:
        assert ch not in out, (what, ch)
    for text in texts:
        assert text in out, (what, text, out)


def hostile_report(tmp_path: Path):
    """A report whose every name and text holds :data:`HOSTILE`: study, conditions, participants, logs."""
    from tui_irl.analysis.study_report import METRICS, StudyReport

    a, b = f"a{HOSTILE}", f"b{HOSTILE}"
    people = [f"p{i}{HOSTILE}" for i in range(3)]
    rep = StudyReport(name=f"demo{HOSTILE} $\\frac{{$", folder=tmp_path / f"s{HOSTILE}", conditions=[a, b],
                      questions=[{"text": f"How well? {HOSTILE}", "low": 1, "high": 7, "labels": [HOSTILE, HOSTILE]}],
                      participants=people)
    for i, p in enumerate(people):
        rep.values[p] = {c: {m: (i + 1) * (k + 1) ** 2 / 10 for m, _ in METRICS} for k, c in enumerate((a, b))}
        rep.positions[p] = {a: 1, b: 2}
        rep.answers[p] = {a: [i + 1], b: [i + 2]}
    rep.interrupted.append({"participant": people[0], "condition": a, "position": 1,
                            "log": f"{people[0]}/x{HOSTILE}.jsonl", "reason": f"gone{HOSTILE}"})
    rep.practice.append({"participant": people[1], "log": f"{people[1]}/y{HOSTILE}.jsonl"})
    rep.warnings.append(f"w{HOSTILE}")
    return rep


def test_every_format_of_the_report_shows_names_and_texts_as_text(tmp_path):
    from rich.console import Console

    from tui_irl.analysis.study_report import to_json, write_figures
    from tui_irl.cli.study import report_tables

    rep = hostile_report(tmp_path)
    console = Console(file=io.StringIO(), width=400, color_system=None)
    for table in report_tables(rep):
        console.print(table)
    outputs = {"table": console.file.getvalue(), "csv": to_csv(rep), "md": to_markdown(rep)}
    for what, out in outputs.items():
        assert_shown_as_text(what, out, f"a{SHOWN}", f"How well? {SHOWN}")
    assert_shown_as_text("md", outputs["md"], f"# Study report: demo{SHOWN}", f"p0{SHOWN}/x{SHOWN}.jsonl")
    assert any(r.startswith(f"paired,a{SHOWN}-b{SHOWN},success_rate,3,") for r in outputs["csv"].splitlines())
    text = to_json(rep)
    assert_shown_as_text("json", text, "demo\\u001b]0;T\\u0007\\u001b[2J\\u202e")
    data = json.loads(text)  # the same data, every text as it was
    assert (data["study"], data["conditions"], data["participants"]) == (rep.name, rep.conditions, rep.participants)
    assert data["questionnaire"][0]["labels"] == [HOSTILE, HOSTILE] and data["interrupted"] == rep.interrupted
    written = write_figures(rep, tmp_path)  # a $ in a title is text, not a formula to parse
    for svg in (p for p in written if p.suffix == ".svg"):
        assert_shown_as_text(svg.name, svg.read_text(encoding="utf-8"), f"demo{SHOWN} $\\frac{{$")
    assert_shown_as_text("the conditions", (tmp_path / "study_metrics.svg").read_text(encoding="utf-8"), f"b{SHOWN}")


def test_json_text_escapes_what_a_terminal_would_act_on_and_reads_back_the_same():
    from tui_irl.base.textsafe import shown_json

    value = {"k\u202e": ["\x1b[2J\x07", "\x7f\x85\u200b\ufeff", "\U000e0041", "\udcff", "é ü 日本 [red]"]}
    text = shown_json(json.dumps(value, indent=1, ensure_ascii=False))
    assert json.loads(text) == value and "é ü 日本 [red]" in text
    assert "\\u202e" in text and "\\udb40\\udc41" in text and "\\udcff" in text and "\\u0085" in text
    assert all(ch.isprintable() or ch in " \n" for ch in text)


def test_study_report_and_status_show_protocol_texts_and_folder_names_as_text(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")
    toml = HOSTILE.encode("unicode_escape").decode().replace("\\x", "\\u00")  # as TOML writes it
    proto = write_protocol(tmp_path, BASE.format(episodes=2).replace(
        'text = "How well?"', f'text = "How well? {toml}"\nlabels = ["low {toml}", "high {toml}"]'))
    studies = tmp_path / f"s{HOSTILE}"
    for i in range(2):
        assert main(["study", "run", str(proto), "--participant", f"p{i}", "--headless", "--teacher", "oracle",
                     "--seed", str(i), "--studies-dir", str(studies), "--no-progress"]) == 0
    folder = studies / "demo"
    registry = json.loads((folder / "study.json").read_text())
    registry["name"] = f"demo{HOSTILE}"  # an edited study folder: names no protocol allows
    (folder / "study.json").write_text(json.dumps(registry))
    progress = json.loads((folder / "p1" / "progress.json").read_text())
    progress["order"][1] = progress["sessions"][1]["condition"] = f"b{HOSTILE}"  # its log is left out
    progress["sessions"][0]["interrupted"] = [{"log": f"x{HOSTILE}.jsonl", "reason": f"gone{HOSTILE}",
                                               "at": "2026-01-01T00:00:00Z"}]
    (folder / "p1" / "progress.json").write_text(json.dumps(progress))
    capsys.readouterr()
    outputs = {}
    for fmt in ("table", "csv", "json", "md"):
        assert main(["study", "report", str(folder), "--format", fmt]) == 0
        out, err = capsys.readouterr()
        outputs[f"report --format {fmt}"] = out
        outputs[f"report --format {fmt} (stderr)"] = err
        if fmt != "table":
            path = tmp_path / f"report.{fmt}"
            assert main(["study", "report", str(folder), "--format", fmt, "-o", str(path)]) == 0
            outputs[f"report --format {fmt} -o"] = path.read_text(encoding="utf-8")
    assert main(["study", "status", str(folder)]) == 0
    outputs["status"] = capsys.readouterr().out
    question = f"How well? {SHOWN}"
    for what, out in outputs.items():
        if "json" in what and "stderr" not in what:
            assert_shown_as_text(what, out, "How well? \\u001b]0;T\\u0007\\u001b[2J\\u202e")
            data = json.loads(out)
            assert data["questionnaire"][0]["text"] == f"How well? {HOSTILE}"
            assert data["questionnaire"][0]["labels"] == [f"low {HOSTILE}", f"high {HOSTILE}"]
            assert data["study"] == f"demo{HOSTILE}" and data["interrupted"][0]["reason"] == f"gone{HOSTILE}"
        elif "stderr" in what:
            assert_shown_as_text(what, out, f"p1's b{SHOWN}; left out")
        elif what == "status":
            assert_shown_as_text(what, out, f"b{SHOWN}")
        else:
            assert_shown_as_text(what, out, question)
    for what in ("report --format table", "report --format md", "report --format md -o"):
        assert_shown_as_text(what, outputs[what], f"p1/x{SHOWN}.jsonl")
    for what in ("report --format md", "report --format md -o"):  # the table wraps its title
        assert_shown_as_text(what, outputs[what], f"(logs in {studies.parent}/s{SHOWN}/demo)")
    assert main(["study", "report", str(folder), "--figures", str(tmp_path / "figs")]) == 0
    assert_shown_as_text("figures (stderr)", capsys.readouterr().err, f"s{SHOWN}")
    assert_shown_as_text("figure", (tmp_path / "figs" / "study_metrics.svg").read_text(encoding="utf-8"),
                         f"demo{SHOWN}")


def test_the_report_names_its_reject_shares_for_what_they_count(tmp_path):
    """A teacher that speaks only to reject: 100 % of its feedback, a smaller share of all decisions."""
    proto = write_protocol(tmp_path, BASE.format(episodes=4))
    folder = run_participants(proto, tmp_path / "studies", {"p0": False, "p1": False}, lambda i, pid, entry: [4],
                              teacher="mistake:2")
    rep = build_report(folder)
    for condition, summaries in rep.per_condition().items():
        assert summaries["reject_share_of_feedback"].mean == 1.0, condition
        assert 0 < summaries["reject_share_of_decisions"].mean < 1, condition
    md = to_markdown(rep)
    assert "| rejected, of decisions |" in md and "| rejected, of feedback | 100.0 %" in md
    assert "reject share" not in md
