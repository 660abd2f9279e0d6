"""The configuration, the log and the protocol are declared once: the options, bounds, protocol checks, export,
log checks and published schemas follow them."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

import pytest

from tui_irl.core.agents import AGENTS
from tui_irl.session import config


def test_every_learning_rule_is_declared():
    assert set(config.ALGORITHMS) == set(AGENTS)


def test_a_preset_added_to_the_session_layer_is_an_option_of_the_command_line(monkeypatch):
    from tui_irl.cli.parser import build_parser as _parser

    monkeypatch.setitem(config.PRESETS, "slow", dict(config.PRESETS["paper-q"], alpha=0.0001))
    for command in ("train", "sweep", "serve"):
        args = _parser().parse_args([command, "--preset", "slow"])
        assert args.preset == "slow"


@pytest.mark.parametrize(("field", "value", "message"), [
    ("epsilon_min", 1.5, "epsilon_min must be in [0, 1], not 1.5"),
    ("cell_size", 2, "cell_size must be at least 4, not 2"),
    ("algo", "dqn", "algorithm must be one of q, sarsa, not 'dqn'"),
    ("mode", "ask", "mode must be one of replace, shape, veto, not 'ask'"),
    ("name", "a/b", "name 'a/b' must be 1-64 letters"),
])
def test_a_value_outside_its_declaration_is_refused_by_name(field, value, message):
    with pytest.raises(config.ConfigError, match="^" + message.replace("[", r"\[").replace("(", r"\(")):
        config.SessionConfig(**{field: value})


# --- the log's records ------------------------------------------------------------------------

def test_the_loop_makes_the_records_the_declaration_holds():
    from tui_irl.session.loop import STEP_FIELDS, Episode
    from tui_irl.session.records import RECORDS

    assert tuple(RECORDS["step"].fields) == ("type", *STEP_FIELDS)
    assert tuple(RECORDS["episode"].fields) == ("type", *Episode._fields)


def test_the_published_schema_is_the_one_the_declaration_makes():
    from tui_irl.session.records import schema_text

    published = Path(__file__).resolve().parent.parent / "docs" / "log-schema.json"
    assert published.read_text(encoding="utf-8") == schema_text(), (
        "run: python -m tui_irl.session.records docs/log-schema.json")


def _session_log(tmp_path: Path, **config) -> Path:
    from tui_irl.session import Session, SessionConfig, open_log

    c = SessionConfig(**config)
    w = open_log(c, tmp_path)
    s = Session(c, sink=w)
    s.teacher_step()
    s.teacher_step()
    s.undo()
    while not s.finished:
        s.teacher_step()
    s.close()
    return w.path


@pytest.mark.parametrize("config", [
    dict(teacher="noisy:0.3", episodes=4, seed=2, name="a-run"),
    dict(algo="sarsa", mode="veto", teacher="mistake:0.5@20", episodes=3, seed=5, preset="paper-sarsa"),
], ids=["q-noisy", "sarsa-veto"])
def test_every_line_a_session_writes_fits_the_published_schema(tmp_path, config):
    jsonschema = pytest.importorskip("jsonschema")
    from tui_irl.session.records import log_schema

    validator = jsonschema.Draft202012Validator(log_schema())
    lines = _session_log(tmp_path, **config).read_text(encoding="utf-8").splitlines()
    kinds = {json.loads(line)["type"] for line in lines}
    assert kinds == {"header", "step", "undo", "episode", "end"}
    for number, line in enumerate(lines, start=1):
        errors = [e.message for e in validator.iter_errors(json.loads(line))]
        assert errors == [], (number, errors)


@pytest.mark.parametrize(("change", "path"), [
    (lambda r: r["config"].__setitem__("epsilon_min", 2.0), "config.epsilon_min"),
    (lambda r: r["config"].__setitem__("momentum", 0.9), "config"),
    (lambda r: r["config"]["layout"].__setitem__("rows", 0), "config.layout.rows"),
])
def test_the_schema_refuses_a_header_the_reader_refuses(tmp_path, change, path):
    jsonschema = pytest.importorskip("jsonschema")
    from tui_irl.session.records import log_schema

    header = json.loads(_session_log(tmp_path, episodes=1).read_text(encoding="utf-8").splitlines()[0])
    change(header)
    schema = log_schema()
    errors = list(jsonschema.Draft202012Validator(schema["$defs"]["header"]).iter_errors(header))
    assert [".".join(map(str, e.absolute_path)) for e in errors] == [path]


# --- one edit: a field added to the declaration reaches every place -----------------------------

NEW_FIELD = ('    momentum: float = setting(0.0, "momentum of the update", bounds=UNIT, metavar="M", column=10)\n')

PROBE = r'''
import io, json, sys, tempfile
from pathlib import Path
from tui_irl.cli.main import main
from tui_irl.cli.parser import build_parser as _parser
from tui_irl.session import config
from tui_irl.session.log import read_log
from tui_irl.session.protocol import ProtocolError, load_protocol
from tui_irl.session.records import log_schema
from tui_irl.analysis.export import CSV_COLUMNS
from tui_irl.base.errors import LogFormatError

out = {}
out["cli"] = [_parser().parse_args([c, "--momentum", "0.5"]).momentum for c in ("train", "sweep", "serve")]
err, sys.stderr = sys.stderr, io.StringIO()
try:
    _parser().parse_args(["train", "--momentum", "2"])
except SystemExit as exc:
    out["cli_refuses"] = [exc.code, sys.stderr.getvalue().strip()]
sys.stderr = err
try:
    config.SessionConfig(momentum=1.5)
except config.ConfigError as exc:
    out["config_refuses"] = str(exc)
folder = Path(tempfile.mkdtemp())
protocol = folder / "p.toml"
protocol.write_text('[study]\nname = "s"\ninstructions = "i"\n\n[[conditions]]\nname = "a"\nmomentum = 0.25\n')
out["protocol"] = load_protocol(protocol).conditions[0].values["momentum"]
protocol.write_text('[study]\nname = "s"\ninstructions = "i"\n\n[[conditions]]\nname = "a"\nmomentum = 3\n')
try:
    load_protocol(protocol)
except ProtocolError as exc:
    out["protocol_refuses"] = str(exc)
status = main(["train", "--headless", "--no-progress", "--episodes", "2", "--momentum", "0.5",
               "--sessions-dir", str(folder / "logs")])
log_path = next((folder / "logs").glob("*.jsonl"))
log = read_log(log_path)
out["log"] = [status, log.config.momentum, log.header["config"]["momentum"]]
lines = log_path.read_text().splitlines()
header = json.loads(lines[0])
header["config"]["momentum"] = "fast"
broken = folder / "broken.jsonl"
broken.write_text("\n".join([json.dumps(header, separators=(",", ":"))] + lines[1:]) + "\n")
try:
    read_log(broken)
except LogFormatError as exc:
    out["reader_refuses"] = str(exc).replace(str(broken), "LOG")
out["csv"] = "momentum" in CSV_COLUMNS
main(["compare", str(log_path), "--format", "csv", "-o", str(folder / "c.csv"), "--episodes-csv", str(folder / "e.csv")])
rows = (folder / "c.csv").read_text().splitlines()
out["csv_value"] = rows[1].split(",")[rows[0].split(",").index("momentum")]
rows = (folder / "e.csv").read_text().splitlines()
out["episodes_csv"] = [row.split(",")[rows[0].split(",").index("momentum")] for row in rows[1:]]
out["schema"] = log_schema()["$defs"]["header"]["properties"]["config"]["properties"]["momentum"]
print(json.dumps(out))
'''


def test_a_field_added_in_one_place_reaches_the_cli_the_checks_the_export_and_the_schema(tmp_path):
    package = Path(__file__).resolve().parent.parent / "tui_irl"
    copy = tmp_path / "tui_irl"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    source = (copy / "session" / "config.py").read_text(encoding="utf-8")
    anchor = "    mode: str = setting("
    assert source.count(anchor) == 1
    (copy / "session" / "config.py").write_text(source.replace(anchor, NEW_FIELD + anchor), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "TUI_IRL_SESSIONS": str(tmp_path / "unused")}
    done = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["cli"] == [0.5, 0.5, 0.5]
    assert got["cli_refuses"][0] == 2 and "argument --momentum: must be in [0, 1], not 2.0" in got["cli_refuses"][1]
    assert got["config_refuses"] == "momentum must be in [0, 1], not 1.5"
    assert got["protocol"] == 0.25
    assert ":7:" in got["protocol_refuses"] and "momentum must be in [0, 1], not 3.0" in got["protocol_refuses"]
    assert got["log"] == [0, 0.5, 0.5]
    assert got["reader_refuses"] == "LOG:1: config field 'momentum' must be a number, not 'fast'"
    assert got["csv"] is True and got["csv_value"] == "0.5"
    assert got["episodes_csv"] == ["0.5", "0.5"]  # one row per episode of the 2
    assert got["schema"] == {"description": "momentum of the update", "type": "number", "minimum": 0.0,
                             "maximum": 1.0}


SCHEMA_WRITERS = ["tui_irl.session.records", "tui_irl.session.protocol_schema"]
"""The modules that write a published schema (``python -m MODULE FILE``)."""


@pytest.mark.parametrize("module", SCHEMA_WRITERS)
@pytest.mark.parametrize(("args", "message"), [
    (["/dev/full"], "tui-irl: error: cannot write /dev/full: No space left on device"),
    ([], "usage: python -m {module} FILE"),
    (["/nonexistent-folder/\x1b[31mschema.json"], "cannot write /nonexistent-folder/\\x1b[31mschema.json"),
], ids=["full-disk", "no-file", "missing-folder"])
def test_writing_the_schema_fails_in_one_line(tmp_path, module, args, message):
    done = subprocess.run([sys.executable, "-m", module, *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert message.format(module=module) in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


@pytest.mark.parametrize("module", SCHEMA_WRITERS)
def test_the_schema_is_written_where_it_is_asked(tmp_path, module):
    import importlib

    done = subprocess.run([sys.executable, "-m", module, str(tmp_path / "s.json")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    expected = importlib.import_module(module).schema_text()
    assert json.loads((tmp_path / "s.json").read_text(encoding="utf-8")) == json.loads(expected)


# --- the protocol's tables --------------------------------------------------------------------

ROOT = Path(__file__).resolve().parent.parent
PROTOCOL = """\
[study]
name = "s"
instructions = "Teach the robot."
{study}
[[conditions]]
name = "a"

