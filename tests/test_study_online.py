"""Participants recruited online: the address's parameters recorded, the completion code and link,
and what the study server's console says about each participant (without a browser; the browser's
side is in test_serve_browser)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tui_irl.session.study import (
    MAX_QUERY,
    MAX_VISITS,
    ProtocolError,
    Study,
    StudyError,
    check_query,
    load_protocol,
    read_json,
)
from tui_irl.web.server import decode_query, encode_query
from tui_irl.web.study import ProgressWatch, StudyVisitor

from conftest import BASE, write_protocol

COMPLETION = '\n[study.completion]\nurl = "https://app.prolific.com/submissions/complete?cc=C0DE42"\ncode = "C0DE42"\n'


def with_completion(body: str = COMPLETION) -> str:
    """The test protocol with a ``[study.completion]`` table after ``[study]``'s keys."""
    head, rest = BASE.format(episodes=1).split("\n[[conditions]]", 1)
    return head + body + "\n[[conditions]]" + rest


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("TUI_IRL_SESSIONS", "TUI_IRL_STUDIES")}
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


# --- the completion code and link -------------------------------------------------------------------
def test_the_completion_table_gives_the_link_and_the_code(tmp_path):
    protocol = load_protocol(write_protocol(tmp_path, with_completion()))
    assert protocol.completion.url == "https://app.prolific.com/submissions/complete?cc=C0DE42"
    assert protocol.completion.code == "C0DE42"
    assert load_protocol(write_protocol(tmp_path, BASE.format(episodes=1))).completion is None


@pytest.mark.parametrize(("body", "line", "message"), [
    ('url = "javascript:alert(1)"', 7, "study.completion.url must be an http:// or https:// address"),
    ('url = "ftp://example.org/x"', 7, "study.completion.url must be an http:// or https:// address"),
    ('url = "https:///no-host"', 7, "study.completion.url must be an http:// or https:// address"),
    ('url = "https://[::1"', 7, "study.completion.url must be an http:// or https:// address"),
    ('url = "https://example.org/a b"', 7, "without spaces"),
    ('url = "https://example.org/' + "x" * 3000 + '"', 7, "study.completion.url is 3,020 characters long; at most 2,000"),
    ('code = "' + "C" * 101 + '"', 7, "study.completion.code is 101 characters long; at most 100"),
    ('code = "C\\u001b[2J"', 7, "study.completion.code must not hold control characters: 'C\\x1b[2J'"),
    ('code = 5', 7, "study.completion.code must be a text"),
    ('code = ""', 7, "study.completion.code must be a text"),
    ('code = " C1"', 7, "study.completion.code must be a text without spaces around it"),
    ('colour = "red"', 7, "study.completion has an unknown key 'colour' (allowed: url, code)"),
    ("", 6, "study.completion needs a url, a code or both"),
])
def test_a_bad_completion_table_is_named_at_its_line(tmp_path, body, line, message):
    path = write_protocol(tmp_path, with_completion(f"\n[study.completion]\n{body}\n"))
    with pytest.raises(ProtocolError) as error:
        load_protocol(path)
    assert str(error.value).startswith(f"{path}:{line}: ") and message in str(error.value), str(error.value)


def test_the_thank_you_text_gives_the_code_and_the_address(tmp_path):
    from tui_irl.app.study import thanks

    text = thanks(load_protocol(write_protocol(tmp_path, with_completion())))
    assert "Your completion code: C0DE42" in text
    assert "\n\nhttps://app.prolific.com/submissions/complete?cc=C0DE42" in text  # a paragraph of its own
    assert thanks(load_protocol(write_protocol(tmp_path))) == "You have finished the study. Thank you for taking part!"


# --- the address's parameters ------------------------------------------------------------------------
def test_the_parameters_are_recorded_as_data_at_consent_and_at_each_visit(tmp_path):
    study = Study(load_protocol(write_protocol(tmp_path)), tmp_path / "studies")
    with study.participant("abc123") as person:
        person.visited({"STUDY_ID": "s1", "SESSION_ID": "x\x1b[2J"})
        assert not person.folder.exists()  # nothing before consent
        person.begin()
    with study.participant("abc123") as person:
        person.visited({"SESSION_ID": "y"})
        person.visited({})  # an address without parameters records no visit
    data = read_json(person.file, "tui-irl-study-participant")
    assert [v["query"] for v in data["visits"]] == [{"STUDY_ID": "s1", "SESSION_ID": "x\x1b[2J"}, {"SESSION_ID": "y"}]


