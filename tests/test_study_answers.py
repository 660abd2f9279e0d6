"""Questionnaire answers carry a digest chained to their session's log: an edit is found by the report."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from test_study_report import make_study, run_participants

from tui_irl.cli.main import main
from tui_irl.session.study import Study, load_protocol

ANSWERS = {"p1": [[5], [6]], "p2": [[3], [4]]}


def progress_of(folder: Path, pid: str) -> Path:
    return folder / pid / "progress.json"


def edit(path: Path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data, indent=2))


def report(folder: Path, tmp_path: Path, fmt: str) -> str:
    out = tmp_path / f"report.{fmt}"
    assert main(["study", "report", str(folder), "--format", fmt, "-o", str(out), "--force"]) == 0
    return out.read_text()


def checks(folder: Path, tmp_path: Path) -> dict[tuple[str, str], str]:
    """(participant, condition) → check, as the JSON report gives it."""
    doc = json.loads(report(folder, tmp_path, "json"))
    return {(a["participant"], a["condition"]): a["check"] for a in doc["answer_checks"]}


def answer_check_rows(folder: Path, tmp_path: Path) -> dict[tuple[str, str], int]:
    """(check, condition) → n from the CSV report's ``answer_check`` rows."""
    rows = csv.DictReader(io.StringIO(report(folder, tmp_path, "csv")))
    return {(r["group"], r["metric"]): int(r["n"]) for r in rows if r["section"] == "answer_check"}


def first_condition(folder: Path, pid: str) -> str:
    return json.loads(progress_of(folder, pid).read_text())["order"][0]


def test_an_answer_edited_in_progress_json_fails_its_check_in_every_format(tmp_path, capsys):
    folder = make_study(tmp_path, ANSWERS)
    assert set(checks(folder, tmp_path).values()) == {"verified"}
    edited = first_condition(folder, "p1")
    edit(progress_of(folder, "p1"), lambda d: d["sessions"][1].__setitem__("answers", [7]))  # [0] is the practice
    capsys.readouterr()

    found = checks(folder, tmp_path)
    assert found.pop(("p1", edited)) == "failed"
    assert set(found.values()) == {"verified"} and len(found) == 3
    assert "the answers to " + edited + " fail their check" in capsys.readouterr().err

    assert answer_check_rows(folder, tmp_path) == {("failed", edited): 1, ("verified", edited): 1,
                                                   ("verified", "b" if edited == "a" else "a"): 2}
    md = report(folder, tmp_path, "md")
    section = md.split("## Questionnaire answers not verified")[1].split("\n## ")[0]
    assert f"| p1 | failed | {edited} | they do not match their digest" in section
    assert "failed (left out of the questionnaire's statistics) 1." in section

    doc = json.loads(report(folder, tmp_path, "json"))  # the edited answer is not in the statistics
    per = doc["questionnaire"][0]["per_condition"][edited]
    assert per["n"] == 1 and per["counts"]["7"] == 0


@pytest.mark.parametrize("how", ["answers moved", "digest removed", "questions changed"])
def test_other_edits_of_the_answers_fail_their_check(tmp_path, how):
    folder = make_study(tmp_path, ANSWERS)
    a, b = first_condition(folder, "p2"), json.loads(progress_of(folder, "p2").read_text())["order"][1]

    def change(d: dict) -> None:
        first, second = d["sessions"][1], d["sessions"][2]
        if how == "answers moved":  # the same values, each under the other condition
            first["answers"], second["answers"] = second["answers"], first["answers"]
            first["answers_hash"], second["answers_hash"] = second["answers_hash"], first["answers_hash"]
        elif how == "digest removed":
            del first["answers_hash"]
            second["answers_hash"] = None
        else:
            d["questions"][0]["text"] = "How badly?"

    edit(progress_of(folder, "p2"), change)
    found = checks(folder, tmp_path)
    assert (found[("p2", a)], found[("p2", b)]) == ("failed", "failed")
    assert (found[("p1", a)], found[("p1", b)]) == ("verified", "verified")


def test_answers_recorded_without_digests_are_unprotected_not_failed(tmp_path):
    """A progress file from before answer digests: read as before, its answers counted and called unprotected."""
    folder = make_study(tmp_path, ANSWERS)

    def older(d: dict) -> None:
        del d["answers_hashed"]
        for entry in d["sessions"]:
            del entry["answers_hash"]

    edit(progress_of(folder, "p1"), older)
    found = checks(folder, tmp_path)
    assert {c for (p, _), c in found.items() if p == "p1"} == {"unprotected"}
    assert {c for (p, _), c in found.items() if p == "p2"} == {"verified"}
    doc = json.loads(report(folder, tmp_path, "json"))
    assert all(per["n"] == 2 for per in doc["questionnaire"][0]["per_condition"].values())
    assert not any("fail their check" in w for w in doc["warnings"])
    md = report(folder, tmp_path, "md")
    assert "| p1 | unprotected | " in md and "| failed |" not in md


def test_a_condition_run_again_is_answered_and_digested_afresh(tmp_path):
    """A done condition whose log is found cut short loses its answers and digest, and gets new ones."""
    folder = make_study(tmp_path, {"p1": [[5], [6]]})
    entry = json.loads(progress_of(folder, "p1").read_text())["sessions"][1]
    log = folder / "p1" / entry["log"]
    log.write_bytes(log.read_bytes().rsplit(b"\n", 2)[0] + b"\n")  # the end record lost
    protocol = load_protocol(tmp_path / "demo.toml")
    with Study(protocol, tmp_path / "studies").participant("p1") as person:
        again = person.sessions[1]
        assert (again["answers"], again["answers_hash"]) == (None, None)

    run_participants(tmp_path / "demo.toml", tmp_path / "studies", {"p1": False}, lambda i, pid, e: [2])
    assert set(checks(folder, tmp_path).values()) == {"verified"}


@pytest.mark.asyncio
async def test_answers_given_in_the_app_match_their_digests(tmp_path):
    """In the app the questionnaire follows the session's closed log: the digest is of its end."""
    from test_study_app import finish_session, into_the_first_session, make_app

    from tui_irl.analysis.study_report import build_report
    from tui_irl.app.study import BreakScreen, QuestionnaireScreen, ThankYouScreen

    from conftest import run_until

    app, person = make_app(tmp_path, practice=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await into_the_first_session(pilot, app)
        for position in (1, 2):
            if position == 2:
                await run_until(pilot, lambda: isinstance(app.screen, BreakScreen))
                await pilot.press("enter")
            await finish_session(pilot, app)
            await run_until(pilot, lambda: isinstance(app.screen, QuestionnaireScreen))
            await pilot.press("4", str(position))
        await run_until(pilot, lambda: isinstance(app.screen, ThankYouScreen))
        await pilot.press("enter")
    app.settle()
    person.close()
    rep = build_report(person.study.folder)
    assert [(a["participant"], a["check"]) for a in rep.answer_checks] == [("p01", "verified")] * 2
    assert rep.answers["p01"] == {c: [4, i] for i, c in enumerate(person.order, start=1)}
