"""Damaged and crafted logs: one line naming file:line and the field, exit 1 or 2, never a traceback.

A real log — a person's decisions, a teacher's, an undo, episodes, an end, a resume and a second
end — is damaged in every field of every record type and in every way a file gets damaged, and
``tui-irl replay --verify`` (and the other commands that read logs) must refuse it cleanly.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tui_irl.cli.main import main
from tui_irl.session import Session, SessionConfig, open_log
from tui_irl.session.logline import SCHEMA

from conftest import as_older_schema, finish_and_resume, forge


def _real_log(folder: Path, schema: int = SCHEMA) -> Path:
    """The log of a session whose records follow ``schema``'s rules (the header says 3)."""
    config = SessionConfig(teacher="oracle", episodes=2, alpha=0.5, seed=7, max_steps=30, preset="fast")
    writer = open_log(config, folder)
    session = Session(config, sink=writer, schema=schema)
    session.feedback("accept", response_ms=250.5)
    session.feedback("reject", -2.0, response_ms=1200.0)
    session.teacher_step()
    session.undo()
    finish_and_resume(session)
    return writer.path


@pytest.fixture(scope="module")
def original(tmp_path_factory) -> bytes:
    return _real_log(tmp_path_factory.mktemp("sessions")).read_bytes()


def _lines(data: bytes) -> list[dict]:
    return [json.loads(line) for line in data.splitlines()]


def _targets(data: bytes) -> list[tuple[int, tuple]]:
    """(line index, key path) of every field worth damaging: each record type's first line of
    that type (two kinds of step: a person's and a teacher's), every key, config and layout
    keys included."""
    records = _lines(data)
    chosen: dict[str, int] = {}
    for i, rec in enumerate(records):
        kind = rec["type"] if rec["type"] != "step" else f"step-{rec['who']}"
        chosen.setdefault(kind, i)
    targets = []
    for i in sorted(chosen.values()):
        rec = records[i]
        for key in rec:
            targets.append((i, (key,)))
        if rec["type"] == "header":
            for key in rec["config"]:
                targets.append((i, ("config", key)))
            for key in rec["config"]["layout"]:
                targets.append((i, ("config", "layout", key)))
    return targets


def _value_at(rec: dict, path: tuple):
    for key in path[:-1]:
        rec = rec[key]
    return rec, path[-1]


MUTATIONS = {
    "delete": lambda v: DELETE,
    "string": lambda v: "x" if v != "x" else "y",
    "null": lambda v: None if v is not None else 0,
    "list": lambda v: [],
    "object": lambda v: {},
    "bool": lambda v: (not v) if isinstance(v, bool) else True,
    "negative": lambda v: -1 if not isinstance(v, (int, float)) or isinstance(v, bool) or v >= 0 else 1,
    "plus-one": lambda v: v + 1 if isinstance(v, (int, float)) and not isinstance(v, bool) else 1,
    "huge-int": lambda v: 10**400,
    "huge-float": lambda v: RAW("1e999"),
    "nan": lambda v: RAW("NaN"),
    "infinity": lambda v: RAW("Infinity"),
    "minus-infinity": lambda v: RAW("-Infinity"),
    "float": lambda v: (v + 0.5) if isinstance(v, (int, float)) and not isinstance(v, bool) else 0.5,
}
DELETE = object()


class RAW(str):
    """A value written into the JSON text as it is (NaN, Infinity, 1e999)."""


def _encode(value) -> str:
    if isinstance(value, RAW):
        return str(value)
    if isinstance(value, dict):
        return "{" + ",".join(f"{json.dumps(k)}:{_encode(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ",".join(_encode(v) for v in value) + "]"
    return json.dumps(value)


def _mutate(data: bytes, index: int, path: tuple, mutation: str) -> bytes:
    lines = data.split(b"\n")
    rec = json.loads(lines[index])
    holder, key = _value_at(rec, path)
    new = MUTATIONS[mutation](holder[key])
    if new is DELETE:
        del holder[key]
    else:
        holder[key] = new
    lines[index] = _encode(rec).encode()
    return b"\n".join(lines)


def _run(capsys, *argv: str) -> tuple[int, str]:
    status = main(list(argv))
    out = capsys.readouterr()
    return status, (out.out + out.err).strip()


