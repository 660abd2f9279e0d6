"""Reading session logs: JSON Lines, schema 3, 2 (both hash-chained) or 1, validated as they are read.

Schema 3 (documented in full in docs/reference/log-format.md)::

    {"type":"header","schema":3,"tool":"tui-irl","version":...,"created":...,"seed":...,
     "config":{...},"parent":null,"hash":"…"}
    {"type":"step","step":0,"episode":0,"t":0,"state":5,"action":3,...,"hash":"…"}
    {"type":"undo","step":41,"episode":3,"t":5,"hash":"…"}
    {"type":"episode","episode":0,"steps":12,"env_reward":10.0,...,"hash":"…"}
    {"type":"end","reason":"completed","steps":...,"episodes":...,"q":[[...],...],"hash":"…"}

Schema 2 has the same lines; its records follow the older rules (a step's ``human_reward`` is
the reward given, used by the update or not; a SARSA veto of the entry of an update that waits
shows that update's value), and a fitted teacher's header has no ``teacher_model``: replay
makes a log's records by the rules of its schema (:class:`~tui_irl.session.loop.Session`'s
``schema``). Schema 1 is schema 2 without ``hash``. Every field is checked: its type, its
range, its enumeration, the order of the keys, and how records follow each other; a schema 2
or 3 log's hash chain (:mod:`tui_irl.session.logline`) must hold on every line. Anything wrong
is reported as ``file:line: what is wrong``; a last line cut off by a crash is dropped with a
warning, so a crashed session's log still loads up to its last complete record.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from tui_irl.base.errors import LogFormatError, UserError
from tui_irl.base.files import UnreadableFile, read_regular
from tui_irl.base.limits import MAX_LOG_BYTES
from tui_irl.session.config import PRESETS, SessionConfig
from tui_irl.session.logline import CHAINED, HASH_DIGITS, SCHEMA, SELF_CONTAINED, TOOL, digest, split_hash
from tui_irl.session.records import (
    COUNT,
    DECISIONS,
    END_REASONS,
    INT64,
    LAYOUT,
    N_ACTIONS,
    OUTCOMES,
    PARENT,
    RECORDS,
    STUDY,
    TEACHER_MODEL,
    config_shape,
    header_shape,
)
from tui_irl.session.shapes import Exactly, Flag, ListOf, Maybe, Number, Record, Shape, Text, Whole
from tui_irl.session.teacher import TEACHER_NAMES, parse_teacher

SCHEMAS = (1, 2, 3)
"""The schemas it reads (:data:`SCHEMA`, from :mod:`.logline`, is the one it writes)."""


class NotASessionLog(LogFormatError):
    """The file is not a tui-irl session log at all (empty, not JSON Lines, no header line).

    Commands that read every log of a folder skip such a file with a warning.
    """


class LogTampered(LogFormatError):
    """A hash-chained log whose chain breaks: a line was changed, removed or moved after it was written.

    ``replay --verify`` reports it as a difference (exit status 1); every other reader refuses
    the log as it refuses a damaged one.
    """

    reason = "this line, or one before it, was changed, removed or moved"

    def __init__(self, path: Path, line: int) -> None:
        super().__init__(f"{path}:{line}: the hash chain breaks here: {self.reason}")
        self.path = path
        self.line = line
        """The first line whose digest does not hold."""


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


_INT = (int,)
_NUM = (int, float)


def _types(shape: Shape) -> tuple:
    """The JSON types a field of ``shape`` may hold, as Python types."""
    if isinstance(shape, Maybe):
        return (*_types(shape.inner), type(None))
    if isinstance(shape, Exactly):
        return (type(shape.value),)
    return {Whole: _INT, Number: _NUM, Text: (str,), Flag: (bool,), ListOf: (list,), Record: (dict,)}[type(shape)]


def _spec(record: Record) -> dict[str, tuple]:
    """Each field of a declared record (:mod:`.records`) with its JSON types, in the writer's order."""
    return {key: _types(shape) for key, shape in record.fields.items()}


