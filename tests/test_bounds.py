"""Every numeric option of every subcommand at its bounds, and the work those bounds keep finite.

Real processes (``sys.executable -m tui_irl``). A refused value ends with exit status 2 and one
line naming the option; an accepted value passes every check and the run reaches a later, known
point (the "sentinel": a missing terminal, a missing file), which also ends with status 2.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from tui_irl.session import read_log, verify

MAX_SEED = 2**63 - 1
OK = None
NOT_ASCII = "must be written with the digits 0-9"


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    def cap_memory():  # a run that would eat all memory fails fast instead
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
    env["COLUMNS"] = "200"
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout, preexec_fn=cap_memory)


def one_line_error(done: subprocess.CompletedProcess, message: str) -> None:
    assert done.returncode == 2, (done.returncode, done.stdout[-500:], done.stderr[-2000:])
    assert message in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr


# --- the bounds table ------------------------------------------------------------------------

def whole_cases(low: int, high: int) -> list[tuple[str, str | None]]:
    cases = {str(low): OK, str(high): OK, str(low - 1): "must be at least", str(high + 1): "must be at most",
             "1.5": "must be a whole number", "inf": "must be a whole number", "nan": "must be a whole number",
             "1e20": "must be at most", str(2**63): "must be at most", str(2**64): "must be at most",
             # int() reads every script's digits; an option takes only 0-9
             "\u0663": NOT_ASCII, "\uff13": NOT_ASCII, "1\u0660": NOT_ASCII}
    cases.setdefault("-1", "must be at least" if low > -1 else OK)
    return list(cases.items())


def number_cases(low: float, high: float, *, low_open: bool = False) -> list[tuple[str, str | None]]:
    cases = {repr(float(low)): "must be in" if low_open else OK, repr(float(high)): OK,
             "inf": "must be a finite number", "-inf": "must be a finite number", "nan": "must be a finite number",
             "1e308": "must be in", "-1e308": "must be in", str(2**64): "must be in", "x": "must be a number",
             "\u0660.\u0665": NOT_ASCII, "\uff11": NOT_ASCII, "0.\u0665": NOT_ASCII}
    cases.setdefault("-1", "must be in" if low > -1 else OK)
    return list(cases.items())


UNIT = number_cases(0, 1)
OPEN_UNIT = number_cases(0, 1, low_open=True)
REWARD = number_cases(-1e6, 1e6)
AGENT = {
    "--episodes": whole_cases(1, 10**9),
    "--max-steps": whole_cases(1, 10**9),
    "--cell-size": whole_cases(4, 1000),
    "--alpha": OPEN_UNIT,
    "--gamma": UNIT,
    "--epsilon": UNIT,
    "--epsilon-decay": OPEN_UNIT,
    "--epsilon-min": UNIT,
    "--reward-size": number_cases(0, 1e6),
    "--goal-reward": REWARD,
    "--hazard-reward": REWARD,
    "--step-reward": REWARD,
}
SEED = whole_cases(0, MAX_SEED)


def edges(cases: list[tuple[str, str | None]]) -> list[tuple[str, str | None]]:
    """The upper bound, nan, 2**64, -1 and a full-width digit: enough for the options sweep shares with train."""
    keep = {cases[1][0], "nan", str(2**64), "-1", "\uff13", "\uff11"}
    return [case for case in cases if case[0] in keep]


# Each subcommand: the words before the option, the words after, and what an accepted value leads to.
COMMANDS = {
    "train": ([], [], "the app needs a terminal", {**AGENT, "--seed": SEED}),
    "sweep": (["-o", "x.csv"], [], "-o needs --format csv, json or md",
              {**{option: edges(cases) for option, cases in AGENT.items()}, "--seeds": whole_cases(1, 10**6), "--seed-start": SEED}),
    "compare": ([], ["missing.jsonl"], "missing.jsonl: cannot read", {"--seed": SEED}),
    "window": (["--snapshot", "x.png"], ["missing.jsonl"], "missing.jsonl: cannot read",
               {"--frame": whole_cases(0, MAX_SEED), "--cell-size": whole_cases(4, 1000)}),
    # An address that cannot be listened on: every check of the options comes first.
    "serve": (["--host", "256.0.0.1", "--sessions-dir", "served"], [], "cannot listen on 256.0.0.1",
              {**{option: edges(cases) for option, cases in AGENT.items()}, "--seed": edges(SEED),
               "--port": whole_cases(0, 65535), "--max-sessions": whole_cases(1, 1000)}),
    "study run": (["missing.toml", "--participant", "p1", "--headless"], [], "missing.toml: cannot read",
                  {"--seed": edges(SEED)}),
    "study serve": (["missing.toml", "--host", "256.0.0.1"], [], "missing.toml: cannot read",
                    {"--port": edges(whole_cases(0, 65535)), "--max-sessions": edges(whole_cases(1, 1000))}),
}
TABLE = [(command, option, value, expect)
         for command, (_, _, _, options) in COMMANDS.items()
         for option, cases in options.items()
         for value, expect in cases]
# The last seed a sweep may start from leaves room for its 10 seeds.
TABLE = [(c, o, v, "goes past the largest seed" if (c, o, v) == ("sweep", "--seed-start", str(MAX_SEED)) else e)
         for c, o, v, e in TABLE]


@pytest.mark.parametrize(("command", "option", "value", "expect"), TABLE,
                         ids=[f"{c} {o} {v}" for c, o, v, _ in TABLE])
def test_every_numeric_option_at_its_bounds(tmp_path, command, option, value, expect):
    before, after, sentinel, _ = COMMANDS[command]
    done = cli(*command.split(), *before, option, value, *after, cwd=tmp_path)
    if expect is OK:
        one_line_error(done, sentinel)  # every check passed; the run got to its known stop
    else:
        one_line_error(done, f"argument {option}" if "past" not in expect else expect)
        assert expect in done.stderr
    assert not (tmp_path / "sessions").exists()


def test_the_table_covers_every_numeric_option():
    """Every option with a number type is in the table (an option added later must join it)."""
    from tui_irl.cli import options
    from tui_irl.cli.options import parser_actions
    from tui_irl.cli.parser import build_parser as _parser

    found, unchecked = set(), []

    def visit(parser, name):
        for action in parser_actions(parser):
            if isinstance(action.choices, dict):  # subcommands, `study run` and `study serve` included
                for sub, subparser in action.choices.items():
                    visit(subparser, f"{name} {sub}".strip())
            if action.type in (int, float):  # a number must go through the one rule: options.number
                unchecked.append((name, action.option_strings))
            if getattr(action.type, "__module__", "") == "tui_irl.cli.options" and action.type.__name__ in options.bounds():
                found.add((name if name != "export" else "compare", action.option_strings[0]))

    visit(_parser(), "")
    assert unchecked == [], "use tui_irl.cli.options.number (and a declared bound) for these"
    covered = {(c, o) for c, o, _, _ in TABLE}
    assert found and found <= covered, found - covered
    assert len(TABLE) >= 200


# Cells, sizes and teacher specs are numbers in text: the same rule, digits 0-9 only.
DIGITS_IN_TEXT = [
    (["--goal", "\u0662,\u0662"], "goal must look like ROW,COL"),
    (["--goal", "2,\uff12"], "goal must look like ROW,COL"),
    (["--size", "\uff14"], "grid size must look like 4 or 5x7"),
    (["--size", "4x\u0664"], "grid size must look like 4 or 5x7"),
    (["--hazards", "\u0661,\u0662"], "hazard must look like ROW,COL"),
    (["--shelves", "0,\u0660"], "shelf must look like ROW,COL"),
    (["--start", "\u0660,\u0660"], "start must look like ROW,COL"),
    (["--teacher", "noisy:\u0660.\u0665"], "probability must be written with the digits 0-9"),
    (["--teacher", "early:\uff13"], "count must be written with the digits 0-9"),
    (["--teacher", "importance:\u0661"], "threshold must be written with the digits 0-9"),
    (["--teacher", "oracle@\uff13"], "advice budget must be a whole number"),
]


@pytest.mark.parametrize(("args", "message"), DIGITS_IN_TEXT, ids=[" ".join(a) for a, _ in DIGITS_IN_TEXT])
def test_cells_sizes_and_teacher_specs_take_ascii_digits_only(tmp_path, args, message):
    one_line_error(cli("train", *args, cwd=tmp_path), message)
    ascii_args = [a.translate(ASCII_DIGITS) for a in args]  # the same value in 0-9 gets to the app
    one_line_error(cli("train", *ascii_args, cwd=tmp_path), "the app needs a terminal")


ASCII_DIGITS = {ord(c): str(i % 10) for i, c in enumerate("\u0660\u0661\u0662\u0663\u0664\u0665\u0666\u0667\u0668\u0669"
                                                      "\uff10\uff11\uff12\uff13\uff14\uff15\uff16\uff17\uff18\uff19")}


@pytest.mark.parametrize("form", [["--hazard-reward", "-1e3", "--step-reward", "-1E-2"],
                                  ["--hazard-reward=-1e3", "--step-reward=-1E-2"]], ids=["space", "equals"])
def test_negative_numbers_with_exponents_are_values(tmp_path, form):
    done = cli("train", "--headless", "--no-progress", "--episodes", "3", "--seed", "2", *form, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    (path,) = (tmp_path / "sessions").glob("*.jsonl")
    config = json.loads(path.read_text().splitlines()[0])["config"]
    assert (config["hazard_reward"], config["step_reward"]) == (-1000.0, -0.01)


def test_seeds_have_one_rule_in_every_command(tmp_path):
    done = cli("train", "--headless", "--no-progress", "--episodes", "2", "--seed", str(MAX_SEED), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    (path,) = (tmp_path / "sessions").glob("*.jsonl")
    log = read_log(path)
    assert log.config.seed == MAX_SEED and verify(log).ok
    one_line_error(cli("train", "--headless", "--seed", str(2**64 + 1), cwd=tmp_path),
                   "argument --seed: must be at most 9223372036854775807")
    assert cli("compare", "--seed", str(MAX_SEED), str(path), "--no-charts", cwd=tmp_path).returncode == 0
    swept = cli("sweep", "--no-progress", "--episodes", "2", "--seed-start", str(MAX_SEED - 2), "--seeds", "3",
                "--format", "json", cwd=tmp_path)
    assert swept.returncode == 0, swept.stderr
    assert json.loads(swept.stdout)["groups"][0]["n"] == 3
    one_line_error(cli("sweep", "--seed-start", str(MAX_SEED - 1), "--seeds", "3", cwd=tmp_path),
                   "goes past the largest seed")


def test_the_largest_rewards_keep_every_line_readable(tmp_path):
    """With every reward at its bound and nothing discounted, totals stay finite and the log reads."""
    done = cli("train", "--headless", "--no-progress", "--episodes", "40", "--seed", "5", "--teacher", "oracle",
               "--mode", "shape", "--gamma", "1", "--alpha", "1", "--reward-size", "1e6", "--goal-reward", "1e6",
               "--hazard-reward", "-1e6", "--step-reward", "-1e6", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    (path,) = (tmp_path / "sessions").glob("*.jsonl")

    def no_constant(name):
        raise AssertionError(f"the log holds {name}")

    for line in path.read_text().splitlines():
        json.loads(line, parse_constant=no_constant)
    assert cli("replay", "--verify", str(path), cwd=tmp_path).returncode == 0


def test_the_greedy_success_of_a_billion_step_limit_comes_at_once(tmp_path):
    """A billion steps per episode: the summary's greedy success (the chain's matrix raised to the
    step limit by squaring) is computed without walking them."""
    done = cli("train", "--headless", "--no-progress", "--no-log", "--episodes", "1", "--seed", "3",
               "--max-steps", "1000000000", cwd=tmp_path, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "Greedy: success, ties at random" in done.stdout


def _log_with(tmp_path: Path, **config) -> Path:
    """A real log whose header's configuration is edited (its hash chain computed again)."""
    from conftest import forge

    assert cli("train", "--headless", "--no-progress", "--episodes", "2", "--seed", "1", cwd=tmp_path).returncode == 0
    (path,) = (tmp_path / "sessions").glob("*.jsonl")
    out = tmp_path / "edited.jsonl"
    path.rename(out)
    forge(out, lambda records: records[0]["config"].update(config))
    return out


