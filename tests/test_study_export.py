"""``study export``: a study as one long table, the rows the report analyses, read back by the csv module."""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import os
from pathlib import Path

import numpy as np
import pytest
from test_study_report import HOSTILE, SHOWN, assert_shown_as_text, hostile_report, make_study

from tui_irl.analysis.compare import layout_name
from tui_irl.analysis.study_report import METRICS
from tui_irl.cli.main import main
from tui_irl.session import read_log
from tui_irl.session.config import SessionConfig

from conftest import write_protocol

PEOPLE = ("s1", "s2", "s3")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    """A study of three simulated participants (study run --headless), two conditions, one question."""
    tmp = tmp_path_factory.mktemp("export")
    proto = write_protocol(tmp)
    for i, pid in enumerate(PEOPLE):
        assert main(["study", "run", str(proto), "--participant", pid, "--headless", "--seed", str(10 * i),
                     "--studies-dir", str(tmp / "studies"), "--no-progress"]) == 0
    return tmp / "studies" / "demo"


def export(folder: Path, out: Path, *extra: str) -> list[dict]:
    assert main(["study", "export", str(folder), "-o", str(out), *extra]) == 0
    with open(out, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_the_export_has_a_row_per_participant_condition_and_metric_and_per_answer(simulated, tmp_path):
    rows = export(simulated, tmp_path / "long.csv")
    header = next(csv.reader(io.StringIO((tmp_path / "long.csv").read_text())))
    config_fields = [f.name for f in dataclasses.fields(SessionConfig) if f.name != "seed"]
    assert header == ["participant", "simulated", "condition", "position", "metric", "value", "check", "question",
                      "seed", "log", *config_fields]

    metrics = [m for m, _ in METRICS] + ["question_1"]
    assert [(r["participant"], r["condition"], r["metric"]) for r in rows] == list(
        itertools.product(PEOPLE, ("a", "b"), metrics))
    for pid in PEOPLE:
        progress = json.loads((simulated / pid / "progress.json").read_text())
        for entry in progress["sessions"]:
            mine = [r for r in rows if r["participant"] == pid and r["condition"] == entry["condition"]]
            config = read_log(simulated / pid / entry["log"]).config
            for r in mine:
                assert (r["simulated"], r["position"], r["seed"], r["log"]) == (
                    "true", str(entry["position"]), str(entry["seed"]), f"{pid}/{entry['log']}")
                assert r["layout"] == layout_name(config.layout)
                assert {k: r[k] for k in ("algo", "episodes", "alpha", "teacher", "preset")} == {
                    "algo": config.algo, "episodes": str(config.episodes), "alpha": repr(config.alpha),
                    "teacher": config.teacher, "preset": config.preset or ""}
            answer = mine[-1]  # a simulated participant answers nothing: the question's row is empty
            assert (answer["metric"], answer["value"], answer["check"], answer["question"]) == (
                "question_1", "", "verified", "How well?")
            assert all(r["check"] == r["question"] == "" for r in mine[:-1])

    assert main(["study", "report", str(simulated), "--format", "json", "-o", str(tmp_path / "r.json")]) == 0
    per = json.loads((tmp_path / "r.json").read_text())["per_condition"]
    for c, (m, _) in itertools.product(("a", "b"), METRICS):
        values = [float(r["value"]) for r in rows if r["condition"] == c and r["metric"] == m and r["value"]]
        assert (float(np.mean(values)) if values else None) == per[c][m]["mean"]
        assert len(values) == per[c][m]["n"]


def test_answers_are_rows_with_their_check_and_a_failed_one_has_no_value(tmp_path):
    folder = make_study(tmp_path, {"p1": [[5], [6]], "p2": [[3], [4]]})
    progress = folder / "p2" / "progress.json"
    data = json.loads(progress.read_text())
    edited = data["sessions"][1]["condition"]  # [0] is the practice
    data["sessions"][1]["answers"] = [1]
    progress.write_text(json.dumps(data))
    rows = export(folder, tmp_path / "long.csv")
    answers = {(r["participant"], r["condition"]): (r["value"], r["check"]) for r in rows
               if r["metric"] == "question_1"}
    given = {("p1", c): str(v) for c, v in zip(json.loads((folder / "p1" / "progress.json").read_text())["order"],
                                                (5, 6), strict=True)}
    assert {k: v for k, v in answers.items() if k[0] == "p1"} == {k: (v, "verified") for k, v in given.items()}
    assert answers[("p2", edited)] == ("", "failed")
    assert {r["simulated"] for r in rows} == {"false"}


def test_the_export_refuses_to_overwrite_a_file_without_force_as_compare_does(simulated, tmp_path, capsys):
    out = tmp_path / "long.csv"
    out.write_text("kept\n")
    assert main(["study", "export", str(simulated), "-o", str(out)]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == f"tui-irl: error: {out} exists already; add --force " \
                                                                "to replace it"
    assert out.read_text() == "kept\n"
    rows = export(simulated, out, "--force")
    assert len(rows) == len(PEOPLE) * 2 * (len(METRICS) + 1)
    assert sorted(os.listdir(tmp_path)) == ["long.csv"]  # written through a temporary file, none left


def test_the_export_shows_every_text_as_text(tmp_path):
    from tui_irl.analysis.study_export import to_long_csv

    rep = hostile_report(tmp_path)
    config = SessionConfig()  # its texts are validated names; the study's are not
    for p in rep.participants:
        rep.sessions[p] = {c: {"log": f"{p}/l{HOSTILE}.jsonl", "config": config} for c in rep.conditions}
        rep.answer_checks += [{"participant": p, "condition": c, "position": 1, "check": "verified", "why": ""}
                              for c in rep.conditions]
    text = to_long_csv(rep)
    assert_shown_as_text("export", text, f"p0{SHOWN},false,a{SHOWN},1,", f"How well? {SHOWN}",
                         f"p0{SHOWN}/l{SHOWN}.jsonl")


def test_the_md_report_has_a_row_per_participant_and_condition(simulated, tmp_path):
    out = tmp_path / "report.md"
    assert main(["study", "report", str(simulated), "--format", "md", "-o", str(out)]) == 0
    section = out.read_text().split("## Per participant")[1].split("\n## ")[0]
    table = [line.strip("|").split(" | ") for line in section.splitlines() if line.startswith("| ")]
    header, rows = [c.strip() for c in table[0]], [[c.strip() for c in r] for r in table[1:]]
    assert header[:5] == ["participant", "kind", "condition", "position", "seed"]
    assert header[-2:] == ["answers", "answer check"]
    expected = []
    for pid in PEOPLE:
        progress = json.loads((simulated / pid / "progress.json").read_text())
        by_condition = {e["condition"]: e for e in progress["sessions"]}
        expected += [[pid, "simulated", c, str(by_condition[c]["position"]), str(by_condition[c]["seed"])]
                     for c in ("a", "b")]
    assert [r[:5] for r in rows] == expected
    assert {tuple(r[-2:]) for r in rows} == {("—", "verified")}