_HEADER_SHAPE = header_shape()
_HEADER: dict[str, tuple] = {k: t for k, t in _spec(_HEADER_SHAPE).items() if k not in _HEADER_SHAPE.optional}
_HEADER_OPTIONAL_3: dict[str, tuple] = {k: t for k, t in _spec(_HEADER_SHAPE).items() if k in _HEADER_SHAPE.optional}
_HEADER_OPTIONAL: dict[str, tuple] = {k: t for k, t in _HEADER_OPTIONAL_3.items() if k != "teacher_model"}
"""Schema 3 adds ``teacher_model``: what a ``model:PATH`` teacher decides by (:data:`_TEACHER_MODEL`)."""
_RECORDS: dict[str, dict[str, tuple]] = {kind: _spec(record) for kind, record in RECORDS.items()}
_KEY_ORDER = {kind: tuple(spec) for kind, spec in _RECORDS.items()}
_KEY_ORDER_2 = {kind: (*keys, "hash") for kind, keys in _KEY_ORDER.items()}
_PARENT = _spec(PARENT)
_STUDY = _spec(STUDY)
_TEACHER_MODEL = _spec(TEACHER_MODEL)
"""A fitted teacher's header field (schema 3, :data:`.records.TEACHER_MODEL`), written by
:meth:`.model_teacher.FittedRates.to_record`."""
MAX_MODEL_SOURCES = TEACHER_MODEL.fields["sources"].most  # type: ignore[attr-defined]
"""The most source logs a fitted teacher's header may name."""
_SHA256 = re.compile(r"[0-9a-f]{64}")
_LARGEST = 2**1023
"""Whole numbers beyond this are no doubles: a field that holds a number refuses them."""
_CONFIG: dict[str, tuple] = _spec(config_shape())
"""The JSON types of a header's ``config``, from the configuration's declaration."""
_LAYOUT: dict[str, tuple] = _spec(LAYOUT)
_INT64 = INT64
"""The largest count a configuration may hold (what numpy's integers hold)."""
_TYPE_NAMES = {int: "a whole number", float: "a number", str: "a string", bool: "true or false",
               list: "a list", dict: "an object", type(None): "null"}
_NONNEGATIVE = {kind: tuple(k for k, shape in record.fields.items() if shape is COUNT)
                for kind, record in RECORDS.items()}
"""The counts of each record: from 0 to 2**63-1."""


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
    lines: int = 0
    """Complete lines read (the header included)."""

    @property
    def schema(self) -> int:
        """The log's schema: 3 the current records, 2 the older ones; 1 has no hash chain."""
        return self.header.get("schema", SCHEMA)

    @property
    def teacher_model(self) -> dict | None:
        """A fitted teacher's rates and sources (schema 3, teacher ``model:PATH``), else None."""
        return self.header.get("teacher_model")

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



def _pairs(pairs: list) -> dict:
    record = dict(pairs)
    if len(record) != len(pairs):
        seen: set = set()
        for key, _ in pairs:
            if key in seen:
                raise _Duplicate(key)
            seen.add(key)
    return record


class _Damaged(ValueError):
    """A line that is a log's line, damaged (not a sign of a file that is no log at all)."""


class _Duplicate(ValueError):
    """A JSON object names a key twice."""


_decode = json.JSONDecoder(object_pairs_hook=_pairs).decode


