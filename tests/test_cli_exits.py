"""The command's own words and statuses: an unknown subcommand, ``-V``, and ``replay --verify``'s exit
statuses (0 identical, 1 a difference, 2 a log that cannot be read) as its help states them."""

from __future__ import annotations

import json

import pytest

from tui_irl.base.version import __version__
from tui_irl.cli.main import main
from tui_irl.cli.parser import SUBCOMMANDS
from tui_irl.session import SessionConfig

from conftest import forge, run_logged


def _exit(capsys, *argv: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(list(argv))
    out = capsys.readouterr()
    return done.value.code, out.out, out.err


@pytest.mark.parametrize("word", ["bogus", "trian", "log.jsonl", "\x1b[31mred", "é" * 10_000])
def test_an_unknown_subcommand_is_one_line_naming_the_subcommands(capsys, word):
    status, out, err = _exit(capsys, word, "--episodes", "2")
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("tui-irl: error: unknown command ")
    assert f"choose from {', '.join(SUBCOMMANDS)}" in err
    assert "\x1b" not in err and "unrecognized" not in err and len(err) < 300


def test_options_alone_still_run_train(capsys, tmp_path):
    assert main(["--headless", "--teacher", "oracle", "--episodes", "1", "--max-steps", "5", "--no-progress",
                 "--sessions-dir", str(tmp_path)]) == 0
    assert len(list(tmp_path.glob("*.jsonl"))) == 1


@pytest.mark.parametrize("flag", ["-V", "--version"])
def test_dash_capital_v_prints_the_version(capsys, flag):
    assert _exit(capsys, flag) == (0, f"tui-irl {__version__}\n", "")


@pytest.fixture
def log(sessions):
    return run_logged(SessionConfig(teacher="oracle", seed=6, episodes=3, max_steps=20), sessions)


def _verify(capsys, path, *extra: str) -> tuple[int, str, str]:
    status = main(["replay", "--verify", str(path), *extra])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_verify_exits_0_for_an_identical_log(capsys, log):
    status, out, _ = _verify(capsys, log)
    assert status == 0 and ": identical — " in out


def test_verify_exits_1_for_a_line_changed_after_it_was_written(capsys, log):
    lines = log.read_bytes().split(b"\n")
    decision = json.loads(lines[3])["decision"].encode()
    other = b"reject" if decision == b"accept" else b"accept"
    lines[3] = lines[3].replace(b'"decision":"' + decision, b'"decision":"' + other, 1)
    log.write_bytes(b"\n".join(lines))
    status, out, err = _verify(capsys, log)
    assert (status, err) == (1, "")
    assert out == (f"{log}:4: differs at its hash chain, which breaks here: this line, or one before it, "
                   "was changed, removed or moved\n")
    status, out, _ = _verify(capsys, log, "--format", "json")
    doc = json.loads(out)
    assert status == 1 and (doc["identical"], doc["line"], doc["steps"]) == (False, 4, 0)
    assert "hash chain" in doc["difference"]
    assert main(["replay", "--headless", str(log)]) == 2  # read for a summary, it is a damaged log
    assert "tui-irl: error: " in capsys.readouterr().err


def test_verify_exits_1_for_a_forged_record_whose_chain_was_computed_again(capsys, log):
    forge(log, lambda records: records[3].update(reward=records[3]["reward"] + 1))
    status, out, _ = _verify(capsys, log)
    assert status == 1 and f"{log}:4: differs at step " in out


def test_verify_exits_2_for_a_log_it_cannot_read(capsys, log):
    log.write_bytes(log.read_bytes().replace(b"\n", b"\n{", 1))
    status, out, err = _verify(capsys, log)
    assert (status, out) == (2, "") and err.startswith(f"tui-irl: error: {log}:2: not valid JSON")


def test_the_help_states_the_statuses_the_command_returns(capsys):
    status, out, _ = _exit(capsys, "replay", "--help")
    assert status == 0
    assert "(exit 0 identical; 1 a difference, a broken hash chain included; 2 a log it cannot read)" in \
        " ".join(out.split())
