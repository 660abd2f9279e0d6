"""Each field check of the log reader, met by a log whose hash chain is computed afresh.

A damaged field in a log as tui-irl wrote it is refused twice: by its field's check and by the
hash chain, so deleting the check leaves the damage tests green. Here every log is rewritten as
a forger would (:func:`conftest.forge`): the chain holds, and only the check under test can
refuse the line. Each case names the message that check gives, so the test fails if the check
goes (the log is then read, or refused by some other check).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from test_damaged_logs import _real_log

from tui_irl.base.errors import LogFormatError
from tui_irl.session import read_log

from conftest import as_older_schema, forge


def first(records: list[dict], kind: str, **match) -> dict:
    """The first record of type ``kind`` whose fields have the values of ``match``."""
    return next(r for r in records if r["type"] == kind and all(r.get(k) == v for k, v in match.items()))


def last(records: list[dict], kind: str) -> dict:
    return next(r for r in reversed(records) if r["type"] == kind)


def config(records: list[dict]) -> dict:
    return records[0]["config"]


def _swap_first_two_keys(rec: dict) -> None:
    items = list(rec.items())
    items[0], items[1] = items[1], items[0]
    rec.clear()
    rec.update(items)


Edit = Callable[[list[dict]], object]
CASES: dict[str, tuple[Edit, str]] = {
    # _check_record: types, counts, enumerations and ranges of a record after the header
    "record-key-order": (lambda rs: _swap_first_two_keys(first(rs, "step")), "step record's fields are out of order"),
    "record-unknown-key": (lambda rs: first(rs, "episode").update(extra=1), "episode record has an unknown field 'extra'"),
    "record-missing-key": (lambda rs: first(rs, "end").pop("q"), "end record is missing 'q'"),
    "record-unknown-type": (lambda rs: rs.insert(2, {"type": "mystery"}), "unknown record type 'mystery'"),
    "record-type": (lambda rs: first(rs, "step").update(explored=1), "step field 'explored' must be true or false"),
    "record-finite": (lambda rs: first(rs, "step").update(reward=10**400), "step field 'reward' must be a finite number"),
    "step-count": (lambda rs: first(rs, "step").update(t=-1), "step field 't' must be a count from 0 to 2**63-1"),
    "undo-count": (lambda rs: first(rs, "undo").update(episode=-1), "undo field 'episode' must be a count"),
    "episode-count": (lambda rs: first(rs, "episode").update(feedback=-1), "episode field 'feedback' must be a count"),
    "end-count": (lambda rs: first(rs, "end").update(episodes=2**63), "end field 'episodes' must be a count"),
    "resume-count": (lambda rs: first(rs, "resume").update(episodes=-3), "resume field 'episodes' must be a count"),
    "step-decision": (lambda rs: first(rs, "step").update(decision="maybe"), "step field 'decision' must be accept or reject"),
    "step-who": (lambda rs: first(rs, "step").update(who="teacher:nobody"), "step field 'who' must be human or teacher:"),
    "step-epsilon-above": (lambda rs: first(rs, "step").update(epsilon=1.5), "step field 'epsilon' must be in [0, 1]"),
    "step-epsilon-below": (lambda rs: first(rs, "step").update(epsilon=-0.25), "step field 'epsilon' must be in [0, 1]"),
    "step-response-ms": (lambda rs: first(rs, "step").update(response_ms=-1.0), "step field 'response_ms' must be a finite number ≥ 0"),
    "step-q": (lambda rs: first(rs, "step").update(q=[0.0, 0.0, 0.0]), "step field 'q' must be a list of 4 numbers"),
    "step-q-bool": (lambda rs: first(rs, "step").update(q=[0.0, True, 0.0, 0.0]), "step field 'q' must be a list of 4 finite numbers"),
    "episode-outcome": (lambda rs: first(rs, "episode").update(outcome="won"), "episode field 'outcome' must be goal, hazard or timeout"),
    "episode-explored-above": (lambda rs: first(rs, "episode").update(explored=1.25), "episode field 'explored' must be in [0, 1]"),
    "episode-explored-below": (lambda rs: first(rs, "episode").update(explored=-0.5), "episode field 'explored' must be in [0, 1]"),
    "episode-epsilon": (lambda rs: first(rs, "episode").update(epsilon=2.0), "episode field 'epsilon' must be in [0, 1]"),
    "end-reason": (lambda rs: first(rs, "end").update(reason="bored"), "end field 'reason' must be one of"),
    # _check_header: the header, its configuration and its layout
    "header-unknown-key": (lambda rs: rs[0].update(extra=1), "header has an unknown field 'extra'"),
    "header-created": (lambda rs: rs[0].update(created="yesterday"), "header field 'created' must be a UTC time"),
    "header-parent-key": (lambda rs: rs[0].update(parent={"log": "x", "step": 0, "other": 1}),
                          "header field 'parent' has an unknown field 'other'"),
    "header-parent-negative": (lambda rs: rs[0].update(parent={"log": "x", "step": -2}),
                               "header field 'parent.step' must not be negative"),
    "header-parent-missing": (lambda rs: rs[0].update(parent={"log": "x"}), "header field 'parent' is missing 'step'"),
    "header-parent-type": (lambda rs: rs[0].update(parent={"log": 5, "step": 0}),
                           "header field 'parent.log' must be a string"),
    "config-missing-key": (lambda rs: config(rs).pop("gamma"), "header field 'config' is missing 'gamma'"),
    "config-unknown-key": (lambda rs: config(rs).update(extra=1), "header field 'config' has an unknown field 'extra'"),
    "config-type": (lambda rs: config(rs).update(alpha="0.5"), "config field 'alpha' must be"),
    "config-out-of-range": (lambda rs: config(rs).update(cell_size=2**64), "bad configuration: cell_size must be at most 1000"),
    "layout-unknown-key": (lambda rs: config(rs)["layout"].update(extra=1), "config field 'layout' has an unknown field"),
    "layout-cell": (lambda rs: config(rs)["layout"].update(goal=[0.5, 1]),
                    "layout field 'goal' must hold [row, col] pairs of whole numbers"),
    "config-values": (lambda rs: config(rs).update(alpha=7.0), "bad configuration"),
    "config-preset": (lambda rs: config(rs).update(preset="fastest"), "config field 'preset' must be one of"),
    "header-seed": (lambda rs: rs[0].update(seed=rs[0]["seed"] + 1), "header field 'seed' is"),
    # _settle: the records follow each other as a session makes them
    "step-order": (lambda rs: first(rs, "step").update(step=5), "step 5 out of order (field 'step': expected 0)"),
    "step-episode": (lambda rs: first(rs, "step").update(episode=1), "step of episode 1 while episode 0 is running"),
    "step-state": (lambda rs: first(rs, "step").update(state=1000), "step field 'state' 1000 is not a cell of the layout"),
    "step-next-state": (lambda rs: first(rs, "step").update(next_state=1000),
                        "step field 'next_state' 1000 is not a cell of the layout"),
    "step-action": (lambda rs: first(rs, "step").update(action=7), "step field 'action' 7 is not 0-3"),
    "step-t": (lambda rs: first(rs, "step").update(t=30), "step field 't' 30 is not below config.max_steps 30"),
    "undo-step": (lambda rs: first(rs, "undo").update(step=0), "undo of step 0, but the last step is"),
    "undo-t": (lambda rs: first(rs, "undo").update(t=29), "undo field 't' is 29, but step"),
    "episode-order": (lambda rs: first(rs, "episode").update(episode=4), "episode 4 out of order"),
    "resume-budget": (lambda rs: first(rs, "resume").update(episodes=1), "resume field 'episodes' 1 must exceed the budget"),
    # _check_end: the end record agrees with the records before it
    "end-steps": (lambda rs: first(rs, "end").update(steps=first(rs, "end")["steps"] + 1), "end field 'steps' is"),
    "end-episodes": (lambda rs: first(rs, "end").update(episodes=0), "end field 'episodes' is 0, but the log has"),
    "end-completed": (lambda rs: config(rs).update(episodes=5), "end field 'reason' is completed after 2 of 5 episodes"),
    "end-q-rows": (lambda rs: last(rs, "end").update(q=[]), "end field 'q' must be a list of"),
    "end-q-row": (lambda rs: last(rs, "end")["q"].__setitem__(0, [0.0, "x", 0.0, 0.0]),
                  "end field 'q' must be a list of 4 finite numbers"),
}


def test_a_line_that_is_no_object_is_refused_in_a_log_without_a_chain(tmp_path):
    """Schema 1 has no chain: there the record check alone refuses a line that is not an object."""
    log = as_older_schema(_real_log(tmp_path, schema=2), schema=1)
    lines = log.read_bytes().splitlines(keepends=True)
    log.write_bytes(b"".join([*lines[:2], b"[1, 2, 3]\n", *lines[2:]]))
    with pytest.raises(LogFormatError, match=r":3: a record must be a JSON object"):
        read_log(log)


@pytest.fixture(scope="module")
def original(tmp_path_factory) -> bytes:
    return _real_log(tmp_path_factory.mktemp("sessions")).read_bytes()


def test_the_log_forged_unchanged_reads(tmp_path, original):
    log = tmp_path / "forged.jsonl"
    log.write_bytes(original)
    forge(log, lambda records: None)
    assert read_log(log).lines == len(original.splitlines())


@pytest.mark.parametrize("case", list(CASES))
def test_each_field_check_refuses_its_field_with_the_chain_recomputed(tmp_path: Path, original, case):
    edit, message = CASES[case]
    log = tmp_path / "forged.jsonl"
    log.write_bytes(original)
    forge(log, edit)
    with pytest.raises(LogFormatError) as refused:
        read_log(log)
    text = str(refused.value)
    assert text.startswith(f"{log}:") and message in text, text
    assert "hash chain" not in text