def _want(types: tuple) -> str:
    return " or ".join(_TYPE_NAMES[t] for t in types if not (t is int and float in types))


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_fields(rec: dict, spec: dict[str, tuple], where: str, kind: str, whole: str | None = None) -> None:
    for key, types in spec.items():
        if key not in rec:
            raise LogFormatError(f"{where}: {whole or kind + ' record'} is missing {key!r}")
        value = rec[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            raise LogFormatError(f"{where}: {kind} field {key!r} must be {_want(types)}, not {_show(value)}")
        if (isinstance(value, float) and not math.isfinite(value)) or (
                float in types and isinstance(value, int) and abs(value) > _LARGEST):
            raise LogFormatError(f"{where}: {kind} field {key!r} must be a finite number, not {_show(value)}")


def _no_unknown_fields(value: dict, spec: dict[str, tuple], where: str, whole: str) -> None:
    """Every key of the object ``value`` (named ``whole`` in messages) must be one of ``spec``'s."""
    for key in value:
        if key not in spec:
            raise LogFormatError(f"{where}: {whole} has an unknown field {_show(key)}")


def _check_keys(rec: dict, order: tuple, where: str, kind: str) -> None:
    """The record's keys must be the schema's, in the writer's order."""
    keys = tuple(rec)
    if keys == order:
        return
    for key in keys:
        if key not in order:
            raise LogFormatError(f"{where}: {kind} record has an unknown field {_show(key)}")
    for key in order:
        if key not in rec:
            raise LogFormatError(f"{where}: {kind} record is missing {key!r}")
    raise LogFormatError(f"{where}: {kind} record's fields are out of order ({', '.join(keys)})")


def _numbers(values: object, n: int, where: str, name: str) -> None:
    if not isinstance(values, list) or len(values) != n:
        raise LogFormatError(f"{where}: {name} must be a list of {n} numbers")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and not math.isfinite(v)):
            raise LogFormatError(f"{where}: {name} must be a list of {n} finite numbers, not {_show(v)}")


def _check_record(rec: object, where: str, schema: int) -> dict:
    """Types, ranges and enumerations of one record after the header."""
    if not isinstance(rec, dict):
        raise LogFormatError(f"{where}: a record must be a JSON object")
    kind = rec.get("type")
    if not isinstance(kind, str) or kind not in _RECORDS:
        raise LogFormatError(f"{where}: unknown record type {_show(kind)} "
                             f"(field 'type' must be {', '.join(_RECORDS)})")
    spec = _RECORDS[kind]
    _check_keys(rec, _KEY_ORDER_2[kind] if schema >= CHAINED else _KEY_ORDER[kind], where, kind)
    _check_fields(rec, spec, where, kind)
    for key in _NONNEGATIVE.get(kind, ()):
        if not 0 <= rec[key] <= _INT64:
            raise LogFormatError(f"{where}: {kind} field {key!r} must be a count from 0 to 2**63-1, "
                                 f"not {_show(rec[key])}")
    if kind == "step":
        if rec["decision"] not in DECISIONS:
            raise LogFormatError(f"{where}: step field 'decision' must be accept or reject, "
                                 f"not {_show(rec['decision'])}")
        _check_who(rec["who"], where)
        if not 0 <= rec["epsilon"] <= 1:
            raise LogFormatError(f"{where}: step field 'epsilon' must be in [0, 1], not {rec['epsilon']!r}")
        rt = rec["response_ms"]
        if rt is not None and (not math.isfinite(rt) or rt < 0):
            raise LogFormatError(f"{where}: step field 'response_ms' must be a finite number ≥ 0 or null, "
                                 f"not {rt!r}")
        _numbers(rec["q"], N_ACTIONS, where, "step field 'q'")
    elif kind == "episode":
        if rec["outcome"] not in OUTCOMES:
            raise LogFormatError(f"{where}: episode field 'outcome' must be goal, hazard or timeout, "
                                 f"not {_show(rec['outcome'])}")
        if not 0 <= rec["explored"] <= 1:
            raise LogFormatError(f"{where}: episode field 'explored' must be in [0, 1], not {rec['explored']!r}")
        if not 0 <= rec["epsilon"] <= 1:
            raise LogFormatError(f"{where}: episode field 'epsilon' must be in [0, 1], not {rec['epsilon']!r}")
    elif kind == "end":
        if rec["reason"] not in END_REASONS:
            raise LogFormatError(f"{where}: end field 'reason' must be one of {', '.join(END_REASONS)}, "
                                 f"not {_show(rec['reason'])}")
    return rec