[[questions]]
text = "How well?"

[[questions]]
text = "How hard?"
{question}
"""


def _load(tmp_path: Path, study: str = "", question: str = ""):
    from tui_irl.session.protocol import load_protocol

    path = tmp_path / "p.toml"
    path.write_text(PROTOCOL.format(study=study, question=question), encoding="utf-8")
    return path, load_protocol(path)


def _refused(tmp_path: Path, study: str = "", question: str = "") -> str:
    from tui_irl.session.protocol import ProtocolError

    with pytest.raises(ProtocolError) as err:
        _load(tmp_path, study, question)
    return str(err.value).replace(str(tmp_path / "p.toml"), "P")


def test_the_published_protocol_schema_is_the_one_the_declaration_makes():
    from tui_irl.session.protocol_schema import schema_text

    published = ROOT / "docs" / "protocol-schema.json"
    assert published.read_text(encoding="utf-8") == schema_text(), (
        "run: python -m tui_irl.session.protocol_schema docs/protocol-schema.json")


def _every_key_protocol() -> str:
    from test_protocol import protocol

    return protocol((-1, ""), "")[0]


def test_the_protocols_the_loader_takes_fit_the_schema():
    jsonschema = pytest.importorskip("jsonschema")
    from tui_irl.session.protocol_schema import protocol_schema

    validator = jsonschema.Draft202012Validator(protocol_schema())
    for text in (_every_key_protocol(), (ROOT / "examples" / "q-vs-sarsa.toml").read_text(encoding="utf-8")):
        assert [e.message for e in validator.iter_errors(tomllib.loads(text))] == []


@pytest.mark.parametrize(("change", "path"), [
    (lambda d: d["study"].__setitem__("mood", 1), ""),
    (lambda d: d["study"].pop("instructions"), ""),
    (lambda d: d["study"].__setitem__("order", "zigzag"), "order"),
    (lambda d: d["study"].__setitem__("name", "my study"), "name"),
    (lambda d: d["study"]["completion"].__setitem__("url", "ftp://example.org/x"), "completion.url"),
    (lambda d: d["questions"][1].__setitem__("scale", [1, 12]), "1.scale.1"),
    (lambda d: d["questions"][0].__setitem__("labels", ["low"]), "0.labels"),
    (lambda d: d["conditions"][1].__setitem__("colour", "red"), "1"),
    (lambda d: d.__setitem__("conditions", []), "conditions"),
], ids=["unknown-key", "missing", "order", "name", "url", "scale", "labels", "condition-key", "no-condition"])
def test_the_protocol_schema_refuses_what_the_loader_refuses(tmp_path, change, path):
    jsonschema = pytest.importorskip("jsonschema")
    from tui_irl.session.protocol import ProtocolError, load_protocol
    from tui_irl.session.protocol_schema import protocol_schema

    document = tomllib.loads(_every_key_protocol())
    written = tmp_path / "p.toml"
    written.write_text(_as_toml(document), encoding="utf-8")
    assert load_protocol(written).condition_names == ("c1", "c2")
    change(document)
    errors = list(jsonschema.Draft202012Validator(protocol_schema()).iter_errors(document))
    assert errors and all(".".join(map(str, e.absolute_path)).endswith(path) for e in errors), (
        [(list(e.absolute_path), e.message) for e in errors])
    written.write_text(_as_toml(document), encoding="utf-8")
    with pytest.raises(ProtocolError):
        load_protocol(written)


def _as_toml(document: dict) -> str:
    """``document`` as TOML, each table inline: JSON's texts, numbers and lists are TOML's, and an
    object is an inline table once its ``"key": `` is written ``"key" = `` (no text here holds ``": ``)."""
    return "".join(f"{key} = {json.dumps(value, ensure_ascii=False)}\n".replace('": ', '" = ')
                   for key, value in document.items())


def test_a_protocol_field_added_in_one_place_reaches_the_checks_the_defaults_and_the_schema(tmp_path, monkeypatch):
    from tui_irl.session import protocol_schema
    from tui_irl.session.shapes import Flag, Whole

    monkeypatch.setitem(protocol_schema.STUDY.fields, "minutes", Whole(1, 600))
    monkeypatch.setitem(protocol_schema.STUDY.defaults, "minutes", 20)
    monkeypatch.setitem(protocol_schema.STUDY.docs, "minutes", "the time a participant is told to set aside")
    monkeypatch.setitem(protocol_schema.QUESTION.fields, "required", Flag())
    monkeypatch.setitem(protocol_schema.QUESTION.defaults, "required", False)

    # accepted, and in the protocol's checked tables (its default where it is left out)
    _, taken = _load(tmp_path, study="minutes = 45\n", question="required = true\n")
    assert taken.tables["study"]["minutes"] == 45
    assert [q["required"] for q in taken.tables["questions"]] == [False, True]
    assert _load(tmp_path)[1].tables["study"]["minutes"] == 20
    # its bounds refused, naming its path and its line
    assert _refused(tmp_path, study="minutes = 0\n") == "P:4: study.minutes must be a whole number from 1 to 600, not 0"
    assert _refused(tmp_path, study="minutes = 6e2\n") == (
        "P:4: study.minutes must be a whole number from 1 to 600, not 600.0")
    assert _refused(tmp_path, question="required = 1\n") == "P:13: questions[1].required must be true or false, not 1"
    # named among the keys a table allows
    assert _refused(tmp_path, study="mood = 1\n").endswith("(allowed: name, order, instructions, consent, practice, "
                                                            "completion, minutes)")
    # and in the schema
    schema = protocol_schema.protocol_schema()["properties"]
    assert schema["study"]["properties"]["minutes"] == {
        "description": "the time a participant is told to set aside", "type": "integer", "minimum": 1,
        "maximum": 600, "default": 20}
    assert schema["questions"]["items"]["properties"]["required"] == {"type": "boolean", "default": False}
    assert "minutes" not in schema["study"]["required"] and "required" not in schema["questions"]["items"]["required"]


@pytest.mark.parametrize(("protocol", "message"), [
    ("questions = 3\n[study]\nname = \"s\"\ninstructions = \"i\"\n[[conditions]]\nname = \"a\"\n",
     "P:1: questions must be at most 100,000 [[questions]] tables, not 3"),
    ("[study]\nname = \"s\"\ninstructions = \"i\"\ncompletion.url = \"https://[::1\"\n[[conditions]]\nname = \"a\"\n",
     "P:4: study.completion.url must be an http:// or https:// address without spaces, not 'https://[::1'"),
    ("[study]\nname = \"s\"\ninstructions = \"i\"\n\"\\u001b[2J\\u202e" + "k" * 5000 + "\" = 1\n",
     "P:4: study has an unknown key '\\x1b[2J\\u202ekkkkkkkkkkkkkkkkkkkkkkk... (allowed: name, order, "
     "instructions, consent, practice, completion)"),
    ("[study]\nname = \"s\"\ninstructions = \"i\"\n[[conditions]]\nname = \"a\"\n[[questions]]\ntext = \"q\"\n"
     "scale = [true, 3]\n", "P:8: questions[0].scale must be [LOW, HIGH], whole numbers with 0 <= LOW < HIGH <= 9, "
     "not [True, 3]"),
    ("[study]\nname = \"s\"\ninstructions = \"  \\n \"\n[[conditions]]\nname = \"a\"\n",
     "P:3: study.instructions must be a text that is not blank, or the name of a .md or .txt file, not '  \\n '"),
], ids=["questions-not-tables", "unclosed-ipv6-url", "hostile-key", "true-as-a-number", "blank-instructions"])
def test_a_hostile_protocol_is_one_line_naming_the_field(tmp_path, protocol, message):
    from tui_irl.session.protocol import ProtocolError, load_protocol

    path = tmp_path / "p.toml"
    path.write_text(protocol, encoding="utf-8")
    with pytest.raises(ProtocolError) as err:
        load_protocol(path)
    assert str(err.value).replace(str(path), "P") == message