def _check_refused(capsys, path: Path, line: int | None, names: tuple[str, ...]) -> str:
    status, text = _run(capsys, "replay", "--verify", str(path))
    assert status in (1, 2), text
    assert "\n" not in text and "Traceback" not in text, text
    prefix = f"tui-irl: error: {path}:" if status == 2 else f"{path}:"
    assert text.startswith(prefix), text
    if line is not None:
        assert text.startswith(f"{prefix}{line}:"), text
    assert any(name in text for name in names), text
    assert "identical" not in text
    return text


def pytest_generate_tests(metafunc):
    if "field_case" in metafunc.fixturenames:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            data = _real_log(Path(tmp)).read_bytes()
        records = _lines(data)
        cases = [(i, p, m) for i, p in _targets(data) for m in MUTATIONS if _changes(records[i], p, m)]
        metafunc.parametrize("field_case", cases, ids=[f"line{i + 1}-{'.'.join(p)}-{m}" for i, p, m in cases])


def _changes(rec: dict, path: tuple, mutation: str) -> bool:
    """Whether the mutation gives the field another value (no [] for a list that is empty)."""
    holder, key = _value_at(rec, path)
    new = MUTATIONS[mutation](holder[key])
    old = holder[key]
    return new is DELETE or isinstance(new, RAW) or type(new) is not type(old) or new != old


def _field_names(path: tuple) -> tuple[str, ...]:
    key = path[-1]
    if path[0] != "config":
        return (f"'{key}'", "hash chain")
    # A configuration value is named as the configuration's own checks name it.
    return (f"'{key}'", f"{key} must", f"{key} ", "algorithm must" if key == "algo" else f"'{key}'", "hash chain")


def test_every_field_damaged_in_every_way_is_refused(tmp_path, capsys, original, field_case):
    index, path, mutation = field_case
    damaged = _mutate(original, index, path, mutation)
    if damaged == original:
        pytest.fail("the mutation changed nothing")
    log = tmp_path / "damaged.jsonl"
    log.write_bytes(damaged)
    _check_refused(capsys, log, index + 1, _field_names(path))


def _forged(tmp_path: Path, original: bytes, index: int, path: tuple, mutation: str) -> Path:
    log = tmp_path / "forged.jsonl"
    log.write_bytes(original)

    def edit(records):
        holder, key = _value_at(records[index], path)
        new = MUTATIONS[mutation](holder[key])
        if new is DELETE:
            del holder[key]
        else:
            holder[key] = float(new) if isinstance(new, RAW) else new

    forge(log, edit)
    return log


INVALID = ("delete", "list", "object", "huge-int", "huge-float", "nan", "infinity", "minus-infinity")


@pytest.mark.parametrize("mutation", INVALID)
def test_a_forger_who_recomputes_the_chain_still_meets_the_schema(tmp_path, capsys, original, mutation):
    """Values the schema refuses are found by their field, chain or no chain."""
    refused = 0
    for index, path in _targets(original):
        if path[-1] == "hash" or (path[-1] == "parent" and mutation == "object"):
            continue
        if path == ("config", "layout", "start") and mutation == "delete":
            continue  # a layout without a fixed start is a valid layout (random starts)
        if path[:2] == ("config", "layout") and path[-1] in ("hazards", "shelves") and mutation in ("delete", "list"):
            continue  # no hazards / no shelves: a valid layout
        log = _forged(tmp_path, original, index, path, mutation)
        _check_refused(capsys, log, None, _field_names(path) + ("configuration", "layout", "seed"))
        refused += 1
    assert refused > 30


def _flip(rec: dict) -> None:
    """A teacher's decision turned round, with the reward that goes with it."""
    accepted = rec["decision"] == "accept"
    rec.update(decision="reject" if accepted else "accept", human_reward=-rec["human_reward"])


