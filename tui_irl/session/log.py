"""Reading session logs: JSON Lines, schema 1, validated as they are read.

Schema 1 (documented in full in the README, "Session log format")::

    {"type": "header", "schema": 1, "tool": "tui-irl", "version": ..., "created": ...,
     "seed": ..., "config": {...}, "parent": null}
    {"type": "step", "step": 0, "episode": 0, "t": 0, "state": 5, "action": 3, ...}
    {"type": "undo", "step": 41, "episode": 3, "t": 5}
    {"type": "episode", "episode": 0, "steps": 12, "env_reward": 10.0, ...}
    {"type": "end", "reason": "completed", "steps": ..., "episodes": ..., "q": [[...], ...]}

A broken line is reported as ``file:line: what is wrong``; a last line cut off by a crash is
dropped with a warning, so a crashed session's log still loads up to its last complete record.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from tui_irl.errors import LogFormatError
from tui_irl.session.config import ConfigError, SessionConfig

SCHEMA = 1
TOOL = "tui-irl"


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


_NUM = (int, float)
_OPT_NUM = (int, float, type(None))
_SCHEMAS: dict[str, dict[str, tuple]] = {
    "header": {"schema": (int,), "tool": (str,), "version": (str,), "created": (str,),
               "seed": (int,), "config": (dict,), "parent": (dict, type(None))},
    "step": {"step": (int,), "episode": (int,), "t": (int,), "state": (int,), "action": (int,),
             "explored": (bool,), "epsilon": _NUM, "decision": (str,), "who": (str,),
             "feedback": (bool,), "human_reward": _NUM, "env_reward": _NUM, "reward": _NUM,
             "executed": (bool,), "next_state": (int,), "terminated": (bool,),
             "truncated": (bool,), "q": (list,), "response_ms": _OPT_NUM},
    "undo": {"step": (int,), "episode": (int,), "t": (int,)},
    "episode": {"episode": (int,), "steps": (int,), "env_reward": _NUM, "human_reward": _NUM,
                "outcome": (str,), "epsilon": _NUM, "explored": _NUM, "feedback": (int,),
                "decisions": (int,)},
    "end": {"reason": (str,), "steps": (int,), "episodes": (int,), "epsilon": _NUM, "q": (list,)},
    "resume": {"episodes": (int,)},
}
_TYPE_NAMES = {int: "a whole number", float: "a number", str: "a string", bool: "true or false",
               list: "a list", dict: "an object", type(None): "null"}


@dataclass
class SessionLog:
    """A session log read back and validated.

    ``records`` keeps every record after the header in file order (each a dict with its
    ``line`` number added as ``_line``); :attr:`steps` and :attr:`episodes` are what remains
    after undo records took steps back.
    """

    path: Path
    header: dict
    config: SessionConfig
    records: list[dict]
    warnings: list[str] = field(default_factory=list)
    steps: list[dict] = field(default_factory=list)
    episodes: list[dict] = field(default_factory=list)
    undos: int = 0

    @property
    def end(self) -> dict | None:
        """The closing ``end`` record, or None if the session did not close cleanly."""
        last = self.records[-1] if self.records else None
        return last if last is not None and last["type"] == "end" else None

    @property
    def parent(self) -> dict | None:
        """``{"log": ..., "step": ...}`` for a branched session."""
        return self.header.get("parent")

    @property
    def study(self) -> dict | None:
        """``{name, participant, condition, position, protocol_sha256}`` for a study's session."""
        return self.header.get("study")


STUDY_FIELDS = {"name": (str,), "participant": (str,), "condition": (str,), "position": (int,),
                "protocol_sha256": (str,)}
"""The optional header object ``study`` (a session of a study; ``condition`` is ``"practice"``
for the practice session, whose ``position`` is 0)."""