def test_a_participant_who_declines_leaves_no_visit(tmp_path):
    study = Study(load_protocol(write_protocol(tmp_path)), tmp_path / "studies")
    with study.participant("p1") as person:
        person.visited({"STUDY_ID": "s1"})
    assert not (study.folder / "p1").exists()


def test_only_the_latest_visits_are_kept(tmp_path):
    study = Study(load_protocol(write_protocol(tmp_path)), tmp_path / "studies")
    with study.participant("p1") as person:
        person.begin()
        for i in range(MAX_VISITS + 5):
            person.data.setdefault("visits", [])  # (as the file would hold them)
            person.visited({"SESSION_ID": str(i)})
    data = read_json(person.file, "tui-irl-study-participant")
    assert [v["query"]["SESSION_ID"] for v in data["visits"]] == [str(i) for i in range(5, MAX_VISITS + 5)]


@pytest.mark.parametrize(("pairs", "message"), [
    ([(f"p{i}", "v") for i in range(MAX_QUERY + 1)], f"has {MAX_QUERY + 1} parameters; at most {MAX_QUERY}"),
    ([("STUDY_ID", "x" * 1001)], "parameter 'STUDY_ID' is 1,001 characters long; at most 1,000"),
    ([("x" * 65, "v")], "a parameter's name must be 1 to 64 characters long, not 65"),
    ([("", "v")], "a parameter's name must be 1 to 64 characters long, not 0"),
    ([("a", "1"), ("a", "2")], "parameter 'a' is given twice"),
    ([("a", "x\x00y")], "holds a NUL or a lone surrogate"),
    ([("a", "x\udcffy")], "holds a NUL or a lone surrogate"),
    ([("\x1b[2J", "v"), ("\x1b[2J", "w")], "parameter '\\x1b[2J' is given twice"),  # the name shown escaped
])
def test_parameters_that_cannot_be_recorded_are_named(pairs, message):
    with pytest.raises(StudyError, match=None) as error:
        check_query(pairs)
    assert message in str(error.value), str(error.value)


def test_a_damaged_visit_in_the_progress_file_is_named_by_its_field(tmp_path):
    study = Study(load_protocol(write_protocol(tmp_path)), tmp_path / "studies")
    with study.participant("p1") as person:
        person.begin()
    data = json.loads(person.file.read_text())
    data["visits"] = [{"at": "now", "query": {"STUDY_ID": 5}}]
    person.file.write_text(json.dumps(data))
    with pytest.raises(StudyError, match=r"visits\[0\]\.query\.STUDY_ID must be a text of at most 1,000 characters"):
        read_json(person.file, "tui-irl-study-participant")