ISSUE_CASES = {
    # The audit's 26 tampered logs that verified as "identical", as a forger would make them.
    "unknown-key": (lambda recs: recs[3].update(extra=1), "unknown field 'extra'"),
    "unknown-header-key": (lambda recs: recs[0].update(extra=1), "unknown field 'extra'"),
    "seed-vs-config": (lambda recs: recs[0].update(seed=recs[0]["seed"] + 1), "header field 'seed'"),
    "preset": (lambda recs: recs[0]["config"].update(preset="[/x]"), "config field 'preset'"),
    "episodes-huge": (lambda recs: recs[0]["config"].update(episodes=10**18), "episodes must be at most"),
    "episodes-more": (lambda recs: recs[0]["config"].update(episodes=1000), "'reason' is completed"),
    "episodes-float": (lambda recs: recs[0]["config"].update(episodes=1e18), "'episodes' must be a whole number"),
    "max-steps": (lambda recs: recs[0]["config"].update(max_steps=2), "config.max_steps"),
    "end-reason": (lambda recs: recs[-1].update(reason="whatever"), "end field 'reason'"),
    "who-typo": (lambda recs: next(r for r in recs if r.get("who") == "teacher:oracle").update(who="teachgr:oracle"),
                 "step field 'who'"),
    "who-other-teacher": (lambda recs: next(r for r in recs if r.get("who") == "teacher:oracle").update(who="teacher:noisy"),
                          "decided by teacher:noisy"),
    "teacher-decision": (lambda recs: _flip(next(r for r in recs if r.get("who") == "teacher:oracle")), "differs"),
    "response-ms-nan": (lambda recs: recs[1].update(response_ms=float("nan")), "'response_ms'"),
    "response-ms-inf": (lambda recs: recs[1].update(response_ms=float("inf")), "'response_ms'"),
    "teacher-response-ms": (lambda recs: next(r for r in recs if r.get("who") == "teacher:oracle").update(
        response_ms=10.0), "response_ms differs"),
}


@pytest.mark.parametrize("case", list(ISSUE_CASES))
def test_the_audits_tampered_logs_do_not_verify_even_with_the_chain_recomputed(tmp_path, capsys, original, case):
    edit, message = ISSUE_CASES[case]
    log = tmp_path / "forged.jsonl"
    log.write_bytes(original)
    forge(log, edit)
    status, text = _run(capsys, "replay", "--verify", str(log))
    assert status in (1, 2) and message in text, text
    assert "\n" not in text and "identical" not in text


def _nested(n: int) -> bytes:
    return b"[" * n