def _check_study(header: dict, where: str) -> None:
    study = header.get("study")
    if study is None:
        return
    if not isinstance(study, dict):
        raise LogFormatError(f"{where}: header field 'study' must be an object, not {study!r}")
    for key, types in STUDY_FIELDS.items():
        value = study.get(key)
        if not isinstance(value, types) or isinstance(value, bool):
            raise LogFormatError(f"{where}: header study field {key!r} is missing or not {_TYPE_NAMES[types[0]]}")


def _check_record(rec: object, where: str) -> dict:
    if not isinstance(rec, dict):
        raise LogFormatError(f"{where}: a record must be a JSON object")
    kind = rec.get("type")
    schema = _SCHEMAS.get(kind) if isinstance(kind, str) else None
    if schema is None:
        raise LogFormatError(f"{where}: unknown record type {kind!r}")
    for key, types in schema.items():
        if key not in rec:
            raise LogFormatError(f"{where}: {kind} record is missing {key!r}")
        value = rec[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            want = " or ".join(_TYPE_NAMES[t] for t in types if not (t is int and float in types))
            raise LogFormatError(f"{where}: {kind} field {key!r} must be {want}, not {value!r}")
    return rec


def read_log(path: str | Path) -> SessionLog:
    """Read and validate a session log.

    Raises:
        LogFormatError: ``file:line: what is wrong`` for anything but a cut-off last line, which
            is dropped with a warning in :attr:`SessionLog.warnings`.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except IsADirectoryError:
        raise LogFormatError(f"{p}: is a folder, not a session log") from None
    except OSError as exc:
        raise LogFormatError(f"{p}: cannot read: {_reason(exc)}") from None
    if not data.strip():
        raise LogFormatError(f"{p}: empty file, not a tui-irl session log")
    lines = data.split(b"\n")
    complete = data.endswith(b"\n")
    if complete:
        lines.pop()
    warnings: list[str] = []
    records: list[dict] = []
    header: dict | None = None
    last = len(lines)
    for number, raw in enumerate(lines, start=1):
        where = f"{p}:{number}"
        try:
            rec = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as exc:
            if number == last and not complete:
                warnings.append(f"{where}: last line is incomplete (cut off by a crash?); ignored")
                break
            if number == 1:
                raise LogFormatError(f"{where}: not a tui-irl session log (not JSON Lines)") from None
            detail = exc.msg if isinstance(exc, json.JSONDecodeError) else str(exc)
            raise LogFormatError(f"{where}: not valid JSON ({detail})") from None
        if number == 1:
            if not isinstance(rec, dict) or rec.get("type") != "header" or rec.get("tool") != TOOL:
                raise LogFormatError(f"{where}: not a tui-irl session log (no header line)")
            if rec.get("schema") != SCHEMA:
                raise LogFormatError(
                    f"{where}: unknown log schema {rec.get('schema')!r} (this tui-irl reads schema {SCHEMA})"
                )
            header = _check_record(rec, where)
            _check_study(header, where)
            continue
        _check_record(rec, where)
        if rec["type"] == "header":
            raise LogFormatError(f"{where}: a second header inside the log")
        if records and records[-1]["type"] == "end" and rec["type"] != "resume":
            raise LogFormatError(f"{where}: record after the end record")
        if rec["type"] == "resume" and (not records or records[-1]["type"] != "end"):
            raise LogFormatError(f"{where}: a resume record must follow an end record")
        rec["_line"] = number
        records.append(rec)
    if not complete and lines and not warnings:
        warnings.append(f"{p}:{last}: last line has no newline (cut off by a crash?)")
    if header is None:
        raise LogFormatError(f"{p}:1: not a tui-irl session log (the header line is cut off)")
    try:
        config = SessionConfig.from_dict(header["config"])
    except ConfigError as exc:
        raise LogFormatError(f"{p}:1: bad configuration: {exc}") from None
    log = SessionLog(path=p, header=header, config=config, records=records, warnings=warnings)
    _settle(log)
    return log


def _settle(log: SessionLog) -> None:
    """Apply undo records, checking that the records follow each other as a session makes them."""
    steps: list[dict] = []
    episodes: list[dict] = []
    n_actions = 4
    n_states = log.config.layout.n_cells
    for rec in log.records:
        kind = rec["type"]
        where = f"{log.path}:{rec['_line']}"
        if kind == "step":
            if rec["step"] != len(steps):
                raise LogFormatError(f"{where}: step {rec['step']} out of order (expected {len(steps)})")
            if rec["episode"] != len(episodes):
                raise LogFormatError(
                    f"{where}: step of episode {rec['episode']} while episode {len(episodes)} is running"
                )
            for key in ("state", "next_state"):
                if not 0 <= rec[key] < n_states:
                    raise LogFormatError(f"{where}: {key} {rec[key]} is not a cell of the layout")
            if not 0 <= rec["action"] < n_actions:
                raise LogFormatError(f"{where}: action {rec['action']} is not 0-3")
            if rec["decision"] not in ("accept", "reject"):
                raise LogFormatError(f"{where}: decision must be accept or reject, not {rec['decision']!r}")
            if len(rec["q"]) != n_actions or not all(isinstance(v, _NUM) and not isinstance(v, bool) for v in rec["q"]):
                raise LogFormatError(f"{where}: q must be a list of {n_actions} numbers")
            if not all(math.isfinite(rec[k]) for k in ("human_reward", "env_reward", "reward")):
                raise LogFormatError(f"{where}: rewards must be finite numbers")
            steps.append(rec)
        elif kind == "undo":
            if not steps or rec["step"] != len(steps) - 1:
                raise LogFormatError(f"{where}: undo of step {rec['step']}, but the last step is {len(steps) - 1}")
            undone = steps.pop()
            ended = undone["terminated"] or undone["truncated"]
            if ended and episodes and episodes[-1]["episode"] == undone["episode"]:
                episodes.pop()
            log.undos += 1
        elif kind == "episode":
            if rec["episode"] != len(episodes):
                raise LogFormatError(f"{where}: episode {rec['episode']} out of order (expected {len(episodes)})")
            if rec["outcome"] not in ("goal", "hazard", "timeout"):
                raise LogFormatError(f"{where}: outcome must be goal, hazard or timeout, not {rec['outcome']!r}")
            episodes.append(rec)
    log.steps = steps
    log.episodes = episodes


class MemoryLog:
    """A sink that keeps a session's records in memory, shaped as :func:`read_log` reads them.

    For sessions run without a log file (``--no-log``) and for tests: :meth:`log` gives a
    :class:`SessionLog` that the analysis reads like any other.
    """

    def __init__(self, config: SessionConfig) -> None:
        self.config = config
        self.records: list[dict] = []

    def step(self, step) -> None:
        self.records.append(step.as_record())

    def undo(self, step: int, episode: int, t: int, state: int) -> None:
        self.records.append({"type": "undo", "step": step, "episode": episode, "t": t})

    def episode(self, episode) -> None:
        self.records.append(episode.as_record())

    def resume(self, session, episodes: int) -> None:
        self.records.append({"type": "resume", "episodes": episodes})

    def end(self, session, reason: str) -> None:
        self.records.append({
            "type": "end", "reason": reason, "steps": session.step_count,
            "episodes": len(session.episodes), "epsilon": session.agent.epsilon,
            "q": session.q.tolist(),
        })

    def log(self) -> SessionLog:
        """The records so far as a :class:`SessionLog`."""
        records = [dict(r, _line=i) for i, r in enumerate(self.records, start=2)]
        header = {"type": "header", "schema": SCHEMA, "tool": TOOL, "config": self.config.to_dict(),
                  "seed": self.config.seed, "parent": None}
        log = SessionLog(path=Path("<memory>"), header=header, config=self.config, records=records)
        _settle(log)
        return log