def _check_who(who: str, where: str) -> None:
    if who != "human" and not (who.startswith("teacher:") and who[8:] in TEACHER_NAMES):
        raise LogFormatError(
            f"{where}: step field 'who' must be human or teacher:<{'|'.join(TEACHER_NAMES)}>, not {_show(who)}"
        )


def _check_header(rec: dict, where: str) -> SessionConfig:
    """Every field of the header, and its configuration; returns the configuration."""
    schema = rec["schema"]
    spec = dict(_HEADER)
    if schema >= CHAINED:
        spec["hash"] = (str,)
    optional = _HEADER_OPTIONAL_3 if schema >= SELF_CONTAINED else _HEADER_OPTIONAL
    for key in rec:
        if key not in spec and key not in optional:
            raise LogFormatError(f"{where}: header has an unknown field {_show(key)}")
    _check_fields(rec, spec, where, "header")
    try:
        _dt.datetime.fromisoformat(rec["created"].replace("Z", "+00:00"))
    except ValueError:
        raise LogFormatError(f"{where}: header field 'created' must be a UTC time (ISO 8601), "
                             f"not {_show(rec['created'])}") from None
    parent = rec["parent"]
    if parent is not None:
        _sub_object(parent, _PARENT, where, "parent", optional=("frame",))
    if "study" in rec:
        _sub_object(rec["study"], _STUDY, where, "study")
    config = rec["config"]
    _no_unknown_fields(config, _CONFIG, where, "header field 'config'")
    _check_fields(config, _CONFIG, where, "config", "header field 'config'")
    layout = config["layout"]
    _no_unknown_fields(layout, _LAYOUT, where, "config field 'layout'")
    _check_fields(layout, _LAYOUT, where, "layout", "config field 'layout'")
    for key in ("goal", "start", "hazards", "shelves"):
        cells = [layout[key]] if key in ("goal", "start") else layout[key]
        for cell in cells:
            if cell is not None and (not isinstance(cell, list) or len(cell) != 2
                                     or not all(type(v) is int for v in cell)):
                raise LogFormatError(f"{where}: layout field {key!r} must hold [row, col] pairs of whole numbers, "
                                     f"not {_show(cell)}")
    try:
        cfg = SessionConfig.from_dict(config)
    except UserError as exc:
        raise LogFormatError(f"{where}: bad configuration: {exc}") from None
    except (TypeError, ValueError, OverflowError) as exc:  # a value the checks above let through
        raise LogFormatError(f"{where}: bad configuration: {exc}") from None
    _check_teacher_model(rec, cfg, where, schema)
    if cfg.preset is not None and (not isinstance(cfg.preset, str) or cfg.preset not in PRESETS):
        raise LogFormatError(f"{where}: config field 'preset' must be one of {', '.join(PRESETS)} or null, "
                             f"not {_show(cfg.preset)}")
    if isinstance(rec["seed"], bool) or rec["seed"] != cfg.seed:
        raise LogFormatError(f"{where}: header field 'seed' is {rec['seed']}, but config.seed is {cfg.seed}")
    return cfg