def test_study_run_records_query_options_and_refuses_a_bad_one_in_a_line(tmp_path):
    protocol = write_protocol(tmp_path, episodes=1)
    done = cli("study", "run", str(protocol), "--participant", "p1", "--headless", "--no-progress", "--seed", "1",
               "--query", "STUDY_ID=s1", "--query=SESSION_ID==x=", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    data = json.loads((tmp_path / "studies" / "demo" / "p1" / "progress.json").read_text())
    assert data["visits"][0]["query"] == {"STUDY_ID": "s1", "SESSION_ID": "=x="}
    for bad, message in ((["--query", "STUDY_ID"], "--query must be NAME=VALUE, not 'STUDY_ID'"),
                         (["--query", "a=1", "--query", "a=2"], "--query: parameter 'a' is given twice")):
        refused = cli("study", "run", str(protocol), "--participant", "p2", "--headless", *bad, cwd=tmp_path)
        assert refused.returncode == 2 and refused.stderr.strip().splitlines() == [f"tui-irl: error: {message}"]
        assert not (tmp_path / "studies" / "demo" / "p2").exists()


def test_the_websocket_path_carries_the_parameters_whole():
    query = [("STUDY_ID", "s1"), ("SESSION_ID", "x&y=z/%"), ("empty", ""), ("ü", "\x1b[2J")]
    assert decode_query(encode_query(query)) == query
    assert decode_query("") == []
    for garbage in ("!!!", "a", "/" * 10, "x" * 100_000):
        assert decode_query(garbage) is None


def test_study_serve_refuses_a_bad_id_parameter_in_a_line(tmp_path):
    done = cli("study", "serve", str(write_protocol(tmp_path)), "--id-param", "a b\x1b", "--port", "0", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "tui-irl: error: --id-param must be a parameter name of 1 to 64 letters, digits, '_', '.' or '-', "
        "not 'a b\\x1b'"]


# --- what the visitor gets ---------------------------------------------------------------------------
def visitor(tmp_path: Path, protocol_text: str | None = None) -> StudyVisitor:
    study = Study(load_protocol(write_protocol(tmp_path, protocol_text)), tmp_path / "studies")
    return StudyVisitor(study, ["study", "run"], "PROLIFIC_PID")


def test_a_visitor_with_parameters_gets_a_session_that_records_them(tmp_path):
    visit = visitor(tmp_path)("abc123", [("STUDY_ID", "s1"), ("SESSION_ID", "-x")], set())
    assert visit.argv == ["study", "run", "--participant", "abc123", "--query=STUDY_ID=s1", "--query=SESSION_ID=-x"]
    assert visit.watch is not None


def test_a_bad_id_or_bad_parameters_get_a_page_that_says_why(tmp_path):
    visit = visitor(tmp_path)
    status, text = visit("../x", [], set()).page
    assert status == 400 and "cannot be a participant id" in text and 'name="PROLIFIC_PID"' in text
    status, text = visit("p1", [("a", "1"), ("a", "2")], set()).page
    assert status == 400 and "This address cannot be used" in text and "parameter &#x27;a&#x27; is given twice" in text
    status, text = visit(None, [], set()).page
    assert status == 200 and 'name="PROLIFIC_PID"' in text


def test_a_finished_participant_gets_the_completion_code_and_link_even_while_still_connected(tmp_path):
    visit = visitor(tmp_path, with_completion())
    with visit.study.participant("abc123") as person:
        person.begin()
        person.data["finished"] = "2026-01-01T00:00:00Z"
        person.save()
        finished = visit("abc123", [], {"abc123"})  # its session is still closing: the lock is held
    status, text = finished.page
    assert status == 200 and finished.kind == "finished"
    assert '<a id="completion" href="https://app.prolific.com/submissions/complete?cc=C0DE42">' in text
    assert '<strong id="code">C0DE42</strong>' in text


def test_a_participant_running_elsewhere_gets_a_page_that_tries_again_by_itself(tmp_path):
    visit = visitor(tmp_path)
    with visit.study.participant("p1"):
        status, text = visit("p1", [], set()).page
    assert status == 409 and "Participant p1 is taking part right now" in text
    assert '<meta http-equiv="refresh" content="5" />' in text and "a few seconds to let go" not in text


# --- the console's lines -----------------------------------------------------------------------------
def test_the_console_says_when_a_participant_arrives_starts_finishes_a_condition_leaves_and_finishes(tmp_path):
    study = Study(load_protocol(write_protocol(tmp_path)), tmp_path / "studies")
    watch = ProgressWatch(study, "p1", {"STUDY_ID": "s\x1b1"})
    assert [line.split(" ", 3)[3] for line in watch.poll()] == ["p1 arrived (STUDY_ID=s\\x1b1): a new participant"]
    assert watch.poll() == []
    person = study.participant("p1")
    person.begin()
    first = person.next_item()[1]
    (line,) = watch.poll()
    assert line.startswith("tui-irl serve: ") and line.endswith(f"p1 started the study (order: {' → '.join(person.order)})")
    person.running(first, "a.jsonl")
    assert watch.poll() == []
    person.complete(first, 1)
    person.answer(first, [3])
    (line,) = watch.poll()
    assert line.endswith(f"p1 finished condition 1 of 2 ({first['condition']})")
    (left,) = watch.end()
    assert left.endswith(f"p1 left at condition 2 of 2 ({person.order[1]}); the same id resumes there")

    again = ProgressWatch(study, "p1", {})
    (line,) = again.poll()  # what was done before this visit is not told again
    assert line.endswith(f"p1 came back, at condition 2 of 2 ({person.order[1]})")
    second = person.next_item()[1]
    person.running(second, "b.jsonl")
    person.complete(second, 2)
    person.answer(second, [4])
    assert person.next_item() is None  # finished
    lines = again.end()
    assert [line.split(" ", 3)[3] for line in lines] == [
        f"p1 finished condition 2 of 2 ({second['condition']})", "p1 finished the study"]
    person.close()


def test_the_console_says_once_that_a_progress_file_cannot_be_read(tmp_path):
    study = Study(load_protocol(write_protocol(tmp_path)), tmp_path / "studies")
    (study.folder / "p1").mkdir(parents=True)
    (study.folder / "p1" / "progress.json").write_text("{not json")
    watch = ProgressWatch(study, "p1", {})
    (line,) = watch.poll()
    assert "p1 has a progress file that cannot be read" in line and "not valid JSON" in line
    assert watch.poll()[0].endswith("p1 arrived: a new participant")  # said once; then as if there were none
    assert watch.poll() == []
