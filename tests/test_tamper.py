"""Tampering: every field of every line of real logs, changed by the smallest step, never verifies.

The audit found 26 of 442 tampered logs that ``replay --verify`` called identical. Here every
value of every line of four real logs — a teacher's, a person's with undo and continuation, a
SARSA veto session, a shaped one — is changed (whole numbers ±1, floats to the next double, true
and false swapped, strings altered, lists and objects grown), one change per log, and not one
may read back as identical.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from tui_irl.base.errors import LogFormatError
from tui_irl.session import Session, SessionConfig, open_log, read_log, verify

from conftest import finish_and_resume, run_logged


def _person_log(folder: Path) -> Path:
    config = SessionConfig(episodes=2, seed=8, alpha=0.5, mode="shape", teacher="noisy:0.2", max_steps=20)
    writer = open_log(config, folder)
    session = Session(config, sink=writer)
    for k in range(6):
        session.feedback("reject" if k % 3 == 0 else "accept", [None, 2.5, -0.75][k % 3], response_ms=100.0 + k)
    session.undo()
    finish_and_resume(session)
    return writer.path


def _real_logs(folder: Path) -> list[Path]:
    return [
        run_logged(SessionConfig(teacher="oracle", episodes=3, alpha=0.5, seed=3, max_steps=15), folder),
        _person_log(folder),
        run_logged(SessionConfig(algo="sarsa", mode="veto", teacher="mistake:2@10", episodes=2, alpha=0.5,
                                 seed=5, max_steps=15), folder, undo_every=7),
        run_logged(SessionConfig(mode="shape", teacher="probabilistic:0.5", episodes=2, seed=9, max_steps=12,
                                 preset="fast", name="pilot"), folder),
    ]


def _changed(value):
    """The smallest change of a JSON value that keeps its type."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return math.nextafter(value, math.inf)
    if isinstance(value, str):
        return value + "x"
    if value is None:
        return 0
    if isinstance(value, list):
        return [_changed(value[0]), *value[1:]] if value else [0]
    return {**value, "x": 1}


def _paths(value, prefix=()):
    """Every place in a record a value sits, nested objects and lists included."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _paths(item, (*prefix, i))


def _set(record, path, new):
    for key in path[:-1]:
        record = record[key]
    record[path[-1]] = new


def _get(record, path):
    for key in path:
        record = record[key]
    return record


def test_no_tampered_line_of_a_real_log_verifies(tmp_path):
    tried = 0
    for original in _real_logs(tmp_path / "sessions"):
        assert verify(read_log(original)).ok
        lines = original.read_bytes().split(b"\n")[:-1]
        for number, raw in enumerate(lines):
            record = json.loads(raw)
            for path in _paths(record):
                if not path:
                    continue
                edited = json.loads(raw)
                _set(edited, path, _changed(_get(record, path)))
                text = json.dumps(edited, separators=(",", ":")).encode()
                damaged = tmp_path / "tampered.jsonl"
                damaged.write_bytes(b"\n".join([*lines[:number], text, *lines[number + 1:]]) + b"\n")
                tried += 1
                try:
                    report = verify(read_log(damaged))
                except LogFormatError as exc:
                    assert f"{damaged}:" in str(exc)
                    continue
                raise AssertionError(f"line {number + 1} {path} changed, yet: {report}")
    assert tried > 2000, tried