def _check_teacher_model(rec: dict, cfg: SessionConfig, where: str, schema: int) -> None:
    """A schema 3 header holds ``teacher_model`` exactly when its teacher is ``model:PATH``."""
    fitted = parse_teacher(cfg.teacher).name == "model"
    if "teacher_model" not in rec:
        if fitted and schema >= SELF_CONTAINED:
            raise LogFormatError(f"{where}: header is missing 'teacher_model' (the fitted rates of its "
                                 f"teacher {_show(cfg.teacher)})")
        return
    if not fitted:
        raise LogFormatError(f"{where}: header field 'teacher_model' is for a model:PATH teacher only, "
                             f"not {_show(cfg.teacher)}")
    model = rec["teacher_model"]
    if not isinstance(model, dict):
        raise LogFormatError(f"{where}: header field 'teacher_model' must be an object, not {_show(model)}")
    _sub_object(model, _TEACHER_MODEL, where, "teacher_model")
    name = "header field 'teacher_model."
    if tuple(model) != tuple(_TEACHER_MODEL):
        raise LogFormatError(f"{where}: {name[:-1]}' has its fields out of order ({', '.join(model)})")
    _rates(model["pooled"], where, name + "pooled'", pooled=True)
    n_cells = cfg.layout.n_cells
    if len(model["states"]) != n_cells:
        raise LogFormatError(f"{where}: {name}states' must hold one pair per cell of the layout ({n_cells}), "
                             f"not {len(model['states'])}")
    for pair in model["states"]:
        _rates(pair, where, name + "states'", pooled=False)
    if not 1 <= model["decisions"] <= _INT64:
        raise LogFormatError(f"{where}: {name}decisions' must be a count from 1 to 2**63-1, "
                             f"not {_show(model['decisions'])}")
    sources = model["sources"]
    if not 1 <= len(sources) <= MAX_MODEL_SOURCES:
        raise LogFormatError(f"{where}: {name}sources' must name 1 to {MAX_MODEL_SOURCES:,} logs, not {len(sources):,}")
    for digest_text in sources:
        if not isinstance(digest_text, str) or not _SHA256.fullmatch(digest_text):
            raise LogFormatError(f"{where}: {name}sources' must hold SHA-256 digests (64 hex digits, "
                                 f"lower case), not {_show(digest_text)}")


def _rates(pair: object, where: str, name: str, *, pooled: bool) -> None:
    """``[optimal, non-optimal]`` accept rates: numbers in [0, 1] (null too, where not ``pooled``)."""
    what = ("must be a pair of accept rates in [0, 1]" if pooled
            else "must hold pairs of accept rates in [0, 1] or null (the pooled rate)")
    if not isinstance(pair, list) or len(pair) != 2:
        raise LogFormatError(f"{where}: {name} {what}, not {_show(pair)}")
    for v in pair:
        if v is None and not pooled:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 1:  # NaN fails the bounds
            raise LogFormatError(f"{where}: {name} {what}, not {_show(v)}")


def _sub_object(value: dict, spec: dict, where: str, name: str, *, optional: tuple = ()) -> None:
    for key in value:
        if key not in spec:
            raise LogFormatError(f"{where}: header field {name!r} has an unknown field {_show(key)}")
    for key, types in spec.items():
        if key not in value:
            if key in optional:
                continue
            raise LogFormatError(f"{where}: header field {name!r} is missing {key!r}")
        v = value[key]
        if not isinstance(v, types) or isinstance(v, bool):
            raise LogFormatError(f"{where}: header field '{name}.{key}' must be {_want(types)}, not {_show(v)}")
        if types == _INT and v < 0:
            raise LogFormatError(f"{where}: header field '{name}.{key}' must not be negative, not {v}")