FILE_DAMAGE = {
    "cut-in-the-middle": (lambda ls: ls.__setitem__(3, ls[3][: len(ls[3]) // 2]), 4, ("not valid JSON",)),
    "garbage-line": (lambda ls: ls.insert(3, b"\x00\xff\xfe garbage \x9c"), 4, ("not valid JSON", "UTF-8")),
    "binary-in-a-string": (lambda ls: ls.__setitem__(1, ls[1].replace(b'"accept"', b'"acc\xffept"')), 2, ("UTF-8",)),
    "nul-bytes": (lambda ls: ls.insert(2, b"\x00" * 64), 3, ("not valid JSON",)),
    "blank-line": (lambda ls: ls.insert(2, b""), 3, ("not valid JSON",)),
    "deep-nesting": (lambda ls: ls.insert(2, _nested(100_000)), 3, ("nested too deeply", "not valid JSON")),
    "deep-nesting-line-1": (lambda ls: ls.insert(0, _nested(100_000)), 1, ("nested too deeply",)),
    "bom": (lambda ls: ls.__setitem__(0, b"\xef\xbb\xbf" + ls[0]), 1, ("byte-order mark",)),
    "crlf": (lambda ls: ls.__setitem__(slice(None), [x + b"\r" for x in ls]), 1, ("carriage return",)),
    "duplicate-key": (lambda ls: ls.__setitem__(1, ls[1].replace(b'"action":', b'"action":0,"action":', 1)), 2,
                      ("'action' appears twice",)),
    "swapped-lines": (lambda ls: ls.__setitem__(slice(2, 4), [ls[3], ls[2]]), 3, ("out of order", "hash chain")),
    "repeated-line": (lambda ls: ls.insert(3, ls[2]), 4, ("out of order", "hash chain", "undo")),
    "removed-line": (lambda ls: ls.pop(2), 3, ("hash chain", "out of order", "undo")),
    "second-header": (lambda ls: ls.insert(2, ls[0]), 3, ("second header",)),
    "line-after-end": (lambda ls: ls.append(ls[1]), None, ("after the end record",)),
    "not-an-object": (lambda ls: ls.insert(2, b"[1, 2, 3]"), 3, ("must be a JSON object",)),
    "a-number": (lambda ls: ls.insert(2, b"1e999"), 3, ("must be a JSON object",)),
    "unknown-type": (lambda ls: ls.insert(2, b'{"type":"mystery"}'), 3, ("unknown record type",)),
    "huge-line-number": (lambda ls: ls.__setitem__(1, ls[1].replace(b'"step":0', b'"step":' + b"9" * 5000, 1)), 2,
                         ("step", "digits")),
    "header-not-first": (lambda ls: ls.__setitem__(slice(0, 2), [ls[1], ls[0]]), 1, ("'type'",)),
    "schema-unknown": (lambda ls: ls.__setitem__(0, ls[0].replace(b'"schema":3', b'"schema":7')), 1, ("schema 7",)),
    "schema-true": (lambda ls: ls.__setitem__(0, ls[0].replace(b'"schema":3', b'"schema":true')), 1, ("schema",)),
    "schema-1-with-hashes": (lambda ls: ls.__setitem__(0, ls[0].replace(b'"schema":3', b'"schema":1')), 1,
                             ("unknown field 'hash'",)),
    "hash-removed": (lambda ls: ls.__setitem__(2, ls[2][: ls[2].rindex(b',"hash"')] + b"}"), 3, ("'hash'",)),
    "hash-changed": (lambda ls: ls.__setitem__(2, ls[2][:-3] + (b"0" if ls[2][-3:-2] != b"0" else b"1") + b'"}'), 3,
                     ("hash chain",)),
    "latin-1": (lambda ls: ls.__setitem__(0, ls[0].replace(b'"tui-irl"', '"tüi-irl"'.encode("latin-1"))), 1,
                ("UTF-8",)),
}


CHAIN_BREAKS = ("swapped-lines", "repeated-line", "removed-line", "hash-changed")
"""Damage whose first finding is the hash chain: lines that read, but not as they were written."""


@pytest.mark.parametrize("damage", list(FILE_DAMAGE))
def test_every_kind_of_file_damage_is_one_line_exit_2_or_1_where_the_chain_breaks(tmp_path, capsys, original, damage):
    edit, line, names = FILE_DAMAGE[damage]
    lines = original.split(b"\n")[:-1]
    edit(lines)
    log = tmp_path / "damaged.jsonl"
    log.write_bytes(b"\n".join(lines) + b"\n")
    text = _check_refused(capsys, log, line, names)
    if damage in CHAIN_BREAKS:  # replay --verify: a difference, exit 1 (replay --headless refuses it, exit 2)
        assert text.startswith(f"{log}:{line}: differs at its hash chain"), text
    else:
        assert text.startswith("tui-irl: error: "), text  # a file that cannot be read is exit 2


@pytest.mark.parametrize("damage", ["deep-nesting", "crlf", "duplicate-key", "garbage-line"])
@pytest.mark.parametrize("command", ["replay --headless", "compare", "sessions"])
def test_the_other_commands_refuse_a_damaged_log_in_one_line(tmp_path, capsys, original, damage, command):
    edit, _, _ = FILE_DAMAGE[damage]
    lines = original.split(b"\n")[:-1]
    edit(lines)
    folder = tmp_path / "logs"
    folder.mkdir()
    log = folder / "damaged.jsonl"
    log.write_bytes(b"\n".join(lines) + b"\n")
    argv = {"replay --headless": ["replay", "--headless", str(log)], "compare": ["compare", str(log)],
            "sessions": ["sessions", "--sessions-dir", str(folder)]}[command]
    status, text = _run(capsys, *argv)
    assert status == 2, text
    assert "Traceback" not in text
    assert f"{log}:" in text


def test_a_log_cut_at_its_end_verifies_as_far_as_it_goes_and_says_so(tmp_path, capsys, original):
    for cut in (len(original) - 5, original.rindex(b"\n", 0, len(original) - 1) + 1):
        log = tmp_path / "cut.jsonl"
        log.write_bytes(original[:cut])
        status, text = _run(capsys, "replay", "--verify", str(log))
        assert status == 0, text
        assert "no end record" in text and "hash chain intact" in text


def test_a_schema_1_log_verifies_and_says_it_has_no_chain(tmp_path, capsys):
    log = as_older_schema(_real_log(tmp_path, schema=1), 1)
    assert b'"hash"' not in log.read_bytes()
    status, text = _run(capsys, "replay", "--verify", str(log))
    assert status == 0, text
    assert "identical" in text and "no hash chain (schema 1)" in text