def test_a_header_with_a_huge_step_limit_is_refused_quickly(tmp_path):
    path = _log_with(tmp_path, max_steps=10**18)
    for args in (["replay", "--headless", str(path)], ["compare", str(path)]):
        one_line_error(cli(*args, cwd=tmp_path, timeout=60), "max_steps must be at most 1000000000")


def test_a_header_with_the_largest_step_limit_is_summarised_quickly(tmp_path):
    path = _log_with(tmp_path, max_steps=10**9)
    done = cli("replay", "--headless", str(path), cwd=tmp_path, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "Greedy: optimal cells" in done.stdout
    assert cli("compare", str(path), "--no-charts", cwd=tmp_path, timeout=60).returncode == 0


def test_a_sweep_too_large_for_memory_is_refused(tmp_path):
    one_line_error(cli("sweep", "--seeds", "1000000000", cwd=tmp_path), "argument --seeds: must be at most 1000000")
    for args in (["--seeds", "1000000"], ["--seeds", "10", "--episodes", "1000000000"]):
        done = cli("sweep", *args, cwd=tmp_path, timeout=60)
        one_line_error(done, "GiB of memory, more than the 4 GiB limit")


def test_a_picture_too_large_for_memory_is_refused(tmp_path):
    one_line_error(cli("window", "--snapshot", "x.png", "--cell-size", "100000", "missing.jsonl", cwd=tmp_path),
                   "argument --cell-size: must be at most 1000")
    assert cli("train", "--headless", "--no-progress", "--episodes", "1", "--seed", "1", "--size", "64",
               "--goal", "3,3", "--hazards", cwd=tmp_path).returncode == 0
    (path,) = (tmp_path / "sessions").glob("*.jsonl")
    one_line_error(cli("window", "--snapshot", "x.png", "--cell-size", "1000", str(path), cwd=tmp_path),
                   "a 64000x64000 picture is 4096 megapixels, more than the 50 megapixel limit")
    assert not (tmp_path / "x.png").exists()


def test_a_header_with_a_huge_cell_size_is_refused(tmp_path):
    path = _log_with(tmp_path, cell_size=100000)
    one_line_error(cli("window", "--snapshot", "x.png", str(path), cwd=tmp_path, timeout=60),
                   "cell_size must be at most 1000")
    assert not (tmp_path / "x.png").exists()


def test_a_human_reward_past_the_reward_bound_is_refused_by_the_session():
    """Through the Python API too, no reward can drive a total or a Q-value to infinity."""
    from tui_irl.session import Session, SessionConfig

    session = Session(SessionConfig(seed=1, episodes=2, gamma=1.0, alpha=1.0))
    session.propose()
    with pytest.raises(ValueError, match=r"human reward must be in \[-1000000, 1000000\], not 1e\+308"):
        session.feedback("reject", 1e308)
    session.feedback("reject", -1e6)  # the bound itself is a reward like any other
    assert session.step_count == 1