def _parse(raw: bytes, where: str) -> object:
    """One line as JSON; ValueError (with the reason) if it is not."""
    if raw.endswith(b"\r"):
        raise _Damaged("the line ends with a carriage return (CRLF line endings)")
    try:
        return _decode(raw.decode("utf-8"))
    except _Duplicate as exc:
        raise _Damaged(f"the key {_show(exc.args[0])} appears twice") from None
    except RecursionError:
        raise ValueError("nested too deeply") from None
    except UnicodeDecodeError:
        raise ValueError("not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ValueError(exc.msg) from None


def read_log(path: str | Path) -> SessionLog:
    """Read and validate a session log.

    Raises:
        LogFormatError: ``file:line: what is wrong`` for anything but a cut-off last line, which
            is dropped with a warning in :attr:`SessionLog.warnings`.
    """
    p = Path(path)
    return _load(p, _read(p))


def read_log_and_digest(path: str | Path) -> tuple[SessionLog, str]:
    """:func:`read_log`, and the SHA-256 of the bytes it read (64 hex digits)."""
    p = Path(path)
    data = _read(p)
    return _load(p, data), hashlib.sha256(data).hexdigest()


def _read(p: Path) -> bytes:
    try:
        return read_regular(p, MAX_LOG_BYTES)  # not /dev/zero, a FIFO or a folder; not too big
    except UnreadableFile as exc:
        raise LogFormatError(f"{p}: cannot read: {exc}") from None


def _load(p: Path, data: bytes) -> SessionLog:
    """Validate the bytes ``data`` of the log at ``p``."""
    if not data.strip():
        raise NotASessionLog(f"{p}: empty file, not a tui-irl session log")
    if data.startswith(b"\xef\xbb\xbf"):
        raise LogFormatError(f"{p}:1: starts with a byte-order mark; not a session log as tui-irl writes it")
    lines = data.split(b"\n")
    complete = data.endswith(b"\n")
    if complete:
        lines.pop()
    warnings: list[str] = []
    records: list[dict] = []
    header: dict | None = None
    config: SessionConfig | None = None
    schema = SCHEMA
    previous = b""
    last = len(lines)
    read = 0
    for number, raw in enumerate(lines, start=1):
        where = f"{p}:{number}"
        try:
            rec = _parse(raw, where)
        except ValueError as exc:
            if number == last and not complete:
                warnings.append(f"{where}: last line is incomplete (cut off by a crash?); ignored")
                break
            if number == 1 and not isinstance(exc, _Damaged):
                raise NotASessionLog(f"{where}: not a tui-irl session log (not JSON Lines: {exc})") from None
            raise LogFormatError(f"{where}: not valid JSON ({exc})") from None
        if number == 1:
            if not isinstance(rec, dict) or rec.get("type") != "header" or rec.get("tool") != TOOL:
                raise NotASessionLog(f"{where}: not a tui-irl session log (line 1 is not a header: its "
                                     "'type' must be \"header\" and its 'tool' \"tui-irl\")")
            found = rec.get("schema")
            if isinstance(found, bool) or found not in SCHEMAS:
                raise LogFormatError(
                    f"{where}: unknown log schema {_show(found)} (header field 'schema': this tui-irl "
                    f"reads schemas {', '.join(map(str, SCHEMAS[:-1]))} and {SCHEMAS[-1]})"
                )
            schema = rec["schema"]  # one of SCHEMAS
            config = _check_header(rec, where)
            header = rec
        else:
            if isinstance(rec, dict) and rec.get("type") == "header":
                raise LogFormatError(f"{where}: a second header inside the log")
            rec = _check_record(rec, where, schema)
            if records and records[-1]["type"] == "end" and rec["type"] != "resume":
                raise LogFormatError(f"{where}: record after the end record")
            if rec["type"] == "resume" and (not records or records[-1]["type"] != "end"):
                raise LogFormatError(f"{where}: a resume record must follow an end record")
        if schema >= CHAINED:
            previous = _chain(raw, rec, previous, p, number, schema)
        if number > 1:
            rec["_line"] = number
            records.append(rec)
        read = number
    if not complete and lines and not warnings:
        warnings.append(f"{p}:{last}: last line has no newline (cut off by a crash?)")
    if header is None or config is None:
        raise NotASessionLog(f"{p}:1: not a tui-irl session log (the header line is cut off)")
    log = SessionLog(path=p, header=header, config=config, records=records, warnings=warnings, lines=read)
    _settle(log)
    return log


def _chain(raw: bytes, rec: dict, previous: bytes, p: Path, number: int, schema: int) -> bytes:
    """Check line ``number``'s digest against the chain; the digest for the next line."""
    where = f"{p}:{number}"
    parts = split_hash(raw)
    if parts is None or rec.get("hash") != parts[1] or len(parts[1]) != HASH_DIGITS:
        raise LogFormatError(f"{where}: field 'hash' must end the line as 32 hex digits (schema {schema})")
    body, carried = parts
    if digest(previous, body) != carried:
        raise LogTampered(p, number)
    del rec["hash"]  # checked: the records read back are the same in both schemas
    return carried.encode()


def _settle(log: SessionLog) -> None:
    """Apply undo records, checking that the records follow each other as a session makes them."""
    steps: list[dict] = []
    episodes: list[dict] = []
    n_states = log.config.layout.n_cells
    max_steps = log.config.max_steps
    budget = log.config.episodes
    for rec in log.records:
        kind = rec["type"]
        where = f"{log.path}:{rec['_line']}"
        if kind == "step":
            if rec["step"] != len(steps):
                raise LogFormatError(f"{where}: step {_show(rec['step'])} out of order (field 'step': "
                                     f"expected {len(steps)})")
            if rec["episode"] != len(episodes):
                raise LogFormatError(
                    f"{where}: step of episode {_show(rec['episode'])} while episode {len(episodes)} is running "
                    "(field 'episode')"
                )
            for key in ("state", "next_state"):
                if not 0 <= rec[key] < n_states:
                    raise LogFormatError(f"{where}: step field {key!r} {rec[key]} is not a cell of the layout")
            if not 0 <= rec["action"] < N_ACTIONS:
                raise LogFormatError(f"{where}: step field 'action' {rec['action']} is not 0-3")
            if rec["t"] >= max_steps:
                raise LogFormatError(f"{where}: step field 't' {rec['t']} is not below config.max_steps {max_steps}")
            steps.append(rec)
        elif kind == "undo":
            if not steps or rec["step"] != len(steps) - 1:
                raise LogFormatError(f"{where}: undo of step {_show(rec['step'])}, but the last step is "
                                     f"{len(steps) - 1} (field 'step')")
            undone = steps.pop()
            for key in ("episode", "t"):
                if rec[key] != undone[key]:
                    raise LogFormatError(f"{where}: undo field {key!r} is {_show(rec[key])}, but step "
                                         f"{rec['step']} has {undone[key]}")
            ended = undone["terminated"] or undone["truncated"]
            if ended and episodes and episodes[-1]["episode"] == undone["episode"]:
                episodes.pop()
            log.undos += 1
        elif kind == "episode":
            if rec["episode"] != len(episodes):
                raise LogFormatError(f"{where}: episode {_show(rec['episode'])} out of order (field 'episode': "
                                     f"expected {len(episodes)})")
            episodes.append(rec)
        elif kind == "end":
            _check_end(rec, where, steps, episodes, budget, n_states)
        elif kind == "resume":
            if rec["episodes"] <= budget:
                raise LogFormatError(f"{where}: resume field 'episodes' {rec['episodes']} must exceed "
                                     f"the budget {budget}")
            budget = rec["episodes"]
    log.steps = steps
    log.episodes = episodes


def _check_end(rec: dict, where: str, steps: list, episodes: list, budget: int, n_states: int) -> None:
    if rec["steps"] != len(steps):
        raise LogFormatError(f"{where}: end field 'steps' is {rec['steps']}, but the log has {len(steps)} steps")
    if rec["episodes"] != len(episodes):
        raise LogFormatError(f"{where}: end field 'episodes' is {rec['episodes']}, but the log has {len(episodes)}")
    if rec["reason"] == "completed" and len(episodes) < budget:
        raise LogFormatError(f"{where}: end field 'reason' is completed after {len(episodes)} of {budget} episodes")
    q = rec["q"]
    if not isinstance(q, list) or len(q) != n_states:
        raise LogFormatError(f"{where}: end field 'q' must be a list of {n_states} rows")
    for row in q:
        _numbers(row, N_ACTIONS, where, "end field 'q'")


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
