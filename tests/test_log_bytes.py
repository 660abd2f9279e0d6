"""The bytes of a session log do not change when the writer is made faster.

Each case runs a fixed, seeded session with a fixed ``created`` time and version, and compares
the SHA-256 of the whole file with the one the writer produced before its hot path was tuned
(recorded from that code). Any change to any byte of any line — a float's text, a key's order,
a digest of the hash chain — changes it. Every log also passes ``replay --verify``.

The hashes were recorded from schema 2 logs. A schema 3 log (what the writer writes now) must
be that same file but for its header's schema number: with the number set back to 2 and the
chain computed again (:func:`conftest.as_older_schema`) it hashes to the recorded value.

Two cases changed when the log began to record only the human reward that entered an update
(an accept's reward in ``replace`` and ``veto`` is 0 now): :data:`BEFORE` keeps their hashes
from the code before that rule, and ``Session(schema=2)`` — what verify uses for a schema 2
log — must still write exactly those bytes, which must still verify. Their schema 2 files as
written between that rule and schema 3 (the current records under a schema 2 header) are
refused: the header's schema decides which rules replay follows.
"""

from __future__ import annotations

import datetime as real_dt
import functools
import hashlib
import subprocess
import sys
import types
from pathlib import Path

import pytest

from tui_irl.session import Session, SessionConfig, open_log, read_log, verify
from tui_irl.session import replay as replay_module
from tui_irl.session import writer as writer_module
from tui_irl.session.replay import OLD_RULES_NOTE

from conftest import as_older_schema, run_logged


class _FixedDatetime(real_dt.datetime):
    @classmethod
    def now(cls, tz=None):
        return cls(2026, 1, 2, 3, 4, 5, 678000, tzinfo=tz)


@pytest.fixture
def fixed_header(monkeypatch):
    """Freeze the two header fields that vary between runs: ``created`` and ``version``."""
    monkeypatch.setattr(writer_module, "_dt", types.SimpleNamespace(datetime=_FixedDatetime,
                                                                    timezone=real_dt.timezone))
    monkeypatch.setattr(writer_module, "__version__", "0.0.0-fixed")


def _person_run(config: SessionConfig, folder: Path, *, undo_every: int = 0) -> Path:
    writer = open_log(config, folder)
    session = Session(config, sink=writer)
    k = 0
    while not session.finished:
        p = session.propose()
        decision = "reject" if (p.action + k) % 3 == 0 else "accept"
        session.feedback(decision, human_reward=[None, 2.5, -0.75, 1e-300][k % 4],
                         response_ms=[100.0 + k, 0.1 * k, 1234.5][k % 3])
        k += 1
        if k % 11 == 0:
            session.undo()
    session.extend(2)
    while not session.finished:
        session.teacher_step()
    session.close()
    return writer.path


CASES = {
    # the benchmark's loop: teacher none, default preset
    "none": (run_logged, dict(teacher="none", seed=1, episodes=40), 0,
             "50a4ae4f86653d95847abb79537792fc39aadcb0a541327a8ba002294b8979fb"),
    "noisy-undo": (run_logged, dict(teacher="noisy:0.3", alpha=0.5, epsilon=0.6, seed=5, episodes=15), 13,
                   "2116d42f3b34e576bebe0ee72bd50f225d57882af8d09296bd8dca2aaea54758"),
    "sarsa-veto": (run_logged, dict(algo="sarsa", mode="veto", teacher="noisy:0.2", alpha=0.5, seed=7,
                                      episodes=12), 9, "722f5f468bea0c738eb8e87c7917020e98c2c8044d68ffec408eac242bf806bc"),
    "negative-zero": (run_logged, dict(teacher="noisy:0.5", reward_size=0.0, alpha=0.5, seed=4, episodes=8),
                      0, "525f01aa946d67932e7e1a18e0b1ec97c09339e55f1de1ef5921f87b63df6602"),
    "person": (_person_run, dict(mode="shape", alpha=0.5, seed=8, episodes=3), 0, "0d45480575cd67b4a2605e9c8248a73c96a4007fd8ef3889559d29b469d846f7"),
}


BEFORE = {
    "noisy-undo": "95b427a2b61074c895c7361b13636e625de86a3aa192a13bcbb53dc9217edd7d",
    "sarsa-veto": "c30578f19a73ef1714a41b1c7ee2a87c652b845d26319ea29f8a0c76e0ec0980",
}
"""The hashes of the cases whose bytes the human-reward rule changed, written by the code before it."""


@pytest.fixture
def replays(monkeypatch) -> list:
    """Every session verify builds, counted: one per log checked."""
    made: list = []
    real = replay_module.Session

    def counted(*args, **kwargs):
        made.append(kwargs.get("schema"))
        return real(*args, **kwargs)

    monkeypatch.setattr(replay_module, "Session", counted)
    return made


@pytest.mark.parametrize("name", list(BEFORE))
def test_logs_written_before_the_human_reward_rule_are_remade_and_verify(fixed_header, tmp_path, monkeypatch,
                                                                         replays, name):
    import conftest

    monkeypatch.setattr(conftest, "Session", functools.partial(Session, schema=2))
    run, changes, undo_every, current = CASES[name]
    path = as_older_schema(run(SessionConfig(**changes), tmp_path, undo_every=undo_every))
    data = path.read_bytes()
    assert hashlib.sha256(data).hexdigest() == BEFORE[name] != current
    report = verify(read_log(path))
    assert report.ok, report.message
    assert OLD_RULES_NOTE in report.notes
    assert replays == [2]  # replayed once, by the rules of its schema


@pytest.mark.parametrize("name", list(CASES))
def test_a_seeded_session_writes_exactly_the_same_bytes(fixed_header, tmp_path, replays, name):
    run, changes, undo_every, expected = CASES[name]
    path = run(SessionConfig(**changes), tmp_path, undo_every=undo_every)
    data = path.read_bytes()
    assert data.startswith(b'{"type":"header","schema":3,')
    report = verify(read_log(path))
    assert report.ok, report.message
    assert OLD_RULES_NOTE not in report.notes and replays == [3]
    assert hashlib.sha256(as_older_schema(path).read_bytes()).hexdigest() == expected, data[:300]


@pytest.mark.parametrize("name", list(BEFORE))
def test_a_schema_2_log_with_the_current_records_is_refused(fixed_header, tmp_path, replays, name):
    """The file these cases wrote between the human-reward rule and schema 3: the current
    records under a schema 2 header. Replay follows the header (once): it differs."""
    run, changes, undo_every, expected = CASES[name]
    path = as_older_schema(run(SessionConfig(**changes), tmp_path, undo_every=undo_every))
    assert hashlib.sha256(path.read_bytes()).hexdigest() == expected
    report = verify(read_log(path))
    assert not report.ok and "human_reward differs" in report.message
    assert replays == [2]


def test_the_fixed_benchmark_log_passes_replay_verify(fixed_header, tmp_path):
    run, changes, undo_every, _ = CASES["noisy-undo"]
    path = run(SessionConfig(**changes), tmp_path, undo_every=undo_every)
    check = subprocess.run([sys.executable, "-m", "tui_irl", "replay", "--verify", str(path)],
                           capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
