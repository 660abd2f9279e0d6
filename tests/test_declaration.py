"""The configuration is declared once: the options, bounds, protocol keys, export and log checks follow it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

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
main(["compare", str(log_path), "--format", "csv", "-o", str(folder / "c.csv")])
rows = (folder / "c.csv").read_text().splitlines()
out["csv_value"] = rows[1].split(",")[rows[0].split(",").index("momentum")]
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
    assert got["schema"] == {"description": "momentum of the update", "type": "number", "minimum": 0.0,
                             "maximum": 1.0}


@pytest.mark.parametrize(("args", "message"), [
    (["/dev/full"], "tui-irl: error: cannot write /dev/full: No space left on device"),
    ([], "usage: python -m tui_irl.session.records FILE"),
    (["/nonexistent-folder/\x1b[31mlog-schema.json"], "cannot write /nonexistent-folder/\\x1b[31mlog-schema.json"),
], ids=["full-disk", "no-file", "missing-folder"])
def test_writing_the_schema_fails_in_one_line(tmp_path, args, message):
    done = subprocess.run([sys.executable, "-m", "tui_irl.session.records", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_the_schema_is_written_where_it_is_asked(tmp_path):
    from tui_irl.session.records import schema_text

    done = subprocess.run([sys.executable, "-m", "tui_irl.session.records", str(tmp_path / "s.json")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "s.json").read_text(encoding="utf-8")) == json.loads(schema_text())
